"""AMASS body motion (+ GRAB hand motion) onto our humanoid: one clip at a time, vectorised
over frames.

Steps per clip: axis-angle to quaternions; resampling to the control rate with slerp; flat hands
replaced by a GRAB hand clip; the change of basis from SMPL axes (x left, y up, z forward) to
ours (x forward, y left, z up); Euler decomposition into hinge angles (finger angles clipped to
their anatomical ranges); forward kinematics through MuJoCo; a height shift so the lowest sole
point touches z = 0; finite-difference velocities; cleaning checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pdc.data import rotations as rot
from pdc.data.amass import AmassMotion
from pdc.data.grab import HandClip
from pdc.humanoid import kinematics as kin
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import sole_points


@dataclass(frozen=True)
class RetargetConfig:
    """The ``retarget`` params section."""

    seed: int = 0
    fps: float = 30.0  # control rate of the motion library
    min_length_s: float = 1.0  # shorter clips are dropped
    max_floor_offset: float = 0.10  # m: usual foot height above the clip's lowest point
    max_joint_speed: float = 100.0  # rad/s, any joint: above human maxima (throws ~120)
    max_root_speed: float = 12.0  # m/s
    min_upright: float = 0.5  # mean z of the pelvis's up axis; below: lying or a y-up world
    smplx_model: str = ""  # optional SMPLX_NEUTRAL.npz for exact bone offsets


@dataclass
class Clip:
    """One retargeted clip at ``fps``; arrays [F, ...] as in motions.npz (docs/artifacts.md)."""

    name: str
    source: str
    hands: str  # "own" (the file's finger motion), a GRAB clip name, or "none"
    root_pos: np.ndarray
    root_quat: np.ndarray
    dof_pos: np.ndarray
    dof_vel: np.ndarray
    body_pos: np.ndarray
    body_quat: np.ndarray
    body_vel: np.ndarray
    body_angvel: np.ndarray
    finger_clipped: float = 0.0  # fraction of finger angles clipped to their ranges


class DroppedClip(Exception):
    """A clip removed by cleaning; ``reason`` is a key of stats.json's ``dropped``."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


_Q_C_T = rot.matrix_to_quat(sk.SMPL_TO_HUMANOID.T)  # SMPL axes <- humanoid axes
CHUNK = 1024  # frames per block of vectorised work
_FINGER_DOFS = np.concatenate([np.arange(3 * (b - 1), 3 * b) for b in sk.HAND_BODY_IDS])


def resample_indices(num_in: int, fps_in: float, fps_out: float) -> tuple[np.ndarray, np.ndarray]:
    """Source frame i0 [F] and blend weight a [F] in [0, 1] for each output frame: output
    frame k samples time k / fps_out between source frames i0 and i0 + 1."""
    if num_in < 2:
        return np.zeros(1, dtype=np.int64), np.zeros(1)
    duration = (num_in - 1) / fps_in
    num_out = int(np.floor(duration * fps_out + 1e-3)) + 1  # tolerate rates like 119.99998
    src = np.arange(num_out) * (fps_in / fps_out)
    i0 = np.minimum(np.floor(src).astype(np.int64), num_in - 2)
    return i0, np.clip(src - i0, 0.0, 1.0)


