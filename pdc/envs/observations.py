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


def proprioception(body_pos_w, body_quat_w, body_vel_w, body_angvel_w, contact_force
                   ) -> np.ndarray:
    """[N, D] proprioception: root height (1), body positions relative to the root (3 (B-1)),
    6-D body rotations (6 B), linear (3 B) and angular (3 B) velocities, all in the heading
    frame, and hand contact forces (contact_force [N, C, 3], flattened)."""
    n = body_pos_w.shape[0]
    q_inv = heading_inverse(body_quat_w[:, 0])
    rel = to_heading(q_inv, body_pos_w[:, 1:] - body_pos_w[:, :1])
    parts = [body_pos_w[:, 0, 2:3], rel.reshape(n, -1),
             rot6d(quat_in_heading(q_inv, body_quat_w)).reshape(n, -1),
             to_heading(q_inv, body_vel_w).reshape(n, -1),
             to_heading(q_inv, body_angvel_w).reshape(n, -1), contact_force.reshape(n, -1)]
    return np.concatenate(parts, axis=-1)


def imitation_goal(body_pos_w, body_quat_w, body_vel_w, body_angvel_w, ref_pos_w, ref_quat_w,
                   ref_vel_w, ref_angvel_w) -> np.ndarray:
    """[N, D] goal for the next reference frame (PHC's): differences in body position,
    rotation (6-D of ref * sim^-1), velocity and angular velocity, the reference positions
    relative to the root and the reference rotations, all in the heading frame."""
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
