"""The tabletop task: reach an object on a table with the commanded hand(s), pick it up, carry it
to a 3D goal marker, put it down (docs/tabletop.md).

Each episode: the humanoid stands at a random point of the scene's spawn region (``spawn_y:
hand``: at a y that puts the commanded hand's shoulder in front of its pre-grasp) in a
standing pose from the motion library, facing the table (yaw noise), one object of the split rests on the
table at its GRAB resting orientation (turned about z so its pre-grasp faces the humanoid) with
one of its pre-grasps; the schedule gives ``contact_start`` (pick up by then) and
``contact_end`` (let go from then); the goal marker is sampled above the table near the object
and moved every ``goal_period_s``.

Observation groups (``observation_groups``): ``proprio`` [N, 868] (``pdc.envs.latent``), the
``privileged`` task state of the oracle [N, 553] (object position, 6-D rotation, BPS code, goal,
hand commands, future contact schedule; heading frame; with ``observe_pregrasp`` [N, 571], the
used wrists' offsets to their pre-grasps added), and the ``image`` (``render_view``, only
when asked). ``obs`` (the VecEnv observation) is ``concat(proprio, privileged)``: this is the
state oracle's env; a visual policy reads ``proprio`` and the image only.

Action: a 48-D latent through the frozen PULSE-X decoder (``action_space: latent``), or the
153 PD targets directly in the imitation convention (``joints``, the ablation).

``device_resident`` (the state oracle): the state is read as torch tensors on the simulator's
device (``Simulator.torch_state``), and the hands and pre-grasps, the reward and termination
terms, the observation groups, the decoder and the PD targets are computed there; the episode
bookkeeping (phase, counters, goal, the episode results: a few numbers per env) and the resets
stay on the host. The functions are the NumPy path's (the array API); off, everything is NumPy.
"""

from __future__ import annotations

import numpy as np
import torch
from array_api_compat import array_namespace

from pdc.config import from_dict
from pdc.data import rotations as rot
from pdc.data.motionlib import MotionLibrary
from pdc.envs import schedule as sch
from pdc.envs import tabletop_terms as tt
from pdc.envs.arrays import DeviceArrays, as_tensor, host
from pdc.envs.decisions import held_step
from pdc.envs.grip import synergies as grip_synergies
from pdc.envs.latent import LatentActions, proprioception_of
from pdc.envs.observations import heading_inverse, rot6d, to_heading
from pdc.envs.tabletop_config import (TabletopConfig, _default_rewards,  # noqa: F401 (re-exported)
                                      _default_terminations)
from pdc.envs.tabletop_episodes import EpisodeTracker
from pdc.envs.tabletop_starts import StartPoses, object_xy
from pdc.envs.tabletop_scene import TabletopScene
from pdc.envs.terms import TermConfig, combine
from pdc.humanoid import skeleton as sk
from pdc.sim.base import Simulator

HEAD = sk.BODY_NAMES.index("Head")
FUTURE_STEPS = 10  # the oracle's future contact schedule: 10 points ...


