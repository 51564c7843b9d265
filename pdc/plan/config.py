"""The planner's config (the ``planner`` part of the ``plan_demos`` params)."""

from __future__ import annotations

from dataclasses import dataclass, field


def _plan_rewards() -> dict:
    """The task's reward terms (``pdc.envs.tabletop_terms``) a plan is scored by: reach and
    hold the pre-grasp without pushing the object, then hold and lift it, carry it to the
    marker, let go, and stay standing."""
    return {"approach": {"weight": 5.0, "params": {"radius": 0.02}},
            "pregrasp": {"weight": 2.0, "params": {"radius": 0.5, "w_pos": 1.0, "w_rot": 0.3,
                                                    "k_pos": 50.0, "k_rot": 20.0}},
            "undisturbed": {"weight": 0.5, "params": {"k_pos": 100.0}},
            "grasp": {"weight": 2.0, "params": {"lift_height": 0.05}},
            "object": {"weight": 3.0, "params": {"k": 5.0}},
            "release": {"weight": 1.0, "params": {}},
            "head_height": {"weight": 1.0, "params": {"low": 1.0, "high": 1.3}}}


@dataclass(frozen=True)
class PlannerConfig:
    """Receding-horizon sampling (``pdc.plan.mpc``). A plan is ``knots`` points in the action
    space, linearly interpolated over ``horizon`` control steps; each replan samples
    ``samples`` plans around the current one (the first is the current one itself), rolls them
    out in the simulator from the episode's state, and keeps the best; ``iterations`` > 1
    refits a Gaussian to the ``elites`` best and samples again (the cross-entropy method)."""

    samples: int = 32          # rollouts per replan (the planning simulator's envs)
    horizon: int = 16          # control steps a plan looks ahead
    replan_every: int = 4      # control steps acted between replans
    knots: int = 4             # control points of a plan
    sigma: float = 0.8         # sampling std of a knot, action units (basis: typical residuals)
    iterations: int = 1        # sampling rounds per replan (1: predictive sampling)
    elites: int = 4            # iterations > 1: the plans the next round is fitted to
    action_clip: float = 3.0   # |action| bound, action units
    fail_penalty: float = 20.0  # a rollout that ends early (fallen, no contact, ...) loses this
    rewards: dict = field(default_factory=_plan_rewards)
