"""The motion library: every clip packed into one ``motions.npz`` (docs/artifacts.md).

Clips are concatenated along the frame axis; ``clip_start`` / ``clip_length`` index them. Big
arrays are float32; quaternions are (w, x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pdc.data.npz import save_npz
from pdc.humanoid import skeleton as sk

FRAME_KEYS = ("root_pos", "root_quat", "dof_pos", "dof_vel", "body_pos", "body_quat",
              "body_vel", "body_angvel")
_SHAPES = {"root_pos": (3,), "root_quat": (4,), "dof_pos": (sk.NUM_DOFS,),
           "dof_vel": (sk.NUM_DOFS,), "body_pos": (sk.NUM_BODIES, 3),
           "body_quat": (sk.NUM_BODIES, 4), "body_vel": (sk.NUM_BODIES, 3),
           "body_angvel": (sk.NUM_BODIES, 3)}
STANDING_SPEED = 0.3  # m/s: the pelvis moves slower than this in a standing frame
STANDING_HEAD_DROP = 0.08  # m below its upright height the head may be in a standing frame


@dataclass
class MotionLibrary:
    """All clips, packed. Frame arrays [F, ...] (F = total frames); clip arrays [C]."""

    fps: float
    clip_names: np.ndarray
    clip_sources: np.ndarray
    clip_hands: np.ndarray
    clip_start: np.ndarray
    clip_length: np.ndarray
    frames: dict[str, np.ndarray]
    skeleton_offsets: np.ndarray
    pelvis_rest_s: np.ndarray

    @property
    def num_clips(self) -> int:
        return len(self.clip_names)

    @property
    def num_frames(self) -> int:
        return int(self.clip_length.sum())

    def standing_frames(self, max_speed: float, max_head_drop: float = STANDING_HEAD_DROP
                        ) -> np.ndarray:
        """Indices of the frames where the body stands upright: the pelvis moving slower than
        ``max_speed`` (m/s, horizontally) and the head within ``max_head_drop`` (m) of its
        upright height (the library's 95th percentile), so a clip bent over a table or
        crouching is no start pose; every frame if none qualifies."""
        f = self.frames
        speed = np.linalg.norm(f["body_vel"][:, 0, :2], axis=-1)
        head = f["body_pos"][:, sk.BODY_NAMES.index("Head"), 2]
        upright = head >= np.percentile(head, 95) - max_head_drop
        ids = np.flatnonzero((speed < max_speed) & upright)
        return ids if ids.size else np.arange(self.num_frames)

    def clip(self, index: int) -> dict[str, np.ndarray]:
        """Frame arrays of one clip."""
        s, n = int(self.clip_start[index]), int(self.clip_length[index])
        return {k: v[s:s + n] for k, v in self.frames.items()}

    @staticmethod
    def from_clips(clips, fps: float, skeleton: sk.Skeleton) -> "MotionLibrary":
        lengths = np.array([c.root_pos.shape[0] for c in clips], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        frames = {k: np.concatenate([getattr(c, k) for c in clips], dtype=np.float32)
                  for k in FRAME_KEYS}
        return MotionLibrary(
            fps=float(fps), clip_names=np.array([c.name for c in clips]),
            clip_sources=np.array([c.source for c in clips]),
            clip_hands=np.array([c.hands for c in clips]), clip_start=starts,
            clip_length=lengths, frames=frames, skeleton_offsets=skeleton.offsets_h,
            pelvis_rest_s=skeleton.pelvis_rest_s)

    def save(self, path: str | Path) -> Path:
        return save_npz(path, compress=False, fps=np.float64(self.fps), body_names=np.array(sk.BODY_NAMES),
                        dof_names=np.array(sk.DOF_NAMES), clip_names=self.clip_names,
                        clip_sources=self.clip_sources, clip_hands=self.clip_hands,
                        clip_start=self.clip_start, clip_length=self.clip_length,
                        skeleton_offsets=self.skeleton_offsets,
                        pelvis_rest_s=self.pelvis_rest_s, **self.frames)

    @staticmethod
    def load(path: str | Path) -> "MotionLibrary":
        """Load and check a ``motions.npz``; ``ValueError`` naming the file and the problem."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: motion library not found (run `dvc repro "
                                    "retarget`)")
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
        except Exception as exc:  # noqa: BLE001 - any read failure is reported the same way
            raise ValueError(f"{path}: cannot read motion library ({exc})") from exc
        missing = [k for k in FRAME_KEYS + ("fps", "clip_names", "clip_start", "clip_length")
                   if k not in data]
        if missing:
            raise ValueError(f"{path}: not a motion library, missing {', '.join(missing)}")
        if tuple(data["body_names"]) != sk.BODY_NAMES:
            raise ValueError(f"{path}: body names differ from this humanoid's")
        total = int(data["clip_length"].sum())
        for key, shape in _SHAPES.items():
            if data[key].shape != (total,) + shape:
                raise ValueError(f"{path}: {key} has shape {data[key].shape}, expected "
                                 f"{(total,) + shape}")
        return MotionLibrary(
            fps=float(data["fps"]), clip_names=data["clip_names"],
            clip_sources=data["clip_sources"], clip_hands=data["clip_hands"],
            clip_start=data["clip_start"], clip_length=data["clip_length"],
            frames={k: data[k] for k in FRAME_KEYS}, skeleton_offsets=data["skeleton_offsets"],
            pelvis_rest_s=data["pelvis_rest_s"])
