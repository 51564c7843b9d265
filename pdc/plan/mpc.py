"""Receding-horizon sampling over a tabletop env's action space, the simulator as its model.

    planner = Planner(planning_env, PlannerConfig(), rng)
    action = planner.act(episode_env)    # [act_dim], one control step of episode_env's env 0

The planning env is a ``TabletopEnv`` of ``samples`` envs (no automatic reset, the marker held
where it is shown). Each replan copies the episode's state (``snapshot``: physics, PD targets
and the task's per-episode counters) into every planning env (``restore``), rolls the candidate
plans out for ``horizon`` steps, and scores them by the configured reward terms summed over the
steps, a rollout that ends early (fallen, no contact in time, ...) losing ``fail_penalty`` and
what it would have earned after. The best plan is acted on for ``replan_every`` steps, then
shifted forward and used as the next replan's first candidate.
"""

from __future__ import annotations

import numpy as np
import torch

from pdc.envs.arrays import host
from pdc.plan.config import PlannerConfig

# a TabletopEnv's per-episode counters the reward and termination terms read
EPISODE_KEYS = ("t", "seq", "obj", "goal", "obj_start", "hand_dist_prev", "far_steps",
                "touched", "lifted")
NEVER = 1 << 40  # a goal period no rollout reaches: the planning env's marker stays put


def snapshot(env, i: int = 0) -> dict[str, np.ndarray]:
    """Env ``i``'s state: qpos [nq], qvel [nv], PD targets [nu] and the episode counters."""
    state = env.sim.state()
    out = {"qpos": state.qpos[i].copy(), "qvel": state.qvel[i].copy(),
           "targets": np.array(host(env.targets)[i])}
    out.update({k: np.array(getattr(env, k)[i]) for k in EPISODE_KEYS})
    return out


def restore(env, snap: dict[str, np.ndarray]) -> None:
    """Every env of ``env`` to the state ``snap`` (``snapshot``)."""
    n = env.num_envs
    rows = lambda a: np.repeat(np.asarray(a)[None], n, axis=0)  # noqa: E731
    env.sim.reset(np.arange(n), rows(snap["qpos"]), rows(snap["qvel"]))
    env.targets = env._to_task(rows(snap["targets"]))
    env.sim.set_targets(env.targets)
    for k in EPISODE_KEYS:
        getattr(env, k)[...] = snap[k]
    env._proprio = None


def make_planning_env(env) -> None:
    """Prepare ``env`` (a ``TabletopEnv`` built for planning) to be a planner's model: no
    automatic reset, no new marker during a rollout."""
    env.auto_reset = False
    env.goal_period = NEVER


def knot_weights(positions: np.ndarray, knots: int) -> np.ndarray:
    """[P, knots]: linear-interpolation weights of ``knots`` evenly spaced knots at the
    fractional knot ``positions`` [P] (each in [0, knots - 1])."""
    w = np.clip(1.0 - np.abs(positions[:, None] - np.arange(knots)[None]), 0.0, None)
    return w / w.sum(axis=1, keepdims=True)


class Planner:
    """Predictive sampling / CEM (``PlannerConfig``) on ``env``, the planning env."""

    def __init__(self, env, cfg: PlannerConfig, rng: np.random.Generator):
        if cfg.samples != env.num_envs:
            raise ValueError(f"the planning env has {env.num_envs} envs, the planner samples "
                             f"{cfg.samples}")
        if not (1 <= cfg.replan_every <= cfg.horizon and cfg.knots >= 2
                and 1 <= cfg.elites <= cfg.samples and cfg.iterations >= 1):
            raise ValueError("planner: need 1 <= replan_every <= horizon, knots >= 2, "
                             f"1 <= elites <= samples, iterations >= 1; got {cfg}")
        make_planning_env(env)
        self.env, self.cfg, self.rng = env, cfg, rng
        self.act_dim = env.act_dim
        self.nominal = np.zeros((cfg.knots, self.act_dim))  # the current plan's knots
        self._queue: list[np.ndarray] = []  # actions of the current plan still to act
        # the linear interpolation of the knots at every step of a plan [horizon, knots], and at
        # every knot's time ``replan_every`` steps on [knots, knots] (past the end: the last)
        k, h = cfg.knots, cfg.horizon
        self._interp = knot_weights(np.linspace(0.0, k - 1, h), k)
        step = (k - 1) / max(h - 1, 1)  # knots per control step
        on = (np.arange(k) * (h - 1) / max(k - 1, 1) + cfg.replan_every) * step
        self._shifted = knot_weights(np.clip(on, 0.0, k - 1), k)
        self.env_steps = 0  # planning rollouts' control steps, summed over envs
        self.last_scores: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the current plan (a new episode)."""
        self.nominal[...] = 0.0
        self._queue = []

    def actions_of(self, knots: np.ndarray) -> np.ndarray:
        """[..., horizon, act_dim] the per-step actions of plans of ``knots`` [..., knots, A]."""
        return np.einsum("hk,...ka->...ha", self._interp, knots)

    def act(self, episode_env, i: int = 0) -> np.ndarray:
        """The action [act_dim] for episode env ``i``'s next control step (replanning first
        when the current plan's acted part is used up)."""
        if not self._queue:
            self.replan(snapshot(episode_env, i))
        return self._queue.pop(0)

    def replan(self, snap: dict) -> None:
        cfg = self.cfg
        mean, std = self.nominal, np.full_like(self.nominal, cfg.sigma)
        best, best_score = mean, -np.inf
        for _ in range(cfg.iterations):
            knots = mean + std * self.rng.standard_normal((cfg.samples,) + mean.shape)
            knots[0] = mean
            if best_score > -np.inf:
                knots[1] = best
            knots = np.clip(knots, -cfg.action_clip, cfg.action_clip)
            scores = self.score(snap, self.actions_of(knots))
            order = np.argsort(-scores, kind="stable")
            if scores[order[0]] > best_score:
                best, best_score = knots[order[0]].copy(), float(scores[order[0]])
            elite = knots[order[:cfg.elites]]
            mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.05 * cfg.sigma
        self.last_scores = scores
        plan = self.actions_of(best)
        self._queue = list(plan[:cfg.replan_every])
        self.nominal = self._shift(best)

    def _shift(self, knots: np.ndarray) -> np.ndarray:
        """The knots of ``knots``' plan moved ``replan_every`` steps on (its last knot held)."""
        return self._shifted @ knots

    @torch.no_grad()
    def score(self, snap: dict, plans: np.ndarray) -> np.ndarray:
        """[samples] the summed reward of each plan [samples, horizon, act_dim] from ``snap``."""
        env, cfg = self.env, self.cfg
        restore(env, snap)
        env.observe()
        total = np.zeros(env.num_envs)
        alive = np.ones(env.num_envs, bool)
        for h in range(plans.shape[1]):
            _, reward, terminated, truncated, _ = env.step(
                torch.as_tensor(plans[:, h], dtype=torch.float32))
            reward, terminated = reward.numpy(), terminated.numpy().astype(bool)
            total += np.where(alive, reward, 0.0)
            total -= np.where(alive & terminated, cfg.fail_penalty, 0.0)
            alive &= ~(terminated | truncated.numpy().astype(bool))
            self.env_steps += env.num_envs
            if not alive.any():
                break
        return total
