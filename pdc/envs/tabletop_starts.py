"""The tabletop task's episode starts (``TabletopEnv`` and the kitchen's ``KitchenEnv`` mix
them in): standing library frames as humanoid starts, turned to a heading and moved to a spawn
point; objects at their GRAB resting orientation turned so the pre-grasp faces the humanoid;
object positions on the table; kept starts: the fixed start (``fixed_start``: every episode
from the env's first start, the smallest task) and the start curriculum (``start_pool``: a
pool of kept starts growing to fresh draws over training)."""

from __future__ import annotations

import numpy as np

from pdc.data import rotations as rot
from pdc.data.motionlib import MotionLibrary
from pdc.envs.arrays import host
from pdc.envs.observations import heading_inverse
from pdc.sim.frames import free_qvel_from_world


class StartPoses:
    """Needs ``cfg.standing_speed``, ``_starts`` (``_standing_frames``' result), ``qpos0``,
    ``hq`` / ``hv`` (the humanoid's qpos / qvel slices), ``sim`` and ``scene.grasps``; the
    kept starts (``_start_from_pool``) also ``rng``, the episode arrays of ``_POOL_KEYS``,
    ``_to_task`` and ``_start_pool`` (None until a start is kept)."""

    _POOL_KEYS = ("obj", "seq", "goal", "obj_start", "targets")
    start_progress: float | None = None  # the runner's iteration / iterations (None: off)

    def set_progress(self, progress: float | None) -> None:
        """The training progress (0-1) the start curriculum reads (``Runner`` calls it each
        iteration; ``run_episodes`` sets None, the full task, while it evaluates)."""
        self.start_progress = None if progress is None else float(progress)

    def _pool_size(self) -> int:
        """How many kept starts the episodes now starting share: 1 with ``fixed_start``; with
        the start curriculum (``start_pool`` > 0) ``start_pool`` growing geometrically to
        ``start_pool_last`` as the progress reaches ``start_pool_until``; 0 (fresh draws, the
        full task) from then on, or while no progress is set."""
        cfg = self.cfg
        if cfg.fixed_start:
            return 1
        first, p = cfg.start_pool, self.start_progress
        if first <= 0 or p is None or p >= cfg.start_pool_until:
            return 0
        return int(round(first * (cfg.start_pool_last / first) ** (p / cfg.start_pool_until)))

    def _start_from_pool(self, ids: np.ndarray, n: int) -> None:
        """Kept starts (``fixed_start``, the start curriculum) for the envs ``ids`` whose
        fresh starts were just drawn: while fewer than ``n`` starts are kept, the first of
        ``ids`` keep theirs and join the pool (kept in checkpoints); the others start from one
        of the first ``n`` kept starts, uniformly (always the first when ``n`` is 1)."""
        pool = self._start_pool
        new = ids[:max(n - (0 if pool is None else len(pool["obj"])), 0)]
        if new.size:
            st = self.sim.state()
            rows = {"qpos": st.qpos[new].copy(), "qvel": st.qvel[new].copy(),
                    **{k: np.array(host(getattr(self, k))[new]) for k in self._POOL_KEYS}}
            pool = self._start_pool = rows if pool is None else {
                k: np.concatenate([pool[k], rows[k]]) for k in pool}
        rest = ids[new.size:]
        if not rest.size:
            return
        pick = np.zeros(rest.size, np.int64) if n == 1 else self.rng.integers(n, size=rest.size)
        for key in self._POOL_KEYS:
            v = pool[key][pick]
            getattr(self, key)[rest] = self._to_task(v) if key == "targets" else v
        self.sim.reset(rest, pool["qpos"][pick], pool["qvel"][pick])

    def _standing_frames(self, lib: MotionLibrary) -> dict[str, np.ndarray]:
        f = lib.frames
        ids = lib.standing_frames(self.cfg.standing_speed)  # upright, slow
        keys = ("root_pos", "root_quat", "dof_pos", "dof_vel", "body_vel", "body_angvel")
        return {k: f[k][ids].astype(np.float64) for k in keys}

    def _humanoid_start(self, f: np.ndarray, xy: np.ndarray, yaw: np.ndarray):
        """Full-model (qpos [K, nq], qvel [K, nv]): the standing library frames ``f`` [K]
        (indices into ``_starts``) with the root moved to ``xy`` [K, 2] and the heading turned
        to ``yaw`` [K] (velocities turned with it); the rest at the model's default pose."""
        s, k = self._starts, len(xy)
        q_inv = heading_inverse(s["root_quat"][f])
        turn = rot.quat_mul(yaw_quat(yaw), q_inv)  # heading -> yaw
        root_quat = rot.quat_normalize(rot.quat_mul(turn, s["root_quat"][f]))
        root_pos = np.c_[xy, s["root_pos"][f, 2]]
        qpos = np.tile(self.qpos0, (k, 1))
        qvel = np.zeros((k, self.sim.nv))
        qpos[:, self.hq] = np.concatenate([root_pos, root_quat, s["dof_pos"][f]], axis=1)
        root_qvel = free_qvel_from_world(root_quat, rot.quat_rotate(turn, s["body_vel"][f, 0]),
                                         rot.quat_rotate(turn, s["body_angvel"][f, 0]))
        qvel[:, self.hv] = np.concatenate([root_qvel, s["dof_vel"][f]], axis=1)
        return qpos, qvel

    def _facing_quat(self, seq: np.ndarray, noise: np.ndarray,
                     direction: np.ndarray | float = np.pi) -> np.ndarray:
        """[K, 4] GRAB resting orientations turned about z so the used wrists' mean offset from
        the object points along the world angle ``direction`` (default -x: toward the tabletop
        humanoid), plus ``noise`` rad."""
        g = self.scene.grasps
        q = g.object_quat_w[seq]
        wrist = rot.quat_rotate(q[:, None], g.hand_pos_o[seq, :, 0])  # [K, 2, 3]
        used = g.hand_used[seq][..., None]
        off = (wrist * used).sum(1) / np.maximum(used.sum(1), 1)
        yaw = direction - np.arctan2(off[:, 1], off[:, 0]) + noise
        return rot.quat_normalize(rot.quat_mul(yaw_quat(yaw), q))

    def _hand_spawn_y(self, seq: np.ndarray, xy: np.ndarray, quat: np.ndarray,
                      rng: np.random.Generator) -> np.ndarray:
        """[K] spawn y (``spawn_y: hand``) for objects at ``xy`` [K, 2] turned ``quat`` [K, 4]
        with pre-grasps ``seq`` [K]: the used wrists' mean pre-grasp y, less the shoulder's side
        offset (``cfg.spawn_shoulder_y``: + for the left hand, - for the right, 0 for both),
        plus U(-``cfg.spawn_hand_y``, +``cfg.spawn_hand_y``)."""
        g, cfg = self.scene.grasps, self.cfg
        wrist = rot.quat_rotate(quat[:, None], g.hand_pos_o[seq, :, 0])[..., 1]  # [K, 2] (L, R)
        used = g.hand_used[seq].astype(np.float64)
        n = np.maximum(used.sum(1), 1)
        target = xy[:, 1] + (wrist * used).sum(1) / n
        shoulder = cfg.spawn_shoulder_y * (used[:, 0] - used[:, 1]) / n  # both: 0
        return target - shoulder + rng.uniform(-cfg.spawn_hand_y, cfg.spawn_hand_y, len(seq))


def object_xy(rng: np.random.Generator, k: int, region_min: np.ndarray, region_max: np.ndarray,
              depth: float, half_width: float) -> np.ndarray:
    """[k, 2] uniform object positions on the table: the strip of the placement region within
    ``depth`` of its near edge (smallest x) and with |y| <= ``half_width``."""
    (x0, y0), (x1, y1) = region_min, region_max
    return rng.uniform([x0, max(y0, -half_width)], [min(x1, x0 + depth), min(y1, half_width)],
                       size=(k, 2))


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """[..., 4] rotations about z by ``yaw`` [...] rad."""
    yaw = np.asarray(yaw, dtype=np.float64)
    z = np.zeros_like(yaw)
    return np.stack([np.cos(yaw / 2), z, z, np.sin(yaw / 2)], axis=-1)
