"""The kitchen task: search a kitchen for the target, grasp it with the commanded hand(s), carry
it along the moving marker, let go; or find the red drawer handle and pull the drawer open
(docs/kitchen.md).

An episode: the humanoid stands at one of the kitchen's spawn points facing a uniformly random
direction (the target may be behind it: search has to emerge); up to ``objects_per_env`` objects
of the split rest on random placement locations (their pre-grasp side toward the open floor).
The episode is ``segments`` tasks of ``contact_start_s + carry_s + release_s`` (10 s, 300
frames) each; every segment a new target is chosen and the hand schedule restarts (so every
10 s the agent is told to let go and given a new target). Object tasks: the target is one of
the placed objects (the others are distractors), the marker waits above it until contact start,
then moves at constant speed to a point above another placement within
``transport_distance`` (across the counter) by contact end. Drawer tasks (in
``drawer_fraction`` of the envs, where the kitchen has drawers): the target is a drawer, its
handle masked red in the image; the pre-grasp is at the handle (position only: GRAB has no
hand pose for handles), one random hand is commanded, the marker sits where the handle is
when fully open, and the drawer term rewards the opening fraction.

Observations and actions are exactly the tabletop's (``pdc.envs.tabletop``): ``proprio``
[N, 868], ``privileged`` [N, 553] (for a drawer the "object" is the handle: its position, the
drawer's orientation, a zero shape code), the agent's view from ``render_view``; so a tabletop
policy runs here unchanged (perception as interface).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from pdc.data.motionlib import STANDING_SPEED, MotionLibrary
from pdc.envs import kitchen_terms as kt
from pdc.envs import tabletop_terms as tt
from pdc.envs.kitchen_episodes import KitchenTracker
from pdc.envs.kitchen_scene import KitchenScene
from pdc.envs.latent import LatentActions
from pdc.envs.tabletop import (TabletopEnv, _default_rewards, _default_terminations, _rows,
                               _state_obs)
from pdc.sim.base import Simulator


def _kitchen_rewards() -> dict:
    return {**_default_rewards(), "drawer": {"weight": 1.0, "params": {}}}


@dataclass(frozen=True)
class KitchenConfig:
    """The kitchen task (the ``env`` part of the ``train_kitchen`` params)."""

    num_envs: int = 16                # per scene (a ``MultiSceneEnv`` holds one env per scene)
    split: str = "train"              # the objects' split
    action_space: str = "latent"      # latent (PULSE-X) | joints
    latent_basis: int = 0             # >0: act in that many residual-basis directions
    contact_start_s: float = 5.0      # search and reach: pick the target up by then
    carry_s: float = 4.0              # carry it along the marker
    release_s: float = 1.0            # let go; a segment is 10 s (300 frames) in all
    segments: int = 1                 # tasks per episode (a new target every segment)
    objects_per_env: int = 6          # on the counters: the target and distractors
    drawer_fraction: float = 0.5      # share of the envs whose task is a drawer
    goal_height: tuple[float, float] = (0.1, 0.35)  # m: marker above the support
    transport_distance: float = 0.6   # m: the marker's end within this of the start (x, y)
    min_separation: float = 0.2       # m between placed objects
    object_yaw_noise: float = 0.5     # rad about facing the open floor
    standing_speed: float = STANDING_SPEED  # m/s: upright library frames slower than this start
    far_distance: float = 0.25        # m, object to marker (the far_from_marker counter)
    lift_height: float = 0.05         # m above its start: the object counts as picked up
    success_distance: float = 0.25    # m: Succ_traj keeps the object this close to the marker
    drawer_success: float = 0.5       # opening fraction for Succ_drawer
    drawer_pregrasp: tuple[float, float] = (0.08, 0.03)  # m out of the handle: wrist, fingers
    search_fraction: float = 0.0005   # of camera 0's pixels on the target: Succ_search (4 at 80 px)
    future_step: float = 0.1          # s between the points of the future contact schedule
    sleep: bool = False               # MuJoCo's sleeping islands for objects and drawers at
                                      # rest (cpu backend; docs/sim.md, "Sleeping")
    rewards: dict = field(default_factory=_kitchen_rewards)
    terminations: dict = field(default_factory=_default_terminations)

    def steps(self, seconds: float, dt: float) -> int:
        return int(round(seconds / dt))


class KitchenEnv(TabletopEnv):
    """Batched kitchen env over a ``Simulator`` of ``scene.model`` (the VecEnv contract)."""

    def __init__(self, cfg: KitchenConfig, scene: KitchenScene, library: MotionLibrary,
                 sim: Simulator, rng: np.random.Generator, latent: LatentActions | None = None,
                 first_row: int = 0):
        """``first_row``: this env's first row in a larger batch (``MultiSceneEnv``): the
        drawer envs are spread over the whole batch, so one env per kitchen still gives
        ``drawer_fraction`` drawer tasks."""
        for name, lo, hi in (("drawer_fraction", 0.0, 1.0), ("objects_per_env", 1, 1e9),
                             ("segments", 1, 1e9)):
            if not lo <= getattr(cfg, name) <= hi:
                raise ValueError(f"kitchen env: {name} = {getattr(cfg, name)} out of range")
        self._init_task(cfg, scene, library, sim, rng, latent)
        self.segment_steps = self.episode_steps
        self.episode_steps = cfg.segments * self.segment_steps
        self._init_state()
        n, o = self.num_envs, len(scene.grasps.objects)
        self.scene_name = scene.scene.folder.name
        has_drawers = len(scene.drawers) > 0
        # the drawer envs: spread evenly over the whole batch (fixed per env)
        rows = first_row + np.arange(n)
        self.drawer_env = has_drawers & (np.floor((rows + 1) * cfg.drawer_fraction)
                                         > np.floor(rows * cfg.drawer_fraction))
        self.is_drawer = np.zeros(n, bool)
        self.drawer = np.zeros(n, np.int64)
        self.hands = np.zeros((n, 2), bool)
        self.placed = np.zeros((n, o), bool)
        self.obj_seq = np.zeros((n, o), np.int64)  # each placed object's pre-grasp
        self.goal_start = np.zeros((n, 3))
        self.goal_end = np.zeros((n, 3))
        self.segment = np.zeros(n, np.int64)
        self.hand_dist_best = np.zeros((n, 2))  # the approach term's best distance so far
        self.tracker = KitchenTracker(n)
        self.obs_dim = int(self.observe().shape[1])

    # -- episodes ------------------------------------------------------------------------------
    def _reset_envs(self, ids: np.ndarray):
        """New episodes in envs ``ids``: humanoid, objects, drawers closed, the first task."""
        k, rng, cfg, sc = ids.size, self.rng, self.cfg, self.scene
        s = self._starts
        f = rng.integers(len(s["root_pos"]), size=k)
        spawn = sc.spawns_w[rng.integers(len(sc.spawns_w), size=k)]
        yaw = rng.uniform(-np.pi, np.pi, size=k)
        qpos, qvel = self._humanoid_start(f, spawn[:, :2], yaw)  # drawers: closed (qpos0)
        self.placed[ids] = False
        for i, env in enumerate(ids):
            self._place_objects(env, qpos[i])
        self.sim.reset(ids, qpos, qvel)
        self.targets[ids] = np.clip(s["dof_pos"][f], self.ctrl_lo, self.ctrl_hi)
        self.segment[ids] = 0
        self._new_task(ids)
        return self.sim.state().rows(ids)

    def _place_objects(self, env: int, qpos: np.ndarray) -> None:
        """Put up to ``objects_per_env`` random objects on free placement locations (at least
        ``min_separation`` apart) in the qpos row of ``env``; the rest stay parked."""
        rng, sc, g = self.rng, self.scene, self.scene.grasps
        spots = sc.placements_w[rng.permutation(len(sc.placements_w))]
        chosen: list[np.ndarray] = []
        for spot in spots:
            if all(np.linalg.norm(spot[:2] - c[:2]) >= self.cfg.min_separation for c in chosen):
                chosen.append(spot)
            if len(chosen) == self.cfg.objects_per_env:
                break
        objects = rng.permutation(len(g.objects))[:len(chosen)]
        floor = sc.spawns_w[:, :2]
        for o, spot in zip(objects, chosen):
            seq = rng.choice(np.flatnonzero(g.object_index == o))
            away = floor[np.argmin(np.linalg.norm(floor - spot[:2], axis=1))] - spot[:2]
            quat = self._facing_quat(np.array([seq]), rng.uniform(
                -self.cfg.object_yaw_noise, self.cfg.object_yaw_noise, size=1),
                np.arctan2(away[1], away[0]))[0]
            z = spot[2] + sc.assets[o].rest_height(quat) + 2e-3
            a = sc.obj_qpos[o]
            qpos[a:a + 7] = np.r_[spot[:2], z, quat]
            self.placed[env, o] = True
            self.obj_seq[env, o] = seq

    def _new_task(self, ids: np.ndarray) -> None:
        """A new target for envs ``ids`` from their current state; the schedule restarts."""
        rng, cfg, sc = self.rng, self.cfg, self.scene
        state = self.sim.state().rows(ids)
        for i, env in enumerate(ids):
            drawer = bool(self.drawer_env[env]) or not self.placed[env].any()
            self.is_drawer[env] = drawer and len(sc.drawers) > 0
            if self.is_drawer[env]:
                self.drawer[env] = rng.integers(len(sc.drawers))
                self.hands[env] = np.arange(2) == rng.integers(2)
            else:
                self.obj[env] = rng.choice(np.flatnonzero(self.placed[env]))
                self.seq[env] = self.obj_seq[env, self.obj[env]]
                self.hands[env] = sc.grasps.hand_used[self.seq[env]]
        pos, _ = self._object_pose(state, ids)
        self.obj_start[ids] = pos
        self._plan_marker(ids, pos)
        self.t[ids] = 0
        self.goal[ids] = self.goal_start[ids]
        self.far_steps[ids] = 0
        self.touched[ids] = self.lifted[ids] = False
        self.hand_dist_prev[ids] = tt.hand_distance(*self._hand_and_pregrasp(state, ids)[::2])
        self.hand_dist_best[ids] = self.hand_dist_prev[ids]
        self.tracker.start(ids, pos[:, 2], self.is_drawer[ids])

    def _plan_marker(self, ids: np.ndarray, pos: np.ndarray) -> None:
        """The marker's path of envs ``ids`` (targets at ``pos`` [K, 3]): for an object from
        above it to above a placement within ``transport_distance`` on a support of about the
        same height; for a drawer the fully open handle position."""
        cfg, d, places = self.cfg, self.scene.drawers, self.scene.placements_w
        for i, env in enumerate(ids):
            if self.is_drawer[env]:
                j = self.drawer[env]
                self.goal_start[env] = self.goal_end[env] = (d.handle_w0[j]
                                                             + d.open_range[j] * d.axis_w[j])
                continue
            near = (np.linalg.norm(places[:, :2] - pos[i, :2], axis=1) <= cfg.transport_distance)
            near &= np.abs(places[:, 2] - (pos[i, 2] - 0.05)) < 0.15
            end = places[self.rng.choice(np.flatnonzero(near))] if near.any() else pos[i]
            h = self.rng.uniform(*cfg.goal_height, size=2)
            self.goal_start[env] = pos[i] + [0.0, 0.0, h[0]]
            self.goal_end[env] = np.r_[end[:2], end[2] + h[1]]

    # -- state pieces (overrides) --------------------------------------------------------------
    def hand_used(self, ids=None) -> np.ndarray:
        return self.hands[_rows(ids)]

    def _drawer_rows(self, ids=None) -> tuple[np.ndarray, np.ndarray]:
        """(positions in the ``ids`` rows of the envs with a drawer task, their drawers)."""
        rows = np.arange(self.num_envs)[_rows(ids)]
        dr = np.flatnonzero(self.is_drawer[rows])
        return dr, self.drawer[rows[dr]]

    def _handle_pos(self, state, dr: np.ndarray, j: np.ndarray) -> np.ndarray:
        """[len(dr), 3] the centre of drawer ``j``'s handle in state rows ``dr`` (world)."""
        d = self.scene.drawers
        return d.handle_w0[j] + state.qpos[dr, d.qpos_adr[j]][:, None] * d.axis_w[j]

    def _object_pose(self, state, ids=None):
        """The target's position [K, 3] and orientation [K, 4]: an object's origin, or a
        drawer's handle centre and the drawer's orientation."""
        pos, quat = super()._object_pose(state, ids)
        dr, j = self._drawer_rows(ids)
        if dr.size:
            pos[dr] = self._handle_pos(state, dr, j)
            quat[dr] = self.scene.drawers.quat_w[j]
        return pos, quat

    def drawer_open(self, state, ids=None) -> np.ndarray:
        """[K] the target drawer's opening fraction (0 for object tasks)."""
        rows = np.arange(self.num_envs)[_rows(ids)]
        d, j = self.scene.drawers, self.drawer[rows]
        if len(d) == 0:
            return np.zeros(len(rows))
        q = state.qpos[np.arange(len(rows)), d.qpos_adr[j]] / d.open_range[j]
        return np.where(self.is_drawer[rows], q, 0.0)

    def _hand_and_pregrasp(self, state, ids=None):
        """As the tabletop's; a drawer's pre-grasp puts the wrist ``drawer_pregrasp[0]`` and the
        finger joints ``[1]`` m out of the handle along the opening axis, any orientation."""
        hand_pos, hand_quat, pre_pos, pre_quat = super()._hand_and_pregrasp(state, ids)
        dr, j = self._drawer_rows(ids)
        if dr.size:
            axis = self.scene.drawers.axis_w[j]
            out = np.full(pre_pos.shape[2], self.cfg.drawer_pregrasp[1])
            out[0] = self.cfg.drawer_pregrasp[0]
            pre_pos[dr] = (self._handle_pos(state, dr, j)[:, None, None]
                           + out[None, None, :, None] * axis[:, None, None])
            pre_quat[dr] = hand_quat[dr]
        return hand_pos, hand_quat, pre_pos, pre_quat

    def _touch(self, state, ids=None) -> np.ndarray:
        touch = super()._touch(state, ids)
        dr, j = self._drawer_rows(ids)
        if dr.size:
            touch[dr] = state.sensordata[dr[:, None], self.scene.drawers.touch_adr[j]] > 0
        return touch

    def _shape_codes(self, ids=None) -> np.ndarray:
        """The objects' BPS codes; zeros for a drawer (in the privileged state)."""
        codes = super()._shape_codes(ids).copy()
        codes[self._drawer_rows(ids)[0]] = 0.0
        return codes

    def target_names(self, ids: np.ndarray) -> np.ndarray:
        """[K]: the object's name, or the drawer's body name for a drawer task."""
        names = super().target_names(ids).astype(object)
        if len(self.scene.drawers) == 0:
            return names
        drawers = np.asarray(self.scene.drawers.names, dtype=object)
        return np.where(self.is_drawer[ids], drawers[self.drawer[ids]], names)

    def target_geoms(self, ids: np.ndarray) -> list[np.ndarray]:
        """Per env of ``ids``: the target's geom ids (the object's, or the drawer's handle)."""
        d = self.scene.drawers
        return [d.handle_geoms[self.drawer[e]] if self.is_drawer[e]
                else self.scene.obj_geoms[self.obj[e]] for e in ids]

    def render_view(self, modality: str = "stereo", size: int | None = None) -> np.ndarray:
        """The agent's view (``pdc.envs.kitchen_view``); also counts the target's pixels for
        Succ_search."""
        from pdc.envs.kitchen_view import render_kitchen_view
        images, pixels = render_kitchen_view(self, modality, size)
        self.tracker.see(pixels, self.search_pixels(images.shape[-2] * images.shape[-3]))
        return images

    def search_pixels(self, image_pixels: int) -> int:
        """Target pixels that count as found in an image of ``image_pixels``."""
        return max(1, int(np.ceil(self.cfg.search_fraction * image_pixels)))

    # -- step ----------------------------------------------------------------------------------
    def _context(self, state) -> dict:
        ctx = super()._context(state)
        # a drawer is never lifted: for the release term it counts as taken once held
        ctx["picked"] = np.where(self.is_drawer, ctx["touched"], ctx["picked"])
        self.far_steps[self.is_drawer] = 0
        ctx["far_steps"] = self.far_steps.copy()
        ctx["is_drawer"] = self.is_drawer.copy()
        ctx["drawer_open"] = self.drawer_open(state)
        ctx["hand_dist_best"] = self.hand_dist_best.copy()  # before this step (kitchen_terms)
        self.hand_dist_best = np.minimum(self.hand_dist_best, ctx["hand_dist"])
        return ctx

    REWARD_TERMS = kt.REWARD_TERMS

    def _advance_goal(self) -> None:
        """The marker follows its path (``kitchen_terms.marker_path``)."""
        self.goal = kt.marker_path(self.goal_start, self.goal_end, self.t, self.contact_start,
                                   self.contact_end)

    def step(self, actions):
        cfg = self.cfg
        state, ctx, reward, terminated, info = self._simulate(actions)
        seg_end = self.t >= self.segment_steps
        last = self.segment >= cfg.segments - 1
        truncated = ~terminated & seg_end & last
        self.tracker.update(ctx, cfg.lift_height)
        groups = self.observation_groups(state)
        obs = _state_obs(groups)
        info["metrics"]["drawer_open"] = (float(ctx["drawer_open"][self.is_drawer].mean())
                                          if self.is_drawer.any() else 0.0)
        info["final_obs"] = obs.clone()
        ended = np.flatnonzero(terminated | seg_end)
        info["episode_metrics"] = self.tracker.finish(
            ended, ~terminated[ended], self.hands[ended], self.target_names(ended),
            cfg.success_distance, cfg.drawer_success, self.scene_name)
        nxt = np.flatnonzero(seg_end & ~terminated & ~last)
        if nxt.size:  # the same episode goes on with a new target
            self.segment[nxt] += 1
            self._new_task(nxt)
            groups["privileged"][nxt] = torch.from_numpy(self.privileged(state.rows(nxt), nxt))
            obs[nxt] = _state_obs({k: v[nxt] for k, v in groups.items()})
        done = np.flatnonzero(terminated | truncated)
        return self._finish_step(done, groups, obs, reward, terminated, truncated, info)

    # -- checkpoints ---------------------------------------------------------------------------
    _STATE_KEYS = TabletopEnv._STATE_KEYS + ("is_drawer", "drawer", "hands", "placed",
                                             "obj_seq", "goal_start", "goal_end", "segment",
                                             "hand_dist_best")

    def load_state_dict(self, d: dict) -> None:
        if "hand_dist_best" not in d["arrays"]:
            raise ValueError("a kitchen checkpoint from before the non-negative approach and "
                             "look_at terms (no hand_dist_best): its run was trained on other "
                             "rewards; empty the checkpoint folder (checkpoints/kitchen) to "
                             "train afresh")
        super().load_state_dict(d)
