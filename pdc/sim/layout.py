"""Where the humanoid lives inside a compiled model: body ids, qpos/qvel ranges, sensors.

The model may hold more than the humanoid (objects, a kitchen), so nothing here assumes the
humanoid comes first: bodies, joints, actuators and sensors are found by name
(``skeleton.BODY_NAMES``, the free joint ``root``, hinges ``<body>_<axis>``, actuators named as
their hinges, sensors ``contact_<hand body>``). The layout is plain index data, shared by every
backend (a GPU backend compiles the same ``MjModel``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pdc.humanoid import skeleton as sk

Index = slice | np.ndarray  # a slice where the ids are contiguous (a cheap view), else ids


def as_index(ids: np.ndarray) -> Index:
    """``ids`` as a slice when they are consecutive and increasing, else as an int array."""
    ids = np.asarray(ids, dtype=np.int64)
    if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)):
        return slice(int(ids[0]), int(ids[0]) + ids.size)
    return ids


def _contiguous(ids: np.ndarray, what: str) -> slice:
    index = as_index(ids)
    if not isinstance(index, slice):
        raise ValueError(f"the humanoid's {what} are not contiguous in the model")
    return index


@dataclass(frozen=True)
class HumanoidLayout:
    """Index data of the humanoid in one compiled model.

    ``bodies`` index MuJoCo's body arrays (xpos, xquat, cvel) in ``BODY_NAMES`` order;
    ``root_bodies`` the tree root of each (for cvel, which is taken about the subtree centre of
    mass of its tree root). ``qpos``/``qvel`` cover the free joint (if any) and the 153 hinges;
    ``dof_qpos``/``dof_qvel`` the hinges alone, in actuator order. ``sensordata`` indexes the
    90 values of the 30 hand contact sensors (``HAND_BODIES_L + HAND_BODIES_R``).
    """

    bodies: Index
    root_bodies: np.ndarray
    has_root: bool
    qpos: slice
    qvel: slice
    dof_qpos: slice
    dof_qvel: slice
    ctrl: slice
    sensordata: Index

    @staticmethod
    def from_model(model: mujoco.MjModel) -> "HumanoidLayout":
        bodies = np.array([model.body(n).id for n in sk.BODY_NAMES])
        hinges = [model.joint(f"{n}_{a}") for i, n in enumerate(sk.BODY_NAMES[1:], start=1)
                  for a in sk.JOINT_AXES[i]]
        hinge_q = np.array([int(j.qposadr[0]) for j in hinges])
        hinge_v = np.array([int(j.dofadr[0]) for j in hinges])
        dof_qpos = _contiguous(hinge_q, "hinge qpos addresses")
        dof_qvel = _contiguous(hinge_v, "hinge dof addresses")
        root_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")
        has_root = root_id >= 0
        if has_root:
            q0, v0 = int(model.jnt_qposadr[root_id]), int(model.jnt_dofadr[root_id])
            if q0 + 7 != dof_qpos.start or v0 + 6 != dof_qvel.start:
                raise ValueError("the hinges must follow the root free joint in qpos/qvel")
            qpos, qvel = slice(q0, dof_qpos.stop), slice(v0, dof_qvel.stop)
        else:
            qpos, qvel = dof_qpos, dof_qvel
        acts = np.array([model.actuator(f"{n}_{a}").id for i, n in enumerate(sk.BODY_NAMES[1:], 1)
                         for a in sk.JOINT_AXES[i]])
        sensors = [model.sensor(f"contact_{n}") for n in sk.HAND_BODIES_L + sk.HAND_BODIES_R]
        sens = np.concatenate([np.arange(int(s.adr[0]), int(s.adr[0]) + int(s.dim[0]))
                               for s in sensors])
        if sens.size != 3 * len(sensors):
            raise ValueError("every hand contact sensor must be 3-D (force)")
        return HumanoidLayout(
            bodies=as_index(bodies), root_bodies=model.body_rootid[bodies].copy(),
            has_root=has_root, qpos=qpos, qvel=qvel, dof_qpos=dof_qpos, dof_qvel=dof_qvel,
            ctrl=_contiguous(acts, "actuators"), sensordata=as_index(sens))
