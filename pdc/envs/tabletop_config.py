"""The tabletop task's config (the ``env`` part of the ``train_oracle`` / ``train_tabletop``
params) and the default reward terms and terminations it shares with the kitchen's
(docs/tabletop.md). ``pdc.envs.tabletop`` re-exports these names."""

from __future__ import annotations

from dataclasses import dataclass, field

from pdc.data.motionlib import STANDING_SPEED


def _default_rewards() -> dict:
    return {"approach": {"weight": 5.0, "params": {"radius": 0.2}},
            "pregrasp": {"weight": 1.0, "params": {"radius": 0.2, "w_pos": 0.5, "w_rot": 0.3,
                                                    "k_pos": 100.0, "k_rot": 100.0}},
            "object": {"weight": 1.0, "params": {"k": 5.0}},
            "release": {"weight": 1.0, "params": {}},
            "look_at": {"weight": 0.1, "params": {}}}


def _default_terminations() -> dict:
    return {"no_contact": {"grace_steps": 15}, "late_contact": {"grace_steps": 15},
            "far_from_marker": {"max_steps": 60}, "fallen": {"min_head_height": 0.6}}


@dataclass(frozen=True)
class TabletopConfig:
    """The tabletop task (a part of the ``train_oracle`` / ``train_tabletop`` params)."""

    num_envs: int = 16
    split: str = "train"
    action_space: str = "latent"      # latent (PULSE-X) | joints (ablation)
    latent_basis: int = 0             # >0: act in that many residual-basis directions
    grip_synergy: bool = False        # two more actions: each hand's full curl added to its
                                      # finger targets (pdc.envs.grip; docs/plan.md)
    contact_start_s: float = 2.0      # pick the object up by then (paper: 2 s)
    carry_s: float = 2.0              # then carry it to the marker (paper: 2 s)
    release_s: float = 1.0            # then let go; the episode ends after this
    goal_period_s: float = 2.0        # the marker moves this often
    goal_offset_xy: float = 0.2       # m: marker within this of the object's start (x, y)
    goal_height: tuple[float, float] = (0.1, 0.35)  # m above the table top
    object_depth: float = 0.15        # m: objects within this of the region's near edge (x)
    object_half_width: float = 0.25   # m: and |y| below this
    object_yaw_noise: float = 0.5     # rad, about the orientation facing the humanoid
    spawn_yaw_noise: float = 0.3      # rad, about facing the table
    spawn_y: str = "region"           # region: y anywhere in the scene's spawn region; hand:
    spawn_hand_y: float = 0.1         # the used wrists' pre-grasp (mean) lies in front of
    spawn_shoulder_y: float = 0.17    # their shoulder (this m to its side of the pelvis; both
                                      # hands: the centre), plus U(-spawn_hand_y, +) m
    standing_speed: float = STANDING_SPEED  # m/s: upright library frames slower than this start
    far_distance: float = 0.25        # m, object to marker (the far_from_marker counter)
    lift_height: float = 0.05         # m above its start: the object counts as picked up
    success_distance: float = 0.25    # m to the marker: the object reached it
    future_step: float = 0.1          # s between the points of the future contact schedule
    device_resident: bool = False     # the step's math in torch on the simulator's device
    sleep: bool = False               # MuJoCo's sleeping islands: objects at rest (parked, or
                                      # waiting on the table) leave the pipeline until touched
                                      # (cpu backend; docs/sim.md, "Sleeping")
    observe_pregrasp: bool = False    # the oracle also reads each used wrist's offset to its
                                      # pre-grasp (+18 privileged dims; docs/tabletop.md)
    action_repeat: int = 1            # control steps each action is held for (one decision:
                                      # rewards summed; docs/tabletop.md)
    fixed_start: bool = False         # every episode from the env's first start (object,
                                      # pose, spawn): the smallest task (docs/tabletop.md)
    start_pool: int = 0               # >0, the start curriculum: training episodes share this
    start_pool_last: int = 1024       # many kept starts at first, growing geometrically to
    start_pool_until: float = 0.5     # start_pool_last, then fresh draws from this fraction of
                                      # the run (evaluations: fresh; docs/tabletop.md)
    rewards: dict = field(default_factory=_default_rewards)
    terminations: dict = field(default_factory=_default_terminations)

    def steps(self, seconds: float, dt: float) -> int:
        return int(round(seconds / dt))
