"""Reading AMASS motion files (SMPL-H, SMPL-X, and SMPL-X with split pose keys).

Only plain numeric keys are read, so ``allow_pickle`` is never needed even where a file also holds
pickled marker data. Rotations stay in the body model's native axes (x left, y up, z forward);
the retargeter changes basis.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pdc.data.npz import load_arrays
from pdc.humanoid import skeleton as sk


class MotionFileError(ValueError):
    """A file that cannot be used, with the reason (the message names the file)."""

    def __init__(self, path: Path | str, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path = Path(path)
        self.reason = reason


@dataclass
class AmassMotion:
    """One AMASS clip. ``joints_aa`` [T, 52, 3]: axis-angle per body in our body order (row 0 the
    root orientation in the world), SMPL axes; ``trans`` [T, 3] the model origin, metres."""

    path: Path
    fps: float
    trans: np.ndarray
    joints_aa: np.ndarray
    model: str  # "smplh" or "smplx"
    gender: str
    has_hands: bool


_HAND_EPS = 1e-6
_KEYS = ("mocap_framerate", "mocap_frame_rate", "trans", "poses", "root_orient", "pose_body",
         "pose_hand")
NOT_A_MOTION = ("shape.npz",)  # AMASS ships per-subject body shapes beside the motions


def _scalar(value) -> object:
    arr = np.asarray(value)
    return arr.item() if arr.size == 1 else arr


def _gender(path: Path) -> str:
    """``gender`` as str or bytes; "neutral" where absent or stored as a pickled object."""
    try:
        files = load_arrays(path, ["gender"])
    except ValueError:
        return "neutral"
    if "gender" not in files:
        return "neutral"
    g = _scalar(files["gender"])
    if isinstance(g, bytes):
        g = g.decode("utf-8", "replace")
    return str(g).strip().lower()


def read_amass(path: str | Path) -> AmassMotion:
    """Read one AMASS ``.npz``; raise ``MotionFileError`` saying why a file is unusable."""
    path = Path(path)
    try:
        f = load_arrays(path, list(_KEYS))
        keys = set(f)
        fps_key = next((k for k in ("mocap_framerate", "mocap_frame_rate") if k in keys), None)
        if fps_key is None:
            raise MotionFileError(path, "missing keys: no mocap_framerate or mocap_frame_rate")
        if "trans" not in keys:
            raise MotionFileError(path, "missing keys: trans")
        fps = float(_scalar(f[fps_key]))
        trans = np.asarray(f["trans"], dtype=np.float64)
        gender = _gender(path)
        if "poses" in keys:
            poses = np.asarray(f["poses"], dtype=np.float64)
            if poses.ndim != 2 or poses.shape[1] not in (156, 165):
                raise MotionFileError(path, f"poses has shape {poses.shape}, expected "
                                      "(T, 156) for SMPL-H or (T, 165) for SMPL-X")
            model = "smplh" if poses.shape[1] == 156 else "smplx"
        elif {"root_orient", "pose_body", "pose_hand"} <= keys:
            parts = [np.asarray(f[k], dtype=np.float64) for k in ("root_orient", "pose_body")]
            hands = np.asarray(f["pose_hand"], dtype=np.float64)
            poses = np.concatenate(parts + [np.zeros((parts[0].shape[0], 9)), hands], axis=1)
            model = "smplx"
        else:
            raise MotionFileError(path, "missing keys: no poses, nor root_orient + "
                                  "pose_body + pose_hand")
    except MotionFileError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise MotionFileError(path, f"corrupt or truncated file ({exc})") from exc

    num = poses.shape[0]
    if num == 0:
        raise MotionFileError(path, "zero frames")
    if trans.shape != (num, 3):
        raise MotionFileError(path, f"trans has shape {trans.shape}, expected ({num}, 3)")
    if not np.isfinite(fps) or fps <= 0:
        raise MotionFileError(path, f"bad frame rate {fps}")
    if not (np.isfinite(poses).all() and np.isfinite(trans).all()):
        raise MotionFileError(path, "NaN or infinite values in poses or trans")
    index = sk.SMPLH_JOINT_INDEX if model == "smplh" else sk.SMPLX_JOINT_INDEX
    joints_aa = poses.reshape(num, -1, 3)[:, index]
    hand_rows = sk.HAND_BODY_IDS
    has_hands = bool(np.abs(joints_aa[:, hand_rows]).max() > _HAND_EPS)
    return AmassMotion(path=path, fps=fps, trans=trans, joints_aa=joints_aa, model=model,
                       gender=gender, has_hands=has_hands)


def find_motion_files(root: str | Path) -> list[Path]:
    """Every AMASS motion ``.npz`` under ``root``, recursively, sorted (per-subject shape files
    excluded)."""
    root = Path(root)
    return sorted(p for p in root.rglob("*.npz") if p.name not in NOT_A_MOTION)
