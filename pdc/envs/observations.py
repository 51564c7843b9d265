"""Observation pieces in the root's heading frame, as pure functions of batched arrays.

The heading frame ``_h``: origin at the root, z up, x along the root's forward axis projected
onto the ground. Shapes: ``[N, B, ...]`` for N envs and B bodies; quaternions (w, x, y, z).
"""

from __future__ import annotations

import numpy as np

from pdc.data import rotations as rot

_X = np.array([1.0, 0.0, 0.0])


def heading_inverse(root_quat_w: np.ndarray) -> np.ndarray:
    """[N, 4] quaternions rotating world vectors into each root's heading frame (a rotation
    about z by minus the heading angle)."""
    fwd = rot.quat_rotate(root_quat_w, np.broadcast_to(_X, root_quat_w.shape[:-1] + (3,)))
    heading = np.arctan2(fwd[..., 1], fwd[..., 0])
    half = -0.5 * heading
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)


def to_heading(q_inv: np.ndarray, v_w: np.ndarray) -> np.ndarray:
    """World vectors v_w [N, B, 3] into heading frames given by q_inv [N, 4]."""
    return rot.quat_rotate(np.broadcast_to(q_inv[:, None], v_w.shape[:-1] + (4,)), v_w)


def rot6d(q: np.ndarray) -> np.ndarray:
    """The 6-D rotation representation [..., 6]: the first two columns of the rotation matrix
    (continuous, unlike quaternions or Euler angles)."""
    m = rot.quat_to_matrix(q)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def quat_in_heading(q_inv: np.ndarray, q_w: np.ndarray) -> np.ndarray:
    """World orientations q_w [N, B, 4] expressed in heading frames q_inv [N, 4]."""
    return rot.quat_mul(np.broadcast_to(q_inv[:, None], q_w.shape), q_w)


def _heading_cos_sin(root_quat_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin [N, 1] of each root's heading angle (the one ``heading_inverse`` undoes)."""
    w, x, y, z = np.moveaxis(root_quat_w, -1, 0)
    heading = np.arctan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
    return np.cos(heading)[:, None], np.sin(heading)[:, None]


def _yaw(c: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World vectors v [N, B, 3] into the heading frames of cos, sin [N, 1]: a rotation about
    z, so two multiply-adds per vector where ``to_heading``'s quaternion rotation takes two
    cross products (the same result to rounding)."""
    x, y = v[..., 0], v[..., 1]
    return np.stack([c * x + s * y, c * y - s * x, v[..., 2]], axis=-1)


def _columns01(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first two columns [..., 3] of the rotation matrices of quaternions q [..., 4]
    (normalised first, as ``rot.quat_to_matrix``)."""
    w, x, y, z = np.moveaxis(rot.quat_normalize(q), -1, 0)
    col0 = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], -1)
    col1 = np.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], -1)
    return col0, col1


def _rot6d_h(c: np.ndarray, s: np.ndarray, col0: np.ndarray, col1: np.ndarray) -> np.ndarray:
    """[N, B, 6] the 6-D rotation of matrices with first columns col0, col1 [N, B, 3], turned
    into the heading frames: rot6d(quat_in_heading(q_inv, q)) for ``_columns01(q)``."""
    return np.concatenate([_yaw(c, s, col0), _yaw(c, s, col1)], axis=-1)


def proprioception(body_pos_w, body_quat_w, body_vel_w, body_angvel_w, contact_force
                   ) -> np.ndarray:
    """[N, D] proprioception: root height (1), body positions relative to the root (3 (B-1)),
    6-D body rotations (6 B), linear (3 B) and angular (3 B) velocities, all in the heading
    frame, and hand contact forces (contact_force [N, C, 3], flattened)."""
    n = body_pos_w.shape[0]
    c, s = _heading_cos_sin(body_quat_w[:, 0])
    parts = [body_pos_w[:, 0, 2:3], _yaw(c, s, body_pos_w[:, 1:] - body_pos_w[:, :1]),
             _rot6d_h(c, s, *_columns01(body_quat_w)), _yaw(c, s, body_vel_w),
             _yaw(c, s, body_angvel_w),
             contact_force]
    return np.concatenate([p.reshape(n, -1) for p in parts], axis=-1)


