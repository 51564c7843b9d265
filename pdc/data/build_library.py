"""The ``retarget`` stage's work: every AMASS file under a folder -> ``motions.npz`` +
``stats.json``."""

from __future__ import annotations

import logging
import time
import zlib
from collections import Counter
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pdc.data.amass import MotionFileError, find_motion_files, read_amass
from pdc.data.grab import load_hand_clips
from pdc.data.motionlib import MotionLibrary
from pdc.data.retarget import DroppedClip, RetargetConfig, retarget_clip
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import HumanoidConfig, build_model
from pdc.io import write_json

log = logging.getLogger(__name__)

DATA_HELP = ("Download AMASS (https://amass.is.tue.mpg.de, 'SMPL-X G' or 'SMPL+H G' body data) "
             "and unpack it there, or keep the default mini dataset (see README, 'Real data').")


class RetargetError(RuntimeError):
    """Nothing usable to retarget (the message says what and where)."""


def clip_rng(seed: int, name: str) -> np.random.Generator:
    """A generator per clip from the params seed and the clip name: the same clip gets the same
    hand motion whatever else is in the data set."""
    return np.random.default_rng([seed, zlib.crc32(name.encode())])


def build_motion_library(amass_dir: str | Path, hands_dir: str | Path | None,
                         out_dir: str | Path, cfg: RetargetConfig,
                         progress: bool = True) -> dict:
    """Retarget every clip; write ``out_dir/motions.npz`` and ``out_dir/stats.json``; return the
    stats. Unusable files are skipped with a warning; ``RetargetError`` if none remain."""
    amass_dir, out_dir = Path(amass_dir), Path(out_dir)
    if not amass_dir.is_dir():
        raise RetargetError(f"{amass_dir}: AMASS folder not found. {DATA_HELP}")
    files = find_motion_files(amass_dir)
    if not files:
        raise RetargetError(f"{amass_dir}: no AMASS .npz files found. {DATA_HELP}")
    hand_clips = []
    if hands_dir:
        if not Path(hands_dir).is_dir():
            raise RetargetError(f"{hands_dir}: hand-motion (GRAB) folder not found; pass "
                                "--hands '' to retarget without adding hand motion")
        hand_clips = load_hand_clips(hands_dir)
    skeleton = sk.Skeleton.from_smplx(cfg.smplx_model) if cfg.smplx_model \
        else sk.Skeleton.default()
    model = build_model(HumanoidConfig(floor=False), skeleton)

    start = time.perf_counter()
    clips, dropped, formats = [], [], Counter()
    for path in tqdm(files, desc="retarget", unit="clip", disable=not progress):
        name = str(path.relative_to(amass_dir).with_suffix(""))
        try:
            motion = read_amass(path)
            formats[motion.model] += 1
            clips.append(retarget_clip(motion, name, model, skeleton, cfg, hand_clips,
                                       clip_rng(cfg.seed, name)))
        except MotionFileError as exc:
            log.warning("skipping %s", exc)
            dropped.append({"clip": name, "reason": "unreadable", "detail": exc.reason})
        except DroppedClip as exc:
            log.info("dropping %s (%s)", name, exc)
            dropped.append({"clip": name, "reason": exc.reason, "detail": str(exc)})
    seconds = time.perf_counter() - start
    if not clips:
        raise RetargetError(f"{amass_dir}: none of the {len(files)} files gave a usable clip "
                            f"({dict(Counter(d['reason'] for d in dropped))}); see the warnings")

    library = MotionLibrary.from_clips(clips, cfg.fps, skeleton)
    out_dir.mkdir(parents=True, exist_ok=True)
    library.save(out_dir / "motions.npz")
    hands = Counter("own" if c.hands == "own" else "none" if c.hands == "none" else "grab"
                    for c in clips)
    stats = {
        "clips_read": len(files), "clips_kept": len(clips),
        "dropped": dict(sorted(Counter(d["reason"] for d in dropped).items())),
        "dropped_clips": dropped, "frames": library.num_frames,
        "hours": round(library.num_frames / cfg.fps / 3600.0, 6), "fps": cfg.fps,
        "formats": dict(sorted(formats.items())), "hands": dict(sorted(hands.items())),
        "hand_clips_available": len(hand_clips),
        "finger_clipped_fraction": round(float(np.mean([c.finger_clipped for c in clips])), 6),
    }
    write_json(out_dir / "stats.json", stats)
    log.info("retargeted %d clips, %d frames in %.1f s", len(clips), library.num_frames, seconds)
    return stats
