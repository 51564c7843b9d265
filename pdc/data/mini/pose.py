"""Building blocks for composing synthetic motions on the humanoid.

A pose track is ``local_h`` [T, 52, 3, 3]: joint-local rotations in humanoid axes (x forward,
y left, z up), row 0 the pelvis orientation in the world, plus ``pelvis_w`` [T, 3], the pelvis
position in a z-up world. ``Rig`` bundles the humanoid model with its bone offsets and sole points
so forward kinematics is one call; it is built once and passed around (no module state).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pdc.data import rotations as rot
from pdc.humanoid import kinematics as kin
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import build_model, sole_points

BODY = {name: i for i, name in enumerate(sk.BODY_NAMES)}


@dataclass(frozen=True)
class Rig:
    """The free-root humanoid, its offsets [52, 3] and sole points {body: [4, 3]} (body frame)."""

    model: mujoco.MjModel
    offsets: np.ndarray
    soles: dict[int, np.ndarray]

    @staticmethod
    def default() -> "Rig":
        offsets = sk.default_offsets()
        return Rig(build_model(), offsets, sole_points(offsets))

    def fk(self, local_h: np.ndarray, pelvis_w: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
        """World body positions [T, 52, 3] and rotations [T, 52, 3, 3] of a pose track."""
        num = local_h.shape[0]
        pelvis_w = np.zeros((num, 3)) if pelvis_w is None else pelvis_w
        pos, quat = kin.forward_kinematics(self.model, pelvis_w, rot.matrix_to_quat(local_h[:, 0]),
                                           kin.local_matrix_to_dof(local_h))
        return pos, rot.quat_to_matrix(quat)


@dataclass
class Motion:
    """One synthetic clip: ``local_h`` [T, 52, 3, 3], ``pelvis_w`` [T, 3], sampled at ``fps``.
    ``fingers``: whether the clip carries its own finger motion (else the hands stay flat)."""

    name: str
    fps: float
    local_h: np.ndarray
    pelvis_w: np.ndarray
    fingers: bool = False

    @property
    def num_frames(self) -> int:
        return self.local_h.shape[0]


def identity_track(num: int) -> np.ndarray:
    """[num, 52, 3, 3] identity rotations: the T-pose."""
    return np.broadcast_to(np.eye(3), (num, sk.NUM_BODIES, 3, 3)).copy()


def axis_rot(axis: str, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] about a principal axis ('x', 'y' or 'z')."""
    angle = np.asarray(angle, dtype=np.float64)
    vec = np.zeros(angle.shape + (3,))
    vec[..., "xyz".index(axis)] = angle
    return rot.axis_angle_to_matrix(vec)


def hinge_rot(name: str, **angles: np.ndarray) -> np.ndarray:
    """Joint-local rotation [T, 3, 3] of body ``name`` from hinge angles by axis (x=, y=, z=),
    composed in that body's hinge order, so the Euler decomposition recovers the same angles."""
    order = sk.JOINT_AXES[BODY[name]]
    shape = np.broadcast(*[np.asarray(a) for a in angles.values()]).shape
    eul = np.zeros(shape + (3,))
    for axis, value in angles.items():
        eul[..., order.index(axis)] = value
    return rot.euler_to_matrix(eul, order)


def smoothstep(x: np.ndarray) -> np.ndarray:
    """C1 ease 0 -> 1 on [0, 1] (clamped outside)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Smooth 0 -> 1 between times t0 and t1."""
    return smoothstep((t - t0) / max(t1 - t0, 1e-9))


def keyframes(t: np.ndarray, times: list[float], values: np.ndarray) -> np.ndarray:
    """Smoothstep interpolation through keyframes: ``values`` [K, ...] at ``times`` [K] (sorted);
    held constant before the first and after the last. Returns [T, ...]."""
    values = np.asarray(values, dtype=np.float64)
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    t0, t1 = np.asarray(times)[idx], np.asarray(times)[idx + 1]
    w = smoothstep((t - t0) / np.maximum(t1 - t0, 1e-9))
    w = w.reshape(w.shape + (1,) * (values.ndim - 1))
    return (1.0 - w) * values[idx] + w * values[idx + 1]


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Sample times [T] of a clip of ``duration`` seconds at ``fps`` (at least 2 frames)."""
    return np.arange(max(int(round(duration * fps)), 2)) / fps


def yaw_transform(motion: Motion, yaw: float, offset_xy: np.ndarray) -> Motion:
    """The same motion turned by ``yaw`` about the world z axis and shifted by ``offset_xy``:
    a rigid change of the world frame, so ground contact and foot pinning are kept."""
    turn = axis_rot("z", np.array(yaw))
    local = motion.local_h.copy()
    local[:, 0] = turn @ local[:, 0]
    pelvis = motion.pelvis_w @ turn.T
    pelvis[:, :2] += offset_xy
    return Motion(motion.name, motion.fps, local, pelvis, motion.fingers)


def yaw_of(rot_w: np.ndarray) -> np.ndarray:
    """Heading [T] of world rotations [T, 3, 3]: the angle of their x axis in the floor plane."""
    return np.arctan2(rot_w[..., 1, 0], rot_w[..., 0, 0])


def flat_feet(local_h: np.ndarray, foot_yaw: np.ndarray | None = None) -> None:
    """Set both ankles (in place) so each foot is level with the floor, pointing along
    ``foot_yaw`` [T] (default: the pelvis heading); toes straight.

    The foot's world rotation is root @ hip @ knee @ ankle, so ankle = (root @ hip @ knee)^T @
    Rz(yaw) puts it flat whatever the hips, knees and pelvis tilt do.
    """
    yaw = yaw_of(local_h[:, 0]) if foot_yaw is None else foot_yaw
    target = axis_rot("z", yaw)
    for side in ("L", "R"):
        chain = local_h[:, 0] @ local_h[:, BODY[f"{side}_Hip"]] @ local_h[:, BODY[f"{side}_Knee"]]
        local_h[:, BODY[f"{side}_Ankle"]] = np.swapaxes(chain, -1, -2) @ target
        local_h[:, BODY[f"{side}_Toe"]] = np.eye(3)
