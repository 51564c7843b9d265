"""Writing motions as AMASS files (SMPL-X stage-II and SMPL-H), and reading them back.

Conversion (the retargeter inverts exactly this). With C = ``skeleton.SMPL_TO_HUMANOID``
(humanoid axes <- SMPL axes), a joint-local rotation in SMPL axes is R_s = C^T R_h C for every
non-root joint, and the root's world rotation is R_root_h C (the world is z-up in both).
``trans`` = pelvis_w - ``DEFAULT_PELVIS_REST_S`` (the model origin; SMPL adds it unrotated).
Rotations are stored as axis-angle vectors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pdc.data import rotations as rot
from pdc.data.mini.pose import Motion
from pdc.data.npz import save_npz
from pdc.humanoid import skeleton as sk

C = sk.SMPL_TO_HUMANOID
PELVIS_REST = np.asarray(sk.DEFAULT_PELVIS_REST_S)
NUM_BETAS = 16


def to_smpl(local_h: np.ndarray, pelvis_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Humanoid pose track -> (axis-angle [T, 52, 3] in SMPL axes, our body order; trans [T, 3])."""
    local_s = C.T @ local_h @ C
    local_s[:, 0] = local_h[:, 0] @ C
    return rot.quat_to_axis_angle(rot.matrix_to_quat(local_s)), pelvis_w - PELVIS_REST


def from_smpl(joints_aa: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``to_smpl``: (local_h [T, 52, 3, 3], pelvis_w [T, 3])."""
    local_s = rot.axis_angle_to_matrix(np.asarray(joints_aa, dtype=np.float64))
    local_h = C @ local_s @ C.T
    local_h[:, 0] = local_s[:, 0] @ C.T
    return local_h, np.asarray(trans, dtype=np.float64) + PELVIS_REST


def full_pose(joints_aa: np.ndarray, model: str) -> np.ndarray:
    """[T, 165] (SMPL-X: root, 21 body, jaw, 2 eyes, 15 + 15 hand joints) or [T, 156] (SMPL-H:
    root, 21 body, 15 + 15 hand joints) with our bodies at their joint slots, others zero."""
    index = sk.SMPLX_JOINT_INDEX if model == "smplx" else sk.SMPLH_JOINT_INDEX
    joints = 55 if model == "smplx" else 52
    out = np.zeros((joints_aa.shape[0], joints, 3))
    out[:, index] = joints_aa
    return out.reshape(joints_aa.shape[0], 3 * joints)


def poses_to_joints(poses: np.ndarray) -> np.ndarray:
    """[T, 165] or [T, 156] pose vectors -> [T, 52, 3] in our body order."""
    index = sk.SMPLX_JOINT_INDEX if poses.shape[1] == 165 else sk.SMPLH_JOINT_INDEX
    return poses.reshape(poses.shape[0], -1, 3)[:, index]


def _gender(gender: str, as_bytes: bool) -> np.ndarray:
    return np.array(gender.encode() if as_bytes else gender)


def write_smplx_stageii(path: Path, motion: Motion, betas: np.ndarray, dtype: type,
                        gender: str = "neutral", gender_bytes: bool = False) -> Path:
    """A MoSh++ stage-II style SMPL-X file (``*_stageii.npz``): ``poses`` (T, 165) and the same
    numbers split into ``root_orient``, ``pose_body``, ``pose_jaw``, ``pose_eye``, ``pose_hand``;
    ``trans``, ``betas`` (16), ``num_betas``, ``gender``, ``surface_model_type``,
    ``mocap_frame_rate``, ``mocap_time_length``."""
    joints, trans = to_smpl(motion.local_h, motion.pelvis_w)
    poses = full_pose(joints, "smplx").astype(dtype)
    rate = float(motion.fps)
    return save_npz(
        path, gender=_gender(gender, gender_bytes), surface_model_type=np.array("smplx"),
        mocap_frame_rate=np.array(rate), mocap_time_length=np.array(motion.num_frames / rate),
        trans=trans.astype(dtype), poses=poses, betas=betas.astype(dtype),
        num_betas=np.array(NUM_BETAS), root_orient=poses[:, :3], pose_body=poses[:, 3:66],
        pose_hand=poses[:, 75:165], pose_jaw=poses[:, 66:69], pose_eye=poses[:, 69:75])


def write_smplh(path: Path, motion: Motion, betas: np.ndarray, dtype: type,
                gender: str = "male", gender_bytes: bool = False) -> Path:
    """An AMASS SMPL-H file (``*_poses.npz``): ``poses`` (T, 156), ``trans``, ``betas`` (16),
    ``gender``, ``mocap_framerate``, ``dmpls`` (T, 8; zero: no soft-tissue motion)."""
    joints, trans = to_smpl(motion.local_h, motion.pelvis_w)
    return save_npz(
        path, poses=full_pose(joints, "smplh").astype(dtype), gender=_gender(gender, gender_bytes),
        mocap_framerate=np.array(float(motion.fps)), betas=betas.astype(dtype),
        dmpls=np.zeros((motion.num_frames, 8), dtype=dtype), trans=trans.astype(dtype))


def write_shape(path: Path, betas: np.ndarray, gender: str) -> Path:
    """AMASS's per-subject ``shape.npz`` (SMPL-H folders): ``betas`` (16) and ``gender``."""
    return save_npz(path, betas=betas.astype(np.float64), gender=np.array(gender))


def read_motion(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """(local_h [T, 52, 3, 3], pelvis_w [T, 3], fps) of a file written here: the inverse
    conversion, for checks."""
    with np.load(path, allow_pickle=False) as f:
        rate_key = "mocap_frame_rate" if "mocap_frame_rate" in f.files else "mocap_framerate"
        local_h, pelvis_w = from_smpl(poses_to_joints(f["poses"].astype(np.float64)),
                                      f["trans"])
        return local_h, pelvis_w, float(f[rate_key])
