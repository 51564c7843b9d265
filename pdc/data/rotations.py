"""Batched rotation utilities. Quaternions are MuJoCo's (w, x, y, z) everywhere.

Every function takes arrays with any leading batch shape ``[..., 4]``, ``[..., 3]`` or
``[..., 3, 3]`` and broadcasts. Axis-angle vectors are rotation vectors (axis * angle, radians),
the convention of SMPL, AMASS and GRAB.

The functions the tasks call every step (normalise, conjugate, multiply, rotate, the axis-angle
and matrix conversions) are written once against the Python array API (``array_api_compat``):
they take NumPy arrays (the C backend; the same operations as plain NumPy, bit for bit) or torch
tensors on any device (a GPU-resident task, docs/gpu_backend.md) and return the same kind. The
others (retargeting, offline data) are NumPy.
"""

from __future__ import annotations

import numpy as np
from array_api_compat import array_namespace, device, is_numpy_namespace

_EPS = 1e-9


def cross(xp, a, b):
    """a x b over the last axis, broadcasting (NumPy: ``np.cross``, the array API's
    ``linalg.cross`` costs 1.4x there)."""
    return np.cross(a, b) if is_numpy_namespace(xp) else xp.linalg.cross(a, b)


def _norm2(xp, v):
    """|v|^2 over the last axis (NumPy: the einsum of the NumPy-only code, bit for bit)."""
    return np.einsum("...i,...i->...", v, v) if is_numpy_namespace(xp) else xp.sum(v * v, axis=-1)


def quat_normalize(q):
    xp = array_namespace(q)
    return q / xp.linalg.vector_norm(q, axis=-1, keepdims=True)


def quat_conj(q):
    xp = array_namespace(q)
    return q * xp.asarray([1.0, -1.0, -1.0, -1.0], dtype=q.dtype, device=device(q))


