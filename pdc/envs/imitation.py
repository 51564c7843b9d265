"""The motion-imitation task (PHC-X): track the motion library's clips on the humanoid.

Each env follows one clip from a random frame (reference-state initialisation); the reference
advances at the control rate (30 Hz, 4 physics substeps). Observation: proprioception and the goal
for the next reference frame, both in the root's heading frame (``observations.py``). Action:
PD targets = rest pose (zero) + scale * action, the scale half of each joint's range (absolute,
PHC's); with ``residual_actions`` PD targets = the next reference frame's joint angles + scale *
action, so a zero action already tracks the reference kinematically (``reference_action`` is that
offset in the absolute convention; a distilled prior learns absolute actions). Reward:
PHC's named terms (``imitation_terms.py``). Termination: a termination body (``termination_bodies``:
PHC-X's set, every body but the toes and finger segments) more than 0.25 m from its
reference, or an unstable simulation step; truncation (a time-out, bootstrapped by PPO): the end
of the clip or of ``max_episode_steps``.

Two array kinds, one code path: by default the step's math runs in NumPy on the host (the C
backend's fast path); with ``device_resident`` the simulator's state is read as torch tensors on
its device (``Simulator.torch_state``: the GPU with MuJoCo Warp), the reference clips live there
too, and the observation, reward, termination, PD-target and reset-state math runs there, so
the step moves no state through the host (the episode bookkeeping, a few ints per env, stays on
the host, and so do the draws of the resets: clip, frame and pose noise). The functions are the
same (``observations``, ``imitation_terms``: the array API).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import torch
from array_api_compat import array_namespace

from pdc.config import from_dict
from pdc.data import rotations as rot
from pdc.data.motionlib import STANDING_SPEED, MotionLibrary
from pdc.envs import imitation_terms as terms
from pdc.envs.arrays import DeviceArrays, as_tensor, host
from pdc.envs.observations import imitation_goal, proprioception
from pdc.envs.terms import TermConfig, combine
from pdc.humanoid import skeleton as sk
from pdc.sim.base import Simulator


def _default_rewards() -> dict:
    return {"body_pos": {"weight": 0.5, "params": {"k": 100.0}},
            "body_rot": {"weight": 0.3, "params": {"k": 10.0}},
            "body_vel": {"weight": 0.1, "params": {"k": 0.1}},
            "body_angvel": {"weight": 0.1, "params": {"k": 0.1}},
            "power": {"weight": -0.00005, "params": {}}}


@dataclass(frozen=True)
class ImitationConfig:
    """The imitation task (a part of the ``train_imitator`` params section)."""

    num_envs: int = 16
    max_episode_steps: int = 300
    termination_distance: float = 0.25  # m, any termination body from its reference
    # the bodies whose distance ends an episode (empty: every body); default PHC-X's set, no
    # toes and no finger segments
    termination_bodies: tuple[str, ...] = sk.TERMINATION_BODIES
    action_scale: float = 1.0  # times half of each joint's range
    residual_actions: bool = False  # PD targets relative to the next reference pose (not PHC's)
    # residual actions only: the base target also leads by (kd / kp) x the next frame's joint
    # velocity, so the PD law damps toward the reference velocity, kp (q_ref - q) + kd (qd_ref -
    # qd), not toward rest (docs/imitation.md; not PHC's, whose PD damps toward zero)
    velocity_feedforward: bool = False
    reset_pose_noise: float = 0.0  # rad: std of Gaussian noise on the joint angles at a reset
    power_grace_steps: int = 3  # no power penalty in an episode's first steps (PHC)
    # observations, rewards, terminations and PD targets in torch on the simulator's device
    # (docs/gpu_backend.md); off: NumPy on the host
    device_resident: bool = False
    # hard-negative clip sampling (PHC samples the clips it fails on more often): the share of
    # resets whose clip is drawn in proportion to its recent termination rate per step; the
    # rest are uniform. 0: every clip equally often
    hard_negative: float = 0.0
    hard_negative_decay: float = 0.999  # per step: the rate's memory, ~1/(1 - decay) steps
    rewards: dict = field(default_factory=_default_rewards)


class ImitationEnv(DeviceArrays):
    """Batched imitation env over a ``Simulator`` (the ``pdc.rl`` VecEnv contract)."""

    def __init__(self, cfg: ImitationConfig, library: MotionLibrary, sim: Simulator,
                 rng: np.random.Generator):
        if sim.num_envs != cfg.num_envs:
            raise ValueError(f"simulator has {sim.num_envs} envs, config asks {cfg.num_envs}")
        self.cfg, self.lib, self.sim, self.rng = cfg, library, sim, rng
        self.num_envs = cfg.num_envs
        self.reward_cfg = {k: from_dict(TermConfig, v, f"rewards.{k}")
                           for k, v in cfg.rewards.items()}
        self.termination_ids = termination_body_ids(cfg.termination_bodies)
        f = library.frames
        self._ref = {k: f[k].astype(np.float64) for k in
                     ("root_pos", "root_quat", "dof_pos", "dof_vel", "body_pos", "body_quat",
                      "body_vel", "body_angvel")}
        lo, hi = sim.ctrl_range[:, 0], sim.ctrl_range[:, 1]
        self.ctrl_lo, self.ctrl_hi = lo, hi
        self.action_scale = cfg.action_scale * 0.5 * (hi - lo)
        self.kp, self.kd = sim.pd_gains
        self.velocity_lead = self.kd / np.maximum(self.kp, 1e-9)  # s, per actuator
        self._init_device(cfg.device_resident)  # the step's math: host (NumPy) or device
        self._task_ref, self._task_ref_of = None, None  # _ref on the device, and its source
        self._k = {k: self._to_task(v) for k, v in
                   (("lo", lo), ("hi", hi), ("scale", self.action_scale), ("kp", self.kp),
                    ("kd", self.kd), ("lead", self.velocity_lead))}
        self.clip = np.zeros(self.num_envs, dtype=np.int64)
        self.start = np.zeros(self.num_envs, dtype=np.int64)  # global frame at episode start
        self.t = np.zeros(self.num_envs, dtype=np.int64)
        self.targets = self._to_task(np.zeros((self.num_envs, sim.nu)))
        # per clip, decayed counts of simulated steps and terminations (hard-negative sampling)
        self.clip_steps = np.zeros(library.num_clips)
        self.clip_terms = np.zeros(library.num_clips)
        self.auto_reset = True  # False: finished envs keep going (evaluation)
        self.act_dim = sim.nu
        self.obs_dim = int(self.observe().shape[1])

    # -- reference ---------------------------------------------------------------------------
    def _frame(self, offset: int = 0) -> np.ndarray:
        """Global library frame of each env's reference ``offset`` steps ahead, clamped to
        the clip's last frame."""
        last = self.lib.clip_start[self.clip] + self.lib.clip_length[self.clip] - 1
        return np.minimum(self.start + self.t + offset, last)

    def _ref_at(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        return {k: v[frames] for k, v in self._ref.items()}

    def _task_ref_at(self, frames: np.ndarray) -> dict:
        """The reference at ``frames`` in the task's array kind (host NumPy or device torch)."""
        if not self.device_resident:
            return self._ref_at(frames)
        if self._task_ref_of is not self._ref:  # first use, or the reference was swapped
            self._task_ref = {k: self._to_task(v) for k, v in self._ref.items()}  # (DAgger's
            self._task_ref_of = self._ref                                           # noise)
        index = torch.from_numpy(np.asarray(frames)).to(self.device)
        return {k: v[index] for k, v in self._task_ref.items()}

    # -- the task's array kind ---------------------------------------------------------------
    def set_device_resident(self, resident: bool) -> None:
        """Move the step's math to the simulator's device (True) or to the host (False), in
        the middle of a run: the PD targets follow, the reference is copied on first use."""
        targets = host(self.targets).astype(np.float64)
        self._init_device(resident)
        self.cfg = dataclasses.replace(self.cfg, device_resident=self.device_resident)
        self._k = {k: self._to_task(host(v)) for k, v in self._k.items()}
        self._task_ref, self._task_ref_of = None, None
        self.targets = self._to_task(targets)

    def reference_body_pos(self) -> np.ndarray:
        """[N, 52, 3] reference body positions at the current step, world."""
        return self._ref["body_pos"][self._frame()]

    def body_positions(self):
        """(simulated, reference) body positions [N, 52, 3] at the current step, world, in
        the task's array kind (device tensors when ``device_resident``): the evaluation's
        per-frame error without a host copy of the state."""
        sim = self._state().body_pos
        return sim, self._task_ref_at(self._frame())["body_pos"]

    def at_clip_end(self) -> np.ndarray:
        """[N] bool: the reference has reached its clip's last frame."""
        last = self.lib.clip_start[self.clip] + self.lib.clip_length[self.clip] - 1
        return self.start + self.t >= last

    # -- resets ------------------------------------------------------------------------------
    def reset_to(self, env_ids: np.ndarray, clips: np.ndarray, frames: np.ndarray) -> None:
        """Put envs at frame ``frames`` (within the clip) of clips ``clips``, in the
        reference state."""
        env_ids = np.asarray(env_ids, dtype=np.int64)
        if env_ids.size == 0:
            return
        self.clip[env_ids] = clips
        self.start[env_ids] = self.lib.clip_start[clips] + frames
        self.t[env_ids] = 0
        ref = self._task_ref_at(self.start[env_ids])  # on the device when device_resident
        dof = ref["dof_pos"]
        xp = array_namespace(dof)
        if self.cfg.reset_pose_noise > 0:  # start off the reference: the goal has to be used
            noise = self.rng.normal(0.0, self.cfg.reset_pose_noise, tuple(dof.shape))
            dof = xp.clip(dof + self._to_task(noise), self._k["lo"], self._k["hi"])
        qpos = xp.concat([ref["root_pos"], ref["root_quat"], dof], axis=1)
        # MuJoCo's free joint: linear velocity in the world, angular velocity in the body frame
        ang_b = rot.quat_rotate(rot.quat_conj(ref["root_quat"]), ref["body_angvel"][:, 0])
        qvel = xp.concat([ref["body_vel"][:, 0], ang_b, ref["dof_vel"]], axis=1)
        self.sim.reset(env_ids, qpos, qvel)  # device tensors stay there (Simulator.reset)
        self.targets[env_ids] = xp.clip(ref["dof_pos"], self._k["lo"], self._k["hi"])

    def clip_probabilities(self) -> np.ndarray:
        """[num_clips] the reset distribution over clips: uniform, mixed with the share
        ``hard_negative`` in proportion to each clip's termination rate per step (a rate of
        (terminations + 1) / (steps + 100), so a clip not yet seen counts as 1 in 100)."""
        n = self.lib.num_clips
        uniform = np.full(n, 1.0 / n)
        m = self.cfg.hard_negative
        if m <= 0:
            return uniform
        rate = (self.clip_terms + 1.0) / (self.clip_steps + 100.0)
        return (1.0 - m) * uniform + m * rate / rate.sum()

    def _count_outcomes(self, terminated: np.ndarray) -> None:
        """Fold this step's steps and terminations into the decayed per-clip counts."""
        if self.cfg.hard_negative <= 0 or not self.auto_reset:  # training only, not evaluation
            return
        self.clip_steps *= self.cfg.hard_negative_decay
        self.clip_terms *= self.cfg.hard_negative_decay
        np.add.at(self.clip_steps, self.clip, 1.0)
        np.add.at(self.clip_terms, self.clip, terminated.astype(np.float64))

    def _reset_random(self, env_ids: np.ndarray) -> None:
        if len(env_ids) == 0:
            return
        if self.cfg.hard_negative > 0:
            clips = self.rng.choice(self.lib.num_clips, size=len(env_ids),
                                    p=self.clip_probabilities())
        else:  # the same draws as before the option existed
            clips = self.rng.integers(self.lib.num_clips, size=len(env_ids))
        span = np.maximum(self.lib.clip_length[clips] - 1, 1)
        frames = (self.rng.random(len(env_ids)) * span).astype(np.int64)
        self.reset_to(env_ids, clips, frames)

    def reset(self) -> torch.Tensor:
        self._reset_random(np.arange(self.num_envs))
        return self.observe()

    def observe(self) -> torch.Tensor:
        """[N, obs_dim] observation of the current state."""
        return as_tensor(self._observe(self._state()))

    def state_dict(self) -> dict:
        """Everything needed to continue exactly here (checkpoints): episode bookkeeping and
        the simulator's state."""
        state = self.sim.state()
        arrays = {"clip": self.clip, "start": self.start, "t": self.t,
                  "targets": host(self.targets),
                  "qpos": state.qpos, "qvel": state.qvel, "clip_steps": self.clip_steps,
                  "clip_terms": self.clip_terms}
        return {k: torch.from_numpy(np.array(v)) for k, v in arrays.items()}  # torch: safe load

    def load_state_dict(self, d: dict) -> None:
        for key in ("clip", "start", "t"):
            getattr(self, key)[:] = np.asarray(d[key])
        self.targets[:] = self._to_task(np.asarray(d["targets"], dtype=np.float64))
        for key in ("clip_steps", "clip_terms"):  # absent from checkpoints older than them
            if key in d:
                getattr(self, key)[:] = np.asarray(d[key])
        self.sim.reset(np.arange(self.num_envs), np.asarray(d["qpos"]), np.asarray(d["qvel"]))
        self.sim.set_targets(self.targets)

    # -- step --------------------------------------------------------------------------------
    def mean_pose_action(self) -> np.ndarray:
        """[act_dim] the action whose PD targets are the mean joint angles of the library's
        standing frames (``MotionLibrary.standing_frames``: upright, slow; a standing pose, arms
        down): a better starting output for a policy than the T-pose. Over every frame, the
        mini library's reaches down to a table bent the mean pose over (it fell)."""
        mean = self._ref["dof_pos"][self.lib.standing_frames(STANDING_SPEED)].mean(axis=0)
        return np.clip(mean, self.ctrl_lo, self.ctrl_hi) / np.maximum(self.action_scale, 1e-6)

    def exploration_rad(self, sigma: float | np.ndarray) -> np.ndarray:
        """[act_dim] the PD-target noise in radians of an action noise ``sigma`` (action units):
        sigma x action_scale x half of each joint's range."""
        return np.asarray(sigma) * self.action_scale

    def reference_action(self) -> np.ndarray:
        """[N, act_dim] the absolute action whose PD targets are the next reference frame's
        joint angles (unclipped), led by (kd / kp) x its joint velocities with
        ``velocity_feedforward``: a residual action ``a`` is the absolute action
        ``a + reference_action()``."""
        nxt = self._task_ref_at(self._frame(1))
        base = nxt["dof_pos"]
        if self.cfg.velocity_feedforward:
            base = base + self._k["lead"] * nxt["dof_vel"]
        return base / array_namespace(base).maximum(self._k["scale"], 1e-6)

    def actions_to_targets(self, actions: np.ndarray) -> np.ndarray:
        """PD targets [N, nu] of the policy's actions [N, act_dim] (residual or absolute, as
        the config says), clipped to the joint ranges."""
        if self.cfg.residual_actions:
            actions = actions + self.reference_action()
        k = self._k
        return array_namespace(actions).clip(k["scale"] * actions, k["lo"], k["hi"])

    def step(self, actions):
        """The VecEnv step; its tensors are on ``self.device`` (the host unless
        ``device_resident``)."""
        if self.device_resident:
            actions = torch.as_tensor(actions).to(self.device, self.sim.torch_dtype)
        else:
            actions = np.asarray(actions.detach().cpu().numpy() if torch.is_tensor(actions)
                                 else actions, dtype=np.float64)
        self.targets = self.actions_to_targets(actions)
        self.sim.set_targets(self.targets)
        unstable = self.sim.step()
        self.t += 1
        state = self._state()
        ref = self._task_ref_at(self._frame())
        k = self._k
        ctx = {"body_pos": state.body_pos, "body_quat": state.body_quat,
               "body_vel": state.body_vel, "body_angvel": state.body_angvel,
               "ref_pos": ref["body_pos"], "ref_quat": ref["body_quat"],
               "ref_vel": ref["body_vel"], "ref_angvel": ref["body_angvel"],
               "torque": k["kp"] * (self.targets - state.dof_pos) - k["kd"] * state.dof_vel,
               "dof_vel": state.dof_vel}
        xp = array_namespace(state.body_pos)
        reward, parts = combine(terms.REWARD_TERMS, self.reward_cfg, ctx)
        if "power" in parts:  # as PHC: the first steps after a reset settle, not spend power
            grace = self._to_task(self.t <= self.cfg.power_grace_steps)
            reward = reward - xp.where(grace, parts["power"], 0.0)
            parts["power"] = xp.where(grace, 0.0, parts["power"])
        far = self.far_from_reference(state.body_pos, ref["body_pos"])
        terminated = host(far) | unstable  # the bookkeeping's (a bool per env)
        self._count_outcomes(terminated)
        truncated = ~terminated & (self.at_clip_end() | (self.t >= self.cfg.max_episode_steps))
        obs = self._observe(state)
        done = np.flatnonzero(terminated | truncated)
        error = xp.mean(xp.linalg.vector_norm(state.body_pos - ref["body_pos"], axis=-1))
        info = {"reward_terms": {k: as_tensor(v, np.float32) for k, v in parts.items()},
                "metrics": {"unstable": float(unstable.sum()), "mean_body_error_m": float(error)},
                "final_obs": as_tensor(obs).clone()}
        if done.size and self.auto_reset:
            self._reset_random(done)
            obs[done] = self._observe(self._state().rows(done), done)
        return (as_tensor(obs), as_tensor(reward, np.float32),
                as_tensor(self._to_task(terminated)), as_tensor(self._to_task(truncated)),
                info)

    def far_from_reference(self, body_pos_w, ref_pos_w):
        """[N] bool: a termination body is more than ``termination_distance`` from its
        reference (positions [N, 52, 3], world)."""
        ids = self.termination_ids
        distance = terms.max_body_distance(body_pos_w[:, ids], ref_pos_w[:, ids])
        return distance > self.cfg.termination_distance

    def _observe(self, state, env_ids: np.ndarray | None = None):
        """Observations [len(state), obs_dim] of ``state``, the state of envs ``env_ids``
        (all when None), float32, in the state's array kind."""
        frames = self._frame(1)
        nxt = self._task_ref_at(frames if env_ids is None else frames[env_ids])
        prop = proprioception(state.body_pos, state.body_quat, state.body_vel,
                              state.body_angvel, state.contact_force)
        goal = imitation_goal(state.body_pos, state.body_quat, state.body_vel,
                              state.body_angvel, nxt["body_pos"], nxt["body_quat"],
                              nxt["body_vel"], nxt["body_angvel"])
        xp = array_namespace(prop, goal)
        return xp.astype(xp.concat([prop, goal], axis=1), xp.float32)


def termination_body_ids(names: tuple[str, ...]) -> np.ndarray:
    """Body indices [K] of the termination bodies (every body when ``names`` is empty)."""
    unknown = [n for n in names if n not in sk.BODY_NAMES]
    if unknown:
        raise ValueError(f"termination_bodies: unknown body name(s) {', '.join(unknown)}; "
                         f"known: {', '.join(sk.BODY_NAMES)}")
    if not names:
        return np.arange(sk.NUM_BODIES)
    return np.array([sk.BODY_NAMES.index(n) for n in names])