def imitation_goal(body_pos_w, body_quat_w, body_vel_w, body_angvel_w, ref_pos_w, ref_quat_w,
                   ref_vel_w, ref_angvel_w) -> np.ndarray:
    """[N, D] goal for the next reference frame (PHC's): differences in body position,
    rotation (6-D of ref * sim^-1), velocity and angular velocity, the reference positions
    relative to the root and the reference rotations, all in the heading frame."""
    n = body_pos_w.shape[0]
    c, s = _heading_cos_sin(body_quat_w[:, 0])
    # d = ref * sim^-1 (world frame); in the heading frame Rz(-h) D Rz(h), whose first two
    # columns are Rz(-h) applied to (D Rz(h))[:, j]: c D0 + s D1 and c D1 - s D0
    d0, d1 = _columns01(rot.quat_mul(ref_quat_w, rot.quat_conj(body_quat_w)))
    c3, s3 = c[..., None], s[..., None]  # [N, 1, 1] against the columns [N, B, 3]
    parts = [_yaw(c, s, ref_pos_w - body_pos_w),
             _rot6d_h(c, s, c3 * d0 + s3 * d1, c3 * d1 - s3 * d0),
             _yaw(c, s, ref_vel_w - body_vel_w), _yaw(c, s, ref_angvel_w - body_angvel_w),
             _yaw(c, s, ref_pos_w - body_pos_w[:, :1]), _rot6d_h(c, s, *_columns01(ref_quat_w))]
    return np.concatenate([p.reshape(n, -1) for p in parts], axis=-1)


# -- the definitions, with quaternions: what the functions above compute faster (kept for the
# tests and benchmarks/bench_observations.py) ---------------------------------------------------

def proprioception_by_quaternions(body_pos_w, body_quat_w, body_vel_w, body_angvel_w,
                                  contact_force) -> np.ndarray:
    """``proprioception`` written with quaternion rotations (its definition; slower)."""
    n = body_pos_w.shape[0]
    q_inv = heading_inverse(body_quat_w[:, 0])
    parts = [body_pos_w[:, 0, 2:3], to_heading(q_inv, body_pos_w[:, 1:] - body_pos_w[:, :1]),
             rot6d(quat_in_heading(q_inv, body_quat_w)), to_heading(q_inv, body_vel_w),
             to_heading(q_inv, body_angvel_w), contact_force]
    return np.concatenate([p.reshape(n, -1) for p in parts], axis=-1)


def imitation_goal_by_quaternions(body_pos_w, body_quat_w, body_vel_w, body_angvel_w,
                                  ref_pos_w, ref_quat_w, ref_vel_w, ref_angvel_w) -> np.ndarray:
    """``imitation_goal`` written with quaternion rotations (its definition; slower)."""
    n = body_pos_w.shape[0]
    q_inv = heading_inverse(body_quat_w[:, 0])
    d_rot = rot.quat_mul(ref_quat_w, rot.quat_conj(body_quat_w))  # world-frame difference
    q_inv_b = np.broadcast_to(q_inv[:, None], d_rot.shape)
    d_rot_h = rot.quat_mul(rot.quat_mul(q_inv_b, d_rot), rot.quat_conj(q_inv_b))
    parts = [to_heading(q_inv, ref_pos_w - body_pos_w), rot6d(d_rot_h),
             to_heading(q_inv, ref_vel_w - body_vel_w),
             to_heading(q_inv, ref_angvel_w - body_angvel_w),
             to_heading(q_inv, ref_pos_w - body_pos_w[:, :1]),
             rot6d(quat_in_heading(q_inv, ref_quat_w))]
    return np.concatenate([p.reshape(n, -1) for p in parts], axis=-1)
