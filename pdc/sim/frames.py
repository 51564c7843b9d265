"""Velocity frame conversions, batched NumPy.

MuJoCo's free joint stores ``qvel = [v_w, omega_b]``: the linear velocity of the body origin in
world axes, then the angular velocity in the body's own (local) axes. Motion data gives world
angular velocities, so convert with ``free_qvel_from_world`` before ``Simulator.reset``.
"""

from __future__ import annotations

import numpy as np
from array_api_compat import array_namespace

from pdc.data import rotations as rot


def free_qvel_from_world(quat: np.ndarray, linvel_w: np.ndarray,
                         angvel_w: np.ndarray) -> np.ndarray:
    """[..., 6] free-joint qvel from the body's world orientation ``quat`` [..., 4] (w, x, y, z),
    origin velocity ``linvel_w`` [..., 3] and angular velocity ``angvel_w`` [..., 3], world."""
    return np.concatenate([linvel_w, rot.quat_rotate(rot.quat_conj(quat), angvel_w)], axis=-1)


def free_qvel_to_world(quat: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``free_qvel_from_world``: (linvel_w, angvel_w), each [..., 3]."""
    return qvel[..., :3], rot.quat_rotate(quat, qvel[..., 3:6])


def body_velocity_w(cvel: np.ndarray, xpos: np.ndarray,
                    root_com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World linear velocity of body origins and world angular velocity, [..., B, 3] each.

    ``cvel`` [..., B, 6] is MuJoCo's com-based velocity (angular, then linear; world axes, taken
    at ``root_com`` [..., B, 3], the subtree centre of mass of each body's tree root); ``xpos``
    [..., B, 3] the body origins. Same as ``mj_objectVelocity(..., flg_local=0)``. NumPy or
    torch on any device (the array API; the Warp backend's device state).
    """
    ang = cvel[..., :3]
    xp = array_namespace(cvel)
    return cvel[..., 3:] + rot.cross(xp, ang, xpos - root_com), xp.asarray(ang, copy=True)
