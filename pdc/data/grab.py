"""Reading GRAB sequences (pickled dicts in ``.npz``) through the restricted unpickler.

A GRAB sequence holds ``body``, ``lhand``, ``rhand``, ``object``, ``table`` and ``contact``, each a
0-d object array holding a dict, beside scalars (``framerate``, ``n_frames``, ``obj_name``, ...).
``safe_npz.load_npz`` reads them without letting a crafted file run code.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pdc.data.safe_npz import UnsafePickleError, load_npz
from pdc.humanoid import skeleton as sk

log = logging.getLogger(__name__)

# Our 30 hand bodies (skeleton.HAND_BODY_IDS order) in GRAB's SMPL-X ``fullpose`` joint list.
_HAND_JOINTS = sk.SMPLX_JOINT_INDEX[sk.HAND_BODY_IDS]


@dataclass
class HandClip:
    """Finger motion of one GRAB sequence: ``hands_aa`` [T, 30, 3] axis-angle, SMPL axes, in
    ``skeleton.HAND_BODY_IDS`` order (15 left then 15 right)."""

    name: str
    fps: float
    hands_aa: np.ndarray


def read_grab(path: str | Path, keys: list[str] | None = None) -> dict:
    """A GRAB sequence as a dict (dict entries unwrapped); ``ValueError`` naming the file."""
    path = Path(path)
    seq = load_npz(path, keys)
    for key in keys or ("body", "framerate"):
        if key not in seq:
            raise ValueError(f"{path}: not a GRAB sequence, missing '{key}'")
    return seq


def read_hand_clip(path: str | Path, root: str | Path | None = None) -> HandClip:
    """The hand part of ``body['params']['fullpose']`` of one GRAB sequence."""
    path = Path(path)
    seq = read_grab(path, ["body", "framerate"])
    body = seq["body"]
    try:
        fullpose = np.asarray(body["params"]["fullpose"], dtype=np.float64)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: body['params']['fullpose'] missing") from exc
    if fullpose.ndim != 2 or fullpose.shape[1] != 165 or fullpose.shape[0] < 2:
        raise ValueError(f"{path}: fullpose has shape {fullpose.shape}, expected (T>=2, 165)")
    if not np.isfinite(fullpose).all():
        raise ValueError(f"{path}: NaN in fullpose")
    fps = float(np.asarray(seq["framerate"]).item())
    name = str(path.relative_to(root)) if root is not None else path.name
    return HandClip(name=name, fps=fps,
                    hands_aa=fullpose.reshape(-1, 55, 3)[:, _HAND_JOINTS].copy())


def load_hand_clips(root: str | Path) -> list[HandClip]:
    """Every readable GRAB sequence under ``root`` (recursively, sorted); unreadable files are
    skipped with a warning naming the file, unsafe pickles refused the same way."""
    root = Path(root)
    clips = []
    for path in sorted(root.rglob("*.npz")):
        try:
            clips.append(read_hand_clip(path, root))
        except (UnsafePickleError, ValueError) as exc:
            log.warning("skipping hand motion %s", exc)
    return clips
