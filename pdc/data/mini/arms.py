"""Arm poses: the relaxed arms-down pose and an analytic two-bone IK for reaching.

Signs (humanoid axes, checked by forward kinematics): from the T-pose, the left arm comes down
with a negative x rotation of L_Shoulder and the right arm with a positive one; the elbow flexes
(forearm forward) about z, negative on the left and positive on the right.
"""

from __future__ import annotations

import numpy as np

from pdc.data import rotations as rot
from pdc.data.mini.ik import two_bone
from pdc.data.mini.pose import BODY, Rig, axis_rot, hinge_rot

SIDE_SIGN = {"L": 1.0, "R": -1.0}  # +y is the left side
ARM_DOWN = 1.25  # rad from horizontal: arms hang at the sides, a little away from the hips
ELBOW_REST = 0.25


def set_arm_rest(local_h: np.ndarray, side: str, lower: np.ndarray | float = ARM_DOWN,
                 elbow: np.ndarray | float = ELBOW_REST) -> None:
    """Write a relaxed arm (shoulder lowered by ``lower`` rad, elbow flexed by ``elbow`` rad) into
    ``local_h`` [T, 52, 3, 3] in place; wrist straight."""
    sign = SIDE_SIGN[side]
    num = local_h.shape[0]
    local_h[:, BODY[f"{side}_Shoulder"]] = hinge_rot(f"{side}_Shoulder",
                                                     x=-sign * np.broadcast_to(lower, (num,)))
    local_h[:, BODY[f"{side}_Elbow"]] = hinge_rot(f"{side}_Elbow",
                                                  z=-sign * np.broadcast_to(elbow, (num,)))
    local_h[:, BODY[f"{side}_Wrist"]] = np.eye(3)


def arm_ik(rig: Rig, local_h: np.ndarray, pelvis_w: np.ndarray, side: str,
           wrist_w: np.ndarray, hand_rot_w: np.ndarray, pole_w: np.ndarray) -> None:
    """Set shoulder, elbow and wrist of one arm (in place) so the wrist reaches ``wrist_w``
    [T, 3] with world orientation ``hand_rot_w`` [T, 3, 3], the elbow bending toward ``pole_w``
    ([3] or [T, 3], a world direction). Out-of-reach targets are approached along the line.

    The forearm twist is moved from the wrist into the elbow's twist hinge (about the forearm,
    along which the wrist offset lies), so the wrist keeps only flexion and deviation.
    """
    shoulder, elbow, wrist = (BODY[f"{side}_{p}"] for p in ("Shoulder", "Elbow", "Wrist"))
    pos, rots = rig.fk(local_h, pelvis_w)
    upper, phi, q = two_bone(rig.offsets[elbow], rig.offsets[wrist], "z", -SIDE_SIGN[side],
                             pos[:, shoulder], rots[:, BODY[f"{side}_Thorax"]], wrist_w, pole_w)
    e_rot = axis_rot("z", phi)
    wrist_local = np.swapaxes(q @ e_rot, -1, -2) @ hand_rot_w
    twist = rot.matrix_to_euler(wrist_local, "yxz")[:, 0]
    local_h[:, shoulder] = upper
    local_h[:, elbow] = e_rot @ axis_rot("y", twist)
    local_h[:, wrist] = axis_rot("y", -twist) @ wrist_local


def wrist_pose(rig: Rig, local_h: np.ndarray, pelvis_w: np.ndarray, side: str
               ) -> tuple[np.ndarray, np.ndarray]:
    """World wrist position [T, 3] and rotation [T, 3, 3] of one arm."""
    pos, rots = rig.fk(local_h, pelvis_w)
    return pos[:, BODY[f"{side}_Wrist"]], rots[:, BODY[f"{side}_Wrist"]]