def slerp_frames(aa: np.ndarray, i0: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Quaternions [F, ..., 4] blending source frames i0 and i0 + 1 of axis-angle tracks
    aa [T, ..., 3] by weights a [F]. Only the frames needed are converted; slerp takes the
    shorter arc, so the input needs no sign continuity."""
    q0 = rot.axis_angle_to_quat(aa[i0])
    if aa.shape[0] < 2 or np.all(a == 0.0):  # e.g. 120 -> 30 Hz: no blending needed
        return q0
    q1 = rot.axis_angle_to_quat(aa[np.minimum(i0 + 1, aa.shape[0] - 1)])
    a = a.reshape((-1,) + (1,) * (aa.ndim - 2))
    return rot.quat_slerp(q0, q1, np.broadcast_to(a, q0.shape[:-1]))


def resample_rotations(aa: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    """Axis-angle tracks [T, ..., 3] resampled in time by slerp -> quaternions [F, ..., 4]."""
    return slerp_frames(aa, *resample_indices(aa.shape[0], fps_in, fps_out))


def resample_linear(x: np.ndarray, fps_in: float, fps_out: float) -> np.ndarray:
    i0, a = resample_indices(x.shape[0], fps_in, fps_out)
    if x.shape[0] < 2:
        return x[:1].copy()
    a = a.reshape((-1,) + (1,) * (x.ndim - 1))
    return (1.0 - a) * x[i0] + a * x[i0 + 1]


def hand_track(clip: HandClip, num: int, fps: float, rng: np.random.Generator) -> np.ndarray:
    """[num, 30, 4] finger quaternions (SMPL axes) from a GRAB clip resampled to ``fps``,
    starting at a random frame and played back and forth to cover ``num`` frames."""
    q = resample_rotations(clip.hands_aa, clip.fps, fps)
    length = q.shape[0]
    if length == 1:
        return np.repeat(q, num, axis=0)
    period = 2 * (length - 1)
    k = (int(rng.integers(period)) + np.arange(num)) % period
    return q[np.where(k < length, k, period - k)]


def to_humanoid_axes(q_s: np.ndarray) -> np.ndarray:
    """Per-body quaternions [F, 52, 4] in SMPL axes -> humanoid axes: the root's world
    orientation gains the fixed change of basis; joint-local rotations are conjugated by it
    (C R C^T, i.e. the rotation axis is mapped by C)."""
    q_h = np.empty_like(q_s)
    q_h[:, 0] = rot.quat_mul(q_s[:, 0], _Q_C_T)
    q_h[:, 1:, 0] = q_s[:, 1:, 0]
    q_h[:, 1:, 1:] = q_s[:, 1:, 1:] @ sk.SMPL_TO_HUMANOID.T
    return q_h


def _joint_speed(q_local: np.ndarray, fps: float) -> np.ndarray:
    """Angular speed of each joint over each frame step [F-1, J], rad/s: the angle between
    consecutive unit quaternions is 2 acos(|q0 . q1|)."""
    dot = np.abs(np.einsum("fjk,fjk->fj", q_local[:-1], q_local[1:]))
    return 2.0 * np.arccos(np.minimum(dot, 1.0)) * fps


def retarget_clip(motion: AmassMotion, name: str, model: mujoco.MjModel,
                  skeleton: sk.Skeleton, cfg: RetargetConfig, hand_clips: list[HandClip],
                  rng: np.random.Generator) -> Clip:
    """Retarget one AMASS clip; raise ``DroppedClip`` when cleaning removes it."""
    duration = (motion.trans.shape[0] - 1) / motion.fps
    if duration < cfg.min_length_s:
        raise DroppedClip("too_short", f"{duration:.2f} s < {cfg.min_length_s} s")
    i0, a = resample_indices(motion.trans.shape[0], motion.fps, cfg.fps)
    trans = resample_linear(motion.trans, motion.fps, cfg.fps)
    num = len(i0)
    hands, hand_q = "own", None
    if not motion.has_hands:
        hands = "none"
        if hand_clips:
            pick = hand_clips[int(rng.integers(len(hand_clips)))]
            hand_q, hands = hand_track(pick, num, cfg.fps, rng), pick.name

    # Per-frame work in chunks that fit the cache (about 2x faster on long clips).
    dof = np.empty((num, sk.NUM_DOFS))
    root_quat = np.empty((num, 4))
    speed = np.zeros(sk.NUM_BODIES - 1)
    prev = None
    for s in range(0, num, CHUNK):
        sl = slice(s, min(num, s + CHUNK))
        q_s = slerp_frames(motion.joints_aa, i0[sl], a[sl])
        if hand_q is not None:
            q_s[:, sk.HAND_BODY_IDS] = hand_q[sl]
        q_h = to_humanoid_axes(q_s)
        joined = q_h if prev is None else np.concatenate([prev[None], q_h])
        if joined.shape[0] > 1:
            speed = np.maximum(speed, _joint_speed(joined[:, 1:], cfg.fps).max(axis=0))
        prev = q_h[-1]
        root_quat[sl] = q_h[:, 0]
        dof[sl] = kin.local_quat_to_dof(q_h)
    if speed.max() > cfg.max_joint_speed:
        joint = sk.BODY_NAMES[1 + int(np.argmax(speed))]
        raise DroppedClip("joint_speed", f"{speed.max():.1f} rad/s > {cfg.max_joint_speed}"
                          f" (e.g. {joint})")
    clipped = np.clip(dof, sk.DOF_LOWER, sk.DOF_UPPER)
    finger_clipped = float(np.mean(clipped[:, _FINGER_DOFS] != dof[:, _FINGER_DOFS]))
    dof = clipped

    root_pos = trans + skeleton.pelvis_rest_s
    # World poses and everything derived from them in float32, the library's storage type:
    # half the memory traffic, and ample precision (1e-7 relative).
    body_pos, body_quat = kin.forward_kinematics(model, root_pos, root_quat, dof,
                                                 dtype=np.float32)
    upright = rot.quat_rotate(body_quat[:, 0], np.array([0.0, 0.0, 1.0]))[:, 2].mean()
    if upright < cfg.min_upright:
        raise DroppedClip("not_upright", f"mean pelvis up-axis z {upright:.2f} < "
                          f"{cfg.min_upright} (lying down, or a y-up world)")
    sole_z = lowest_sole_z(body_pos, body_quat, skeleton.offsets_h)
    shift = sole_z.min()
    body_pos[..., 2] -= shift
    sole_z -= shift
    usual = np.percentile(sole_z, 10)
    if usual > cfg.max_floor_offset:
        raise DroppedClip("feet_below_floor", f"feet usually {usual:.2f} m above their lowest "
                          f"point (> {cfg.max_floor_offset} m): frames sink into the floor")

    dt = 1.0 / cfg.fps
    body_vel = np.gradient(body_pos, dt, axis=0) if num > 1 else np.zeros_like(body_pos)
    root_speed = np.linalg.norm(body_vel[:, 0], axis=-1).max()
    if root_speed > cfg.max_root_speed:
        raise DroppedClip("root_speed", f"{root_speed:.1f} m/s > {cfg.max_root_speed} m/s")
    dof_vel = angle_rate(dof.astype(np.float32), dt)
    return Clip(name=name, source=str(motion.path), hands=hands, root_pos=body_pos[:, 0],
                root_quat=body_quat[:, 0], dof_pos=dof, dof_vel=dof_vel, body_pos=body_pos,
                body_quat=body_quat, body_vel=body_vel,
                body_angvel=rot.quat_log_velocity(body_quat, dt),
                finger_clipped=finger_clipped)


def angle_rate(angles: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative [F, ...] of angle tracks [F, ...] (central differences, one-sided at the
    ends), each step wrapped to (-pi, pi] so a hinge crossing +-pi does not spike."""
    if angles.shape[0] < 2:
        return np.zeros_like(angles)
    step = np.diff(angles, axis=0)
    step -= (2 * np.pi) * np.round(step / (2 * np.pi))
    out = np.empty_like(angles)
    out[0], out[-1] = step[0], step[-1]
    out[1:-1] = 0.5 * (step[1:] + step[:-1])
    return out / dt


def lowest_sole_z(body_pos: np.ndarray, body_quat: np.ndarray, offsets_h: np.ndarray
                  ) -> np.ndarray:
    """Height of the lowest foot-box corner per frame [F]."""
    lows = []
    for body, pts in sole_points(offsets_h).items():
        world = body_pos[:, body, None] + rot.quat_rotate(body_quat[:, body, None], pts)
        lows.append(world[..., 2].min(axis=-1))
    return np.min(lows, axis=0)
