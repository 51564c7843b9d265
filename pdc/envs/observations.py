"""Observation pieces in the root's heading frame, as pure functions of batched arrays.

The heading frame ``_h``: origin at the root, z up, x along the root's forward axis projected
onto the ground. Shapes: ``[N, B, ...]`` for N envs and B bodies; quaternions (w, x, y, z).

Written once against the Python array API (``array_api_compat``, as the per-step functions of
``pdc.data.rotations``): NumPy arrays in (the C backend; the NumPy operations of before, bit for
bit), NumPy out; torch tensors on any device in, torch on that device out (docs/gpu_backend.md).
"""

from __future__ import annotations

from array_api_compat import array_namespace, device

from pdc.data import rotations as rot


def heading_inverse(root_quat_w):
    """[N, 4] quaternions rotating world vectors into each root's heading frame (a rotation
    about z by minus the heading angle)."""
    xp = array_namespace(root_quat_w)
    x_axis = xp.asarray([1.0, 0.0, 0.0], dtype=root_quat_w.dtype, device=device(root_quat_w))
    fwd = rot.quat_rotate(root_quat_w, xp.broadcast_to(x_axis, root_quat_w.shape[:-1] + (3,)))
    heading = xp.atan2(fwd[..., 1], fwd[..., 0])
    half = -0.5 * heading
    zeros = xp.zeros_like(half)
    return xp.stack([xp.cos(half), zeros, zeros, xp.sin(half)], axis=-1)


def to_heading(q_inv, v_w):
    """World vectors v_w [N, B, 3] into heading frames given by q_inv [N, 4]."""
    xp = array_namespace(q_inv, v_w)
    return rot.quat_rotate(xp.broadcast_to(q_inv[:, None], v_w.shape[:-1] + (4,)), v_w)


def rot6d(q):
    """The 6-D rotation representation [..., 6]: the first two columns of the rotation matrix
    (continuous, unlike quaternions or Euler angles)."""
    xp = array_namespace(q)
    m = rot.quat_to_matrix(q)
    return xp.concat([m[..., :, 0], m[..., :, 1]], axis=-1)


def quat_in_heading(q_inv, q_w):
    """World orientations q_w [N, B, 4] expressed in heading frames q_inv [N, 4]."""
    xp = array_namespace(q_inv, q_w)
    return rot.quat_mul(xp.broadcast_to(q_inv[:, None], q_w.shape), q_w)


def _heading_cos_sin(root_quat_w):
    """cos and sin [N, 1] of each root's heading angle (the one ``heading_inverse`` undoes)."""
    xp = array_namespace(root_quat_w)
    w, x, y, z = xp.moveaxis(root_quat_w, -1, 0)
    heading = xp.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
    return xp.cos(heading)[:, None], xp.sin(heading)[:, None]


def _yaw(c, s, v):
    """World vectors v [N, B, 3] into the heading frames of cos, sin [N, 1]: a rotation about
    z, so two multiply-adds per vector where ``to_heading``'s quaternion rotation takes two
    cross products (the same result to rounding)."""
    x, y = v[..., 0], v[..., 1]
    return array_namespace(v).stack([c * x + s * y, c * y - s * x, v[..., 2]], axis=-1)


def _columns01(q):
    """The first two columns [..., 3] of the rotation matrices of quaternions q [..., 4]
    (normalised first, as ``rot.quat_to_matrix``)."""
    xp = array_namespace(q)
    w, x, y, z = xp.moveaxis(rot.quat_normalize(q), -1, 0)
    col0 = xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)], axis=-1)
    col1 = xp.stack([2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)], axis=-1)
    return col0, col1


def _rot6d_h(c, s, col0, col1):
    """[N, B, 6] the 6-D rotation of matrices with first columns col0, col1 [N, B, 3], turned
    into the heading frames: rot6d(quat_in_heading(q_inv, q)) for ``_columns01(q)``."""
    return array_namespace(col0).concat([_yaw(c, s, col0), _yaw(c, s, col1)], axis=-1)


def proprioception(body_pos_w, body_quat_w, body_vel_w, body_angvel_w, contact_force):
    """[N, D] proprioception: root height (1), body positions relative to the root (3 (B-1)),
    6-D body rotations (6 B), linear (3 B) and angular (3 B) velocities, all in the heading
    frame, and hand contact forces (contact_force [N, C, 3], flattened)."""
    n = body_pos_w.shape[0]
    c, s = _heading_cos_sin(body_quat_w[:, 0])
    parts = [body_pos_w[:, 0, 2:3], _yaw(c, s, body_pos_w[:, 1:] - body_pos_w[:, :1]),
             _rot6d_h(c, s, *_columns01(body_quat_w)), _yaw(c, s, body_vel_w),
             _yaw(c, s, body_angvel_w),
             contact_force]
    return _flat_concat(parts, n)


def imitation_goal(body_pos_w, body_quat_w, body_vel_w, body_angvel_w, ref_pos_w, ref_quat_w,
                   ref_vel_w, ref_angvel_w):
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
    return _flat_concat(parts, n)


# -- the definitions, with quaternions: what the functions above compute faster (kept for the
# tests and benchmarks/bench_observations.py) ---------------------------------------------------

def proprioception_by_quaternions(body_pos_w, body_quat_w, body_vel_w, body_angvel_w,
                                  contact_force):
    """``proprioception`` written with quaternion rotations (its definition; slower)."""
    n = body_pos_w.shape[0]
    q_inv = heading_inverse(body_quat_w[:, 0])
    parts = [body_pos_w[:, 0, 2:3], to_heading(q_inv, body_pos_w[:, 1:] - body_pos_w[:, :1]),
             rot6d(quat_in_heading(q_inv, body_quat_w)), to_heading(q_inv, body_vel_w),
             to_heading(q_inv, body_angvel_w), contact_force]
    return _flat_concat(parts, n)


def imitation_goal_by_quaternions(body_pos_w, body_quat_w, body_vel_w, body_angvel_w,
                                  ref_pos_w, ref_quat_w, ref_vel_w, ref_angvel_w):
    """``imitation_goal`` written with quaternion rotations (its definition; slower)."""
    n = body_pos_w.shape[0]
    q_inv = heading_inverse(body_quat_w[:, 0])
    d_rot = rot.quat_mul(ref_quat_w, rot.quat_conj(body_quat_w))  # world-frame difference
    q_inv_b = array_namespace(d_rot).broadcast_to(q_inv[:, None], d_rot.shape)
    d_rot_h = rot.quat_mul(rot.quat_mul(q_inv_b, d_rot), rot.quat_conj(q_inv_b))
    parts = [to_heading(q_inv, ref_pos_w - body_pos_w), rot6d(d_rot_h),
             to_heading(q_inv, ref_vel_w - body_vel_w),
             to_heading(q_inv, ref_angvel_w - body_angvel_w),
             to_heading(q_inv, ref_pos_w - body_pos_w[:, :1]),
             rot6d(quat_in_heading(q_inv, ref_quat_w))]
    return _flat_concat(parts, n)


def _flat_concat(parts, n: int):
    """[N, sum of sizes] the parts, each flattened after its first axis."""
    xp = array_namespace(*parts)
    return xp.concat([xp.reshape(p, (n, -1)) for p in parts], axis=-1)
