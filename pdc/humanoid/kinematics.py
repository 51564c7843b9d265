"""Vectorised forward kinematics of the humanoid, and joint rotations <-> hinge angles.

Hinge angles are intrinsic Euler angles in each body's hinge order (``skeleton.JOINT_AXES``),
exactly as MuJoCo composes the hinges of one body (tested against ``mj_kinematics``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from pdc.data import rotations as rot
from pdc.humanoid import skeleton as sk

# Bodies grouped by hinge order, for vectorised Euler conversions: order -> body indices (>= 1)
_BY_ORDER: dict[str, np.ndarray] = {}
for _i in range(1, sk.NUM_BODIES):
    _BY_ORDER.setdefault(sk.JOINT_AXES[_i], [])
    _BY_ORDER[sk.JOINT_AXES[_i]].append(_i)
_BY_ORDER = {k: np.array(v) for k, v in _BY_ORDER.items()}


def dof_to_local_matrix(dof_pos: np.ndarray) -> np.ndarray:
    """Hinge angles [..., 153] -> joint-local rotations [..., 52, 3, 3] (row 0: identity)."""
    angles = dof_pos.reshape(dof_pos.shape[:-1] + (sk.NUM_BODIES - 1, 3))
    out = np.broadcast_to(np.eye(3), dof_pos.shape[:-1] + (sk.NUM_BODIES, 3, 3)).copy()
    for order, ids in _BY_ORDER.items():
        out[..., ids, :, :] = rot.euler_to_matrix(angles[..., ids - 1, :], order)
    return out


def local_matrix_to_dof(local: np.ndarray) -> np.ndarray:
    """Joint-local rotations [..., 52, 3, 3] -> hinge angles [..., 153] (row 0 ignored)."""
    angles = np.zeros(local.shape[:-3] + (sk.NUM_BODIES - 1, 3))
    for order, ids in _BY_ORDER.items():
        angles[..., ids - 1, :] = rot.matrix_to_euler(local[..., ids, :, :], order)
    return angles.reshape(local.shape[:-3] + (sk.NUM_DOFS,))


def local_quat_to_dof(local_q: np.ndarray) -> np.ndarray:
    """Joint-local rotations as quaternions [..., 52, 4] -> hinge angles [..., 153]."""
    angles = np.zeros(local_q.shape[:-2] + (sk.NUM_BODIES - 1, 3))
    for order, ids in _BY_ORDER.items():
        angles[..., ids - 1, :] = rot.quat_to_euler(local_q[..., ids, :], order)
    return angles.reshape(local_q.shape[:-2] + (sk.NUM_DOFS,))


def forward_kinematics(model: mujoco.MjModel, root_pos: np.ndarray, root_quat: np.ndarray,
                       dof_pos: np.ndarray, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """World body positions [F, 52, 3] and orientations [F, 52, 4] (w, x, y, z), by MuJoCo.

    ``model`` is a humanoid from ``builder.build_model`` (free root); root_pos [F, 3] and
    root_quat [F, 4] place the pelvis in the world, dof_pos [F, 153] are hinge angles. One
    ``mj_kinematics`` call a frame: about 10 us, faster than the same chain in NumPy. ``dtype``
    of the outputs (MuJoCo computes in float64 either way).
    """
    if model.nq != 7 + sk.NUM_DOFS:
        raise ValueError(f"forward_kinematics needs the free-root humanoid (nq {7 + sk.NUM_DOFS}),"
                         f" got nq {model.nq}")
    data = mujoco.MjData(model)
    first = model.body("Pelvis").id
    qpos = np.concatenate([root_pos, root_quat, dof_pos], axis=1)
    num = qpos.shape[0]
    pos = np.empty((num, sk.NUM_BODIES, 3), dtype=dtype)
    quat = np.empty((num, sk.NUM_BODIES, 4), dtype=dtype)
    sl = slice(first, first + sk.NUM_BODIES)
    for f in range(num):
        data.qpos[:] = qpos[f]
        mujoco.mj_kinematics(model, data)
        pos[f] = data.xpos[sl]
        quat[f] = data.xquat[sl]
    return pos, quat