def quat_mul(a, b):
    """Hamilton product a * b (apply b, then a)."""
    xp = array_namespace(a, b)
    aw, ax, ay, az = xp.moveaxis(a, -1, 0)
    bw, bx, by, bz = xp.moveaxis(b, -1, 0)
    return xp.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_rotate(q, v):
    """Rotate vectors v [..., 3] by unit quaternions q [..., 4]."""
    xp = array_namespace(q, v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * cross(xp, u, v)
    return v + w * t + cross(xp, u, t)


def axis_angle_to_quat(aa):
    xp = array_namespace(aa)
    angle = xp.linalg.vector_norm(aa, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half)/angle, with its limit 1/2 - angle^2/48 near zero
    small = angle < 1e-6
    scale = xp.where(small, 0.5 - angle**2 / 48.0,
                     xp.sin(half) / xp.where(small, 1.0, angle))
    return xp.concat([xp.cos(half), aa * scale], axis=-1)


def quat_to_axis_angle(q):
    """Rotation vectors of the shortest rotations (angle in [0, pi]) of unit quaternions."""
    xp = array_namespace(q)
    w, v = q[..., 0], q[..., 1:]
    sin_half = xp.sqrt(_norm2(xp, v))
    angle = 2.0 * xp.atan2(sin_half, xp.abs(w))
    # angle / sin(angle / 2) -> 2 near zero; the sign of w picks the shorter way round
    scale = xp.where(sin_half < 1e-7, 2.0, angle / xp.maximum(sin_half, 1e-7))
    return v * (scale * xp.where(w < 0, -1.0, 1.0))[..., None]


def quat_to_matrix(q):
    xp = array_namespace(q)
    w, x, y, z = xp.moveaxis(quat_normalize(q), -1, 0)
    return xp.stack([
        xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] to unit quaternions with w >= 0 (Shepperd's method)."""
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    cands = np.stack([
        np.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                  m[..., 1, 0] - m[..., 0, 1]], -1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                  m[..., 0, 2] + m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22,
                  m[..., 1, 2] + m[..., 2, 1]], -1),
        np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0],
                  m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22], -1),
    ], axis=-2)  # [..., 4 candidates, 4]
    best = np.argmax(np.stack([trace, m00, m11, m22], -1), axis=-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q = quat_normalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def axis_angle_to_matrix(aa: np.ndarray) -> np.ndarray:
    return quat_to_matrix(axis_angle_to_quat(aa))


def quat_slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation from a to b; t [...] in [0, 1] broadcasts against the batch."""
    t = np.asarray(t)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-6
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return quat_normalize(wa * a + wb * b)


_AXIS = {"x": 0, "y": 1, "z": 2}


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(angle), np.zeros_like(angle)
    if axis == 0:
        rows = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == 1:
        rows = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        rows = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.stack([np.stack(r, -1) for r in rows], -2)


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles [..., 3] in ``order`` (e.g. 'yxz': R = Ry(a0) Rx(a1) Rz(a2)),
    the composition of MuJoCo hinges declared in that order inside one body."""
    out = None
    for k, ch in enumerate(order):
        r = _axis_rotation(_AXIS[ch], angles[..., k])
        out = r if out is None else out @ r
    return out


def matrix_to_euler(m: np.ndarray, order: str) -> np.ndarray:
    """Inverse of ``euler_to_matrix`` for three distinct axes; the middle angle is in
    [-pi/2, pi/2], the others in [-pi, pi]."""
    a, b, c = (_AXIS[ch] for ch in order)
    sign = 1.0 if (b - a) % 3 == 1 else -1.0  # +1 for cyclic orders (xyz, yzx, zxy)
    mid = np.arcsin(np.clip(sign * m[..., a, c], -1.0, 1.0))
    first = np.arctan2(-sign * m[..., b, c], m[..., c, c])
    last = np.arctan2(-sign * m[..., a, b], m[..., a, a])
    # Gimbal lock (|cos(mid)| ~ 0): fold everything into the first angle.
    locked = np.abs(m[..., a, c]) > 1.0 - 1e-9
    if np.any(locked):
        alt_first = np.arctan2(sign * m[..., c, b], m[..., b, b])
        first = np.where(locked, alt_first, first)
        last = np.where(locked, 0.0, last)
    return np.stack([first, mid, last], axis=-1)


def _quat_matrix_entry(q: np.ndarray, i: int, j: int) -> np.ndarray:
    """Entry (i, j) of the rotation matrix of unit quaternions q [..., 4]."""
    w, v = q[..., 0], q[..., 1:]
    if i == j:
        k, m = [a for a in range(3) if a != i]
        return 1.0 - 2.0 * (v[..., k] ** 2 + v[..., m] ** 2)
    k = 3 - i - j  # the third axis
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # m_ij = 2 (v_i v_j - sign w v_k)
    return 2.0 * (v[..., i] * v[..., j] - sign * w * v[..., k])


def quat_to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """``matrix_to_euler(quat_to_matrix(q), order)`` computing only the matrix entries needed
    (the retargeter's hot path)."""
    a, b, c = (_AXIS[ch] for ch in order)
    sign = 1.0 if (b - a) % 3 == 1 else -1.0
    m_ac = _quat_matrix_entry(q, a, c)
    mid = np.arcsin(np.clip(sign * m_ac, -1.0, 1.0))
    first = np.arctan2(-sign * _quat_matrix_entry(q, b, c), _quat_matrix_entry(q, c, c))
    last = np.arctan2(-sign * _quat_matrix_entry(q, a, b), _quat_matrix_entry(q, a, a))
    locked = np.abs(m_ac) > 1.0 - 1e-9
    if np.any(locked):
        alt_first = np.arctan2(sign * _quat_matrix_entry(q, c, b), _quat_matrix_entry(q, b, b))
        first = np.where(locked, alt_first, first)
        last = np.where(locked, 0.0, last)
    return np.stack([first, mid, last], axis=-1)


def quat_log_velocity(q: np.ndarray, dt: float) -> np.ndarray:
    """World angular velocity [T, ..., 3] of a world-orientation track q [T, ..., 4] sampled
    every dt seconds: central differences inside, one-sided at the ends. Signs need no
    continuity (each step takes the shorter rotation)."""
    if q.shape[0] < 2:
        return np.zeros(q.shape[:-1] + (3,))
    fwd = np.empty((q.shape[0] - 1,) + q.shape[1:-1] + (3,))
    for s in range(0, q.shape[0] - 1, 1024):  # blocks that fit the cache
        e = min(q.shape[0] - 1, s + 1024)
        fwd[s:e] = quat_to_axis_angle(quat_mul(q[s + 1:e + 1], quat_conj(q[s:e])))
    fwd /= dt
    out = np.empty(q.shape[:-1] + (3,))
    out[0] = fwd[0]
    out[-1] = fwd[-1]
    out[1:-1] = 0.5 * (fwd[1:] + fwd[:-1])
    return out
