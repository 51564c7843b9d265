"""Analytic two-bone inverse kinematics (shoulder-elbow-wrist, hip-knee-ankle), batched over frames.

The middle joint is a single hinge about one axis of its frame; the upper joint is a free
rotation. The hinge angle sets the distance from the upper joint to the end, the upper rotation
aims the chain at the target, and a swivel about the upper-to-target line points the middle joint
toward a pole direction (elbows back, out and down; knees forward).
"""

from __future__ import annotations

import numpy as np

from pdc.data import rotations as rot
from pdc.data.mini.pose import axis_rot


def min_rotation(v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Rotations [T, 3, 3] taking unit vectors v [T, 3] onto unit vectors u [T, 3]."""
    cross = np.cross(v, u)
    sin = np.linalg.norm(cross, axis=-1, keepdims=True)
    cos = np.sum(v * u, axis=-1, keepdims=True)
    axis = cross / np.maximum(sin, 1e-12)
    return rot.axis_angle_to_matrix(axis * np.arctan2(sin, cos))


def two_bone(a: np.ndarray, b: np.ndarray, axis: str, flex: float, start_w: np.ndarray,
             parent_rot_w: np.ndarray, target_w: np.ndarray, pole_w: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve one limb.

    ``a`` [3]: middle joint offset in the upper joint's frame; ``b`` [3]: end offset in the middle
    joint's frame; ``axis``: the middle hinge ('x', 'y' or 'z'); ``flex``: +1 or -1, the sign of
    the hinge angle that bends the limb the anatomical way. ``start_w`` [T, 3]: upper joint world
    position; ``parent_rot_w`` [T, 3, 3]: world rotation of the upper joint's parent;
    ``target_w`` [T, 3]: where the end should be; ``pole_w`` [3] or [T, 3]: the direction the
    middle joint should bulge toward (not along the limb). Out-of-reach targets get a straight
    limb aimed at them.

    Returns (upper local rotation [T, 3, 3], hinge angle [T], upper world rotation [T, 3, 3]).
    """
    n = np.zeros(3)
    n["xyz".index(axis)] = 1.0
    b_par = np.dot(b, n) * n
    b_perp, b_cross = b - b_par, np.cross(n, b)
    delta = target_w - start_w
    dist = np.maximum(np.linalg.norm(delta, axis=-1), 1e-6)
    u = delta / dist[:, None]
    # |a + R(phi) b|^2 = dist^2  <=>  A cos(phi) + B sin(phi) = k
    k = 0.5 * (dist**2 - np.dot(a, a) - np.dot(b, b)) - np.dot(a, b_par)
    big_a, big_b = np.dot(a, b_perp), np.dot(a, b_cross)
    phi0 = np.arctan2(big_b, big_a)
    phi = phi0 + flex * np.arccos(np.clip(k / np.hypot(big_a, big_b), -1.0, 1.0))
    hinge = axis_rot(axis, phi)
    reach = a + hinge @ b
    q0 = min_rotation(reach / np.linalg.norm(reach, axis=-1, keepdims=True), u)
    # swivel: turn the hinge axis to flex * (pole x u), so the limb bends in the plane of the
    # pole and bulges toward it (well defined even for a straight limb)
    h0 = q0 @ n
    want = flex * np.cross(np.broadcast_to(pole_w, u.shape), u)
    h_perp = h0 - np.sum(h0 * u, -1, keepdims=True) * u
    w_perp = want - np.sum(want * u, -1, keepdims=True) * u
    psi = np.arctan2(np.sum(u * np.cross(h_perp, w_perp), -1), np.sum(h_perp * w_perp, -1))
    q = rot.axis_angle_to_matrix(u * psi[:, None]) @ q0
    return np.swapaxes(parent_rot_w, -1, -2) @ q, phi, q