class TabletopEnv(StartPoses, DeviceArrays):
    """Batched tabletop env over a ``Simulator`` of ``scene.model`` (the VecEnv contract)."""

    observe_pregrasp = False  # the tabletop's config switches (the kitchen keeps these: its
    action_repeat = 1         # config has neither)

    def __init__(self, cfg: TabletopConfig, scene: TabletopScene, library: MotionLibrary,
                 sim: Simulator, rng: np.random.Generator, latent: LatentActions | None = None):
        if cfg.spawn_y not in ("region", "hand"):
            raise ValueError(f"spawn_y must be 'region' or 'hand', not {cfg.spawn_y!r}")
        self._init_task(cfg, scene, library, sim, rng, latent)
        if not 1 <= cfg.action_repeat < self.contact_start:  # an episode ends once a decision
            raise ValueError(f"action_repeat must be in [1, {self.contact_start}) (the steps "
                             f"to contact start), not {cfg.action_repeat}")
        if cfg.start_pool < 0 or not 0 < cfg.start_pool_until <= 1 or (
                cfg.start_pool and cfg.start_pool_last < cfg.start_pool):
            raise ValueError(f"the start curriculum needs start_pool >= 0, start_pool_last >= "
                             f"start_pool and start_pool_until in (0, 1], not {cfg.start_pool}, "
                             f"{cfg.start_pool_last}, {cfg.start_pool_until}")
        self.goal_period = max(1, cfg.steps(cfg.goal_period_s, sim.dt))
        self.observe_pregrasp, self.action_repeat = cfg.observe_pregrasp, cfg.action_repeat
        self._init_state()
        self.obs_dim = int(self.observe().shape[1])

    def _init_task(self, cfg, scene, library: MotionLibrary, sim: Simulator,
                   rng: np.random.Generator, latent: LatentActions | None) -> None:
        """What the tabletop and kitchen tasks share: checks, terms, schedule, action scaling,
        the standing starts, the head camera (``cfg``: a ``TabletopConfig`` or kitchen one)."""
        if sim.num_envs != cfg.num_envs:
            raise ValueError(f"simulator has {sim.num_envs} envs, config asks {cfg.num_envs}")
        if cfg.action_space not in ("latent", "joints"):
            raise ValueError(f"action_space must be 'latent' or 'joints', not "
                             f"{cfg.action_space!r}")
        if cfg.action_space == "latent" and latent is None:
            raise ValueError("action_space 'latent' needs the PULSE-X model (LatentActions)")
        self.cfg, self.scene, self.sim, self.rng, self.latent = cfg, scene, sim, rng, latent
        self.num_envs = n = cfg.num_envs
        self.reward_cfg = {k: from_dict(TermConfig, v, f"rewards.{k}")
                           for k, v in cfg.rewards.items()}
        self.term_cfg = {k: dict(v) for k, v in cfg.terminations.items()}
        dt = sim.dt
        self.contact_start = cfg.steps(cfg.contact_start_s, dt)
        self.contact_end = self.contact_start + cfg.steps(cfg.carry_s, dt)
        self.episode_steps = self.contact_end + cfg.steps(cfg.release_s, dt)
        self.future_offsets = np.arange(1, FUTURE_STEPS + 1) * max(1, cfg.steps(cfg.future_step,
                                                                                  dt))
        lo, hi = sim.ctrl_range[:, 0], sim.ctrl_range[:, 1]
        self.ctrl_lo, self.ctrl_hi = lo, hi
        scale = latent.action_scale if latent is not None else 1.0
        self.action_scale = scale * 0.5 * (hi - lo)
        self.grip = bool(getattr(cfg, "grip_synergy", False))  # the kitchen's config: none
        if self.grip and cfg.action_space != "latent":
            raise ValueError("grip_synergy adds to the latent action space (action_space: "
                             f"latent), not to {cfg.action_space!r}")
        self.act_dim = (latent.latent_dim + 2 * self.grip if cfg.action_space == "latent"
                        else sim.nu)
        self._starts = self._standing_frames(library)
        cam = scene.model.camera("head_cam")  # its position and view axis (-z), Head frame
        self.eye_local = cam.pos.copy()
        self.gaze_local = rot.quat_rotate(cam.quat.copy(), np.array([0.0, 0.0, -1.0]))
        self.hq, self.hv = sim.humanoid_qpos_slice, sim.humanoid_qvel_slice
        self.qpos0 = scene.model.qpos0.copy()
        # the step's math: host (NumPy) or device (torch); the kitchen's config has no switch
        self._init_device(getattr(cfg, "device_resident", False))
        if self.device_resident and latent is not None:
            latent.to(self.device)
        g = scene.grasps
        self._task = {k: self._to_task(v) for k, v in
                      (("hand_pos_o", g.hand_pos_o), ("hand_quat_o", g.hand_quat_o),
                       ("bps", g.bps), ("eye", self.eye_local), ("gaze", self.gaze_local),
                       ("lo", lo), ("hi", hi), ("scale", self.action_scale),
                       ("grip", grip_synergies()))}

    def _init_state(self) -> None:
        """The per-env episode state (zeros until ``reset``)."""
        n, sim = self.num_envs, self.sim
        self.t = np.zeros(n, np.int64)
        self.seq = np.zeros(n, np.int64)  # pre-grasp sequence (GraspSet row)
        self.obj = np.zeros(n, np.int64)  # object index
        self.goal = np.zeros((n, 3))
        self.obj_start = np.zeros((n, 3))
        self._start_pool: dict | None = None  # kept starts (fixed_start, start_pool)
        self.hand_dist_prev = np.zeros((n, 2))
        self.far_steps = np.zeros(n, np.int64)
        self.touched = np.zeros(n, bool)
        self.lifted = np.zeros(n, bool)  # picked up (the release term pays only then)
        self.targets = self._to_task(np.zeros((n, sim.nu)))
        self.tracker = EpisodeTracker(n)
        self.auto_reset = True
        self._pool = None  # the render pool of render_view, and its (modality, size)
        self.render_backend, self.render_device = "cpu", ""  # pdc.vision.factory
        self._pool_key: tuple | None = None
        self._proprio: torch.Tensor | None = None

    # -- resets ------------------------------------------------------------------------------
    def _reset_envs(self, ids: np.ndarray):
        """Start new episodes in envs ``ids``; returns their ``SimState`` rows."""
        k, rng, cfg, sc = ids.size, self.rng, self.cfg, self.scene
        g = sc.grasps
        # object, then one of its pre-grasps: objects equally often
        obj = rng.integers(len(g.objects), size=k)
        seq = np.array([rng.choice(np.flatnonzero(g.object_index == o)) for o in obj])
        # humanoid: a standing library frame moved to a spawn point, turned to face the table
        s = self._starts
        f = rng.integers(len(s["root_pos"]), size=k)
        spawn = rng.uniform(sc.spawn_min, sc.spawn_max, size=(k, 2))
        yaw = sc.spawn_yaw + rng.uniform(-cfg.spawn_yaw_noise, cfg.spawn_yaw_noise, size=k)
        # the object on the table, its pre-grasp turned toward the humanoid
        xy = object_xy(rng, k, sc.placement_min, sc.placement_max, cfg.object_depth,
                       cfg.object_half_width)
        quat = self._facing_quat(seq, rng.uniform(-cfg.object_yaw_noise, cfg.object_yaw_noise,
                                                  size=k))
        if cfg.spawn_y == "hand":  # the commanded hand's shoulder in front of its pre-grasp
            spawn[:, 1] = self._hand_spawn_y(seq, xy, quat, rng)
        qpos, qvel = self._humanoid_start(f, spawn, yaw)
        for i in range(k):
            o = obj[i]
            z = sc.table_top_z + sc.assets[o].rest_height(quat[i]) + 2e-3
            a = sc.obj_qpos[o]
            qpos[i, a:a + 7] = np.r_[xy[i], z, quat[i]]
        self.sim.reset(ids, qpos, qvel)
        self.targets[ids] = self._to_task(np.clip(s["dof_pos"][f], self.ctrl_lo, self.ctrl_hi))
        self.obj[ids], self.seq[ids], self.t[ids] = obj, seq, 0
        self.obj_start[ids] = qpos[np.arange(k)[:, None], sc.obj_qpos[obj][:, None]
                                   + np.arange(3)]
        self._new_goal(ids)
        self.far_steps[ids] = 0
        self.touched[ids] = self.lifted[ids] = False
        n = self._pool_size()
        if n:
            self._start_from_pool(ids, n)
        state = self._state().rows(ids)
        self.hand_dist_prev[ids] = host(tt.hand_distance(
            *self._hand_and_pregrasp(state, ids)[::2]))
        self.tracker.start(ids, self.obj_start[ids, 2])
        return state

    def _new_goal(self, ids: np.ndarray) -> None:
        cfg, sc = self.cfg, self.scene
        k = ids.size
        xy = self.obj_start[ids, :2] + self.rng.uniform(-cfg.goal_offset_xy, cfg.goal_offset_xy,
                                                        size=(k, 2))
        xy = np.clip(xy, sc.placement_min, sc.placement_max)
        z = sc.table_top_z + self.rng.uniform(*cfg.goal_height, size=k)
        self.goal[ids] = np.c_[xy, z]

    def reset(self) -> torch.Tensor:
        self._reset_envs(np.arange(self.num_envs))
        return self.observe()

    # -- state pieces --------------------------------------------------------------------------
    # ``ids``: the envs whose ``state`` rows are given (None: all of them)
    def _object_pose(self, state, ids=None) -> tuple[np.ndarray, np.ndarray]:
        """Positions [K, 3] and orientations [K, 4] of each env's object."""
        obj = self.obj[_rows(ids)]
        adr = self.scene.obj_qpos[obj][:, None] + np.arange(7)
        q = state.qpos[np.arange(len(obj))[:, None], adr]
        return q[:, :3], q[:, 3:]

    def _hand_and_pregrasp(self, state, ids=None):
        """(hand_pos [K, 2, 16, 3], hand_quat, pre_pos, pre_quat) world; the pre-grasp moves
        with the object."""
        seq = self.seq[_rows(ids)]
        hb = self.scene.hand_body_index
        pos, quat = self._object_pose(state, ids)
        hand_pos, hand_quat = state.body_pos[:, hb], state.body_quat[:, hb]
        pos_o, quat_o = self._task["hand_pos_o"][seq], self._task["hand_quat_o"][seq]
        xp = array_namespace(pos)
        qb = xp.broadcast_to(quat[:, None, None], pos_o.shape[:-1] + (4,))
        pre_pos = rot.quat_rotate(qb, pos_o) + pos[:, None, None]
        pre_quat = rot.quat_mul(xp.broadcast_to(quat[:, None, None], quat_o.shape), quat_o)
        return hand_pos, hand_quat, pre_pos, pre_quat

    def _touch(self, state, ids=None) -> np.ndarray:
        obj = self.obj[_rows(ids)]
        adr = self.scene.touch_adr[obj]  # [K, 2]
        return state.sensordata[np.arange(len(obj))[:, None], adr] > 0

    def _eye_gaze(self, state) -> tuple[np.ndarray, np.ndarray]:
        q = state.body_quat[:, HEAD]
        xp = array_namespace(q)
        eye = state.body_pos[:, HEAD] + rot.quat_rotate(q, xp.broadcast_to(self._task["eye"],
                                                                           (len(q), 3)))
        return eye, rot.quat_rotate(q, xp.broadcast_to(self._task["gaze"], (len(q), 3)))

    def hand_used(self, ids=None) -> np.ndarray:
        """[K, 2] bool: the hands the task asks for (L, R)."""
        return self.scene.grasps.hand_used[self.seq[_rows(ids)]]

    def commands(self, ids=None) -> np.ndarray:
        """[K, 2] hand commands (IDLE / READY / GRASP) now."""
        t, used = self.t[_rows(ids)], self.hand_used(ids)
        k = len(t)
        return sch.hand_commands(t, np.full(k, self.contact_start), np.full(k, self.contact_end),
                                 used)

    # -- observations --------------------------------------------------------------------------
    def privileged(self, state, ids=None):
        """[K, 553] float32 the oracle's task state, heading frame, relative to the root ([K, 571]
        with ``observe_pregrasp``; in the state's array kind)."""
        rows = _rows(ids)
        t, goal = self.t[rows], self._to_task(self.goal[rows])
        k = len(t)
        T = self._to_task
        root = state.body_pos[:, 0]
        q_inv = heading_inverse(state.body_quat[:, 0])
        pos, quat = self._object_pose(state, ids)
        obj_h = to_heading(q_inv, (pos - root)[:, None])[:, 0]
        goal_h = to_heading(q_inv, (goal - root)[:, None])[:, 0]
        rot_h = rot6d(rot.quat_mul(q_inv, quat))
        future = sch.future_contacts(t, np.full(k, self.contact_start),
                                     np.full(k, self.contact_end),
                                     self.hand_used(ids), self.future_offsets)
        parts = [obj_h, rot_h, self._shape_codes(ids), goal_h, goal_h - obj_h,
                 T(sch.one_hot_commands(self.commands(ids))), T(future.reshape(k, -1))]
        if self.observe_pregrasp:
            parts.append(self.pregrasp_offsets(state, ids, q_inv))
        xp = array_namespace(obj_h)
        return xp.astype(xp.concat([xp.astype(p, obj_h.dtype) for p in parts], axis=1),
                         xp.float32)

    def pregrasp_offsets(self, state, ids, q_inv):
        """[K, 18] per hand (L, R): the pre-grasp wrist's position less the wrist's (heading
        frame, m) and the pre-grasp wrist's orientation in the wrist's frame (6-D rotation);
        zeros for a hand the task does not use (``observe_pregrasp``)."""
        hand_pos, hand_quat, pre_pos, pre_quat = self._hand_and_pregrasp(state, ids)
        xp = array_namespace(hand_pos)
        offset = to_heading(q_inv, pre_pos[:, :, 0] - hand_pos[:, :, 0])  # [K, 2, 3]
        turn = rot6d(rot.quat_mul(rot.quat_conj(hand_quat[:, :, 0]), pre_quat[:, :, 0]))
        used = xp.astype(self._to_task(self.hand_used(ids)), offset.dtype)[..., None]
        return xp.reshape(xp.concat([offset, turn], axis=-1) * used, (offset.shape[0], 18))

    def target_names(self, ids: np.ndarray) -> np.ndarray:
        """[K] str: the name of each env's target (its object)."""
        return np.asarray(self.scene.grasps.objects)[self.obj[ids]]

    def _shape_codes(self, ids=None):
        """[K, P] the BPS shape code of each env's object."""
        return self._task["bps"][self.obj[_rows(ids)]]

    def observation_groups(self, state=None, ids=None) -> dict[str, torch.Tensor]:
        state = state if state is not None else self._state()
        prop = proprioception_of(state)
        return {"proprio": prop, "privileged": as_tensor(self.privileged(state, ids))}

    def observe(self) -> torch.Tensor:
        groups = self.observation_groups()
        self._proprio = groups["proprio"]
        return _state_obs(groups)

    def render_view(self, modality: str = "stereo", size: int | None = None) -> np.ndarray:
        """The agent's view with every overlay (``pdc.vision.view.agent_view``), uint8."""
        from pdc.envs.tabletop_view import render_agent_view
        return render_agent_view(self, modality, size)

    # -- step ----------------------------------------------------------------------------------
    def mean_pose_action(self) -> np.ndarray:
        """[153] the joint action (``action_space: joints``) whose PD targets are the mean of
        the library's standing poses: a starting output that stands, unlike the T-pose."""
        mean = np.clip(self._starts["dof_pos"].mean(axis=0), self.ctrl_lo, self.ctrl_hi)
        return mean / np.maximum(self.action_scale, 1e-6)

    def actions_to_targets(self, actions: torch.Tensor) -> np.ndarray:
        """PD targets [N, nu] of actions [N, act_dim]: the latent through the decoder (or the
        joint action), scaled to the joints' ranges; with ``grip_synergy`` the last two actions
        close the left and right hand (``pdc.envs.grip``), added after."""
        grip = None
        if self.grip:
            actions, grip = actions[:, :-2], actions[:, -2:]
        if self.cfg.action_space == "latent":
            actions = self.latent.actions(self._proprio, actions.float())
        host_kind = lambda x: (x.detach().to(self.device, self.sim.torch_dtype)  # noqa: E731
                               if self.device_resident
                               else x.detach().cpu().numpy().astype(np.float64))
        a, k = host_kind(actions), self._task
        xp = array_namespace(a)
        targets = xp.clip(k["scale"] * a, k["lo"], k["hi"])
        if grip is not None:
            targets = xp.clip(targets + host_kind(grip) @ k["grip"], k["lo"], k["hi"])
        return targets

    REWARD_TERMS = tt.REWARD_TERMS  # the registry ``combine`` reads (the kitchen adds drawer)

    def _advance_goal(self) -> None:
        """Move the marker after the clock ticked: a new goal every ``goal_period`` steps."""
        self._new_goal(np.flatnonzero(self.t % self.goal_period == 0))

    def _simulate(self, actions):
        """The part of a step the tabletop and kitchen share: act, step the physics and the
        clock, move the marker, then the reward and terminations of the new state. Returns
        (state, ctx, reward, terminated, info) with ``info``'s reward terms and metrics
        (``final_obs`` and the episode results are the caller's)."""
        actions = torch.as_tensor(actions)
        if self._proprio is None:
            self.observe()
        self.targets = self.actions_to_targets(actions)
        self.sim.set_targets(self.targets)
        unstable = self.sim.step()
        self.t += 1
        self._advance_goal()
        state = self._state()
        ctx = self._context(state)
        reward, parts = combine(self.REWARD_TERMS, self.reward_cfg, ctx)
        ends = {k: host(v) for k, v in tt.terminations(self.term_cfg, ctx).items()}
        terminated = np.logical_or.reduce([unstable, *ends.values()])
        self.hand_dist_prev = host(ctx["hand_dist"])
        info = {"reward_terms": {k: as_tensor(v, np.float32) for k, v in parts.items()},
                "metrics": {"unstable": float(unstable.sum()),
                            **{f"end_{k}": float(v.mean()) for k, v in ends.items()},
                            "hand_pregrasp_distance_m": self._approach_distance(ctx)}}
        return state, ctx, reward, terminated, info

    def step(self, actions):
        """One decision: the action held for ``action_repeat`` control steps
        (``pdc.envs.decisions.held_step``; one ``_step`` when it is 1)."""
        return held_step(self._step, actions, self.action_repeat)

    def _step(self, actions):
        """One control step (the VecEnv step when ``action_repeat`` is 1)."""
        state, ctx, reward, terminated, info = self._simulate(actions)
        truncated = ~terminated & (self.t >= self.episode_steps)
        self.tracker.update(self._host_ctx(ctx), self.t, self.contact_start,
                            self.cfg.lift_height, self.cfg.success_distance)
        groups = self.observation_groups(state)
        obs = _state_obs(groups)
        info["final_obs"] = obs.clone()
        done = np.flatnonzero(terminated | truncated)
        info["episode_metrics"] = self.tracker.finish(
            done, truncated[done], self.hand_used(done), self.target_names(done))
        return self._finish_step(done, groups, obs, reward, terminated, truncated, info)

    def _finish_step(self, done, groups, obs, reward, terminated, truncated, info):
        """Auto-reset the envs ``done`` (their rows of ``groups`` / ``obs`` become the new
        episodes' first observation) and return the VecEnv step tuple."""
        if done.size and self.auto_reset:
            fresh = self.observation_groups(self._reset_envs(done), done)
            groups["proprio"][done] = fresh["proprio"]
            obs[done] = _state_obs(fresh)
        self._proprio = groups["proprio"]
        return (obs, as_tensor(reward, np.float32), as_tensor(self._to_task(terminated)),
                as_tensor(self._to_task(truncated)), info)

    @staticmethod
    def _approach_distance(ctx: dict) -> float:
        """Mean used-hand distance to the pre-grasp over the envs still approaching (0 if
        none is)."""
        before = host(ctx["before"])
        if not before.any():
            return 0.0
        return float(host(tt.mean_used(ctx["hand_dist"], ctx["hand_used"]))[before].mean())

    _HOST_KEYS = ("before", "carry", "hand_used", "touch", "obj_pos", "target_pos", "hand_dist")

    def _host_ctx(self, ctx: dict) -> dict:
        """The context keys the episode tracker reads, on the host (``ctx`` itself there)."""
        if not self.device_resident:
            return ctx
        return {k: host(ctx[k]) for k in self._HOST_KEYS}

    def _context(self, state) -> dict:
        """The reward / termination context of this step (``tabletop_terms``); also advances
        the per-episode counters it reads (``touched``, ``far_steps``), so call it once a step."""
        hand_pos, hand_quat, pre_pos, pre_quat = self._hand_and_pregrasp(state)
        before, carry, after = sch.phase_masks(self.t, self.contact_start, self.contact_end)
        obj_pos, _ = self._object_pose(state)
        touch = self._touch(state)
        used = self.hand_used()
        held = tt.correct_touch(host(touch), used)
        self.touched |= held
        obj_host = host(obj_pos)
        rise = obj_host[:, 2] - self.obj_start[:, 2]
        self.lifted |= tt.picked_up(carry, held, rise, self.cfg.lift_height)
        far = carry & (np.linalg.norm(obj_host - self.goal, axis=-1) > self.cfg.far_distance)
        self.far_steps = np.where(far, self.far_steps + 1, 0)
        eye, gaze = self._eye_gaze(state)
        T = self._to_task  # the host's bookkeeping in the math's kind (itself on the host)
        return {"before": T(before), "carry": T(carry), "after": T(after), "hand_used": T(used),
                "hand_pos": hand_pos, "pre_pos": pre_pos, "hand_quat": hand_quat,
                "pre_quat": pre_quat, "hand_vel": state.body_vel[:, self.scene.hand_body_index],
                "hand_dist": tt.hand_distance(hand_pos, pre_pos),
                "hand_dist_prev": T(self.hand_dist_prev), "obj_pos": obj_pos,
                "obj_rise": T(rise), "obj_shift": T(obj_host - self.obj_start),
                "target_pos": T(self.goal.copy()), "touch": touch, "eye": eye, "gaze": gaze,
                "head_z": state.body_pos[:, HEAD, 2], "touched": T(self.touched.copy()),
                "picked": T(self.lifted.copy()),
                "since_start": T(self.t - self.contact_start),
                "since_end": T(self.t - self.contact_end), "far_steps": T(self.far_steps.copy())}

    # -- checkpoints ----------------------------------------------------------------------------
    _STATE_KEYS = ("t", "seq", "obj", "goal", "obj_start", "hand_dist_prev", "far_steps",
                   "touched", "lifted", "targets")
    _ADDED_KEYS = {"lifted"}  # absent from older checkpoints: left False there

    def state_dict(self) -> dict:
        state = self.sim.state()
        arrays = {k: host(getattr(self, k)) for k in self._STATE_KEYS}
        arrays.update(qpos=state.qpos, qvel=state.qvel)
        out = {"arrays": {k: torch.from_numpy(np.array(v)) for k, v in arrays.items()},
               "tracker": self.tracker.state_dict()}
        if self._start_pool is not None:
            out["start_pool"] = {k: torch.from_numpy(np.array(v)) for k, v in
                                 self._start_pool.items()}
        return out

    def load_state_dict(self, d: dict) -> None:
        a = d["arrays"]
        for key in self._STATE_KEYS:
            if key not in a and key in self._ADDED_KEYS:
                getattr(self, key)[...] = False
            elif key == "targets":
                self.targets[...] = self._to_task(np.asarray(a[key], dtype=np.float64))
            else:
                getattr(self, key)[...] = np.asarray(a[key])
        self.sim.reset(np.arange(self.num_envs), np.asarray(a["qpos"]), np.asarray(a["qvel"]))
        self.sim.set_targets(self.targets)
        self.tracker.load_state_dict(d["tracker"])
        if "start_pool" in d:
            self._start_pool = {k: np.asarray(v) for k, v in d["start_pool"].items()}
        elif "fixed_start" in d:  # older checkpoints: the one fixed start, unbatched
            self._start_pool = {k: np.asarray(v)[None] for k, v in d["fixed_start"].items()}
        self._proprio = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None


def _state_obs(groups: dict[str, torch.Tensor]) -> torch.Tensor:
    """The oracle's observation: ``concat(proprio, privileged)``."""
    return torch.cat([groups["proprio"], groups["privileged"]], dim=1)


def _rows(ids):
    """Index of the env rows ``ids`` (None: every env, as a view)."""
    return slice(None) if ids is None else ids
