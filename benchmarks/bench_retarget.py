"""Retargeting throughput: output frames per second on one core.

Writes synthetic AMASS files (SMPL-X layout, float64, uncompressed like AMASS's own, 120 Hz, smooth upright motion with flat hands, so
hand augmentation runs too) into a temporary folder, retargets them to 30 Hz end to end (reading,
resampling, hand motion, Euler decomposition, FK, cleaning, writing), and compares with the
baseline measured in the same run: MuJoCo forward kinematics alone over the same output frames,
the floor no retargeter that calls it can beat. The last line is JSON.

    python benchmarks/bench_retarget.py [--clips 8 --seconds 60]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from pdc.data.build_library import build_motion_library
from pdc.data.npz import save_npz
from pdc.data.retarget import RetargetConfig
from pdc.humanoid import kinematics as kin
from pdc.humanoid.builder import HumanoidConfig, build_model

TARGET = 50_000  # output frames per second per core (issue: all of AMASS in minutes)


def synthetic_amass(path: Path, seconds: float, fps: float, rng: np.random.Generator) -> None:
    t = np.arange(int(seconds * fps)) / fps
    freq = rng.uniform(0.2, 1.5, size=(1, 165))
    phase = rng.uniform(0, 2 * np.pi, size=(1, 165))
    poses = 0.15 * np.sin(2 * np.pi * freq * t[:, None] + phase)
    poses[:, 75:] = 0.0  # flat hands: the retargeter adds GRAB hand motion
    poses[:, 0] = np.pi / 2 + poses[:, 0] * 0.1  # upright in AMASS's z-up world
    trans = np.stack([0.5 * t, 0.1 * np.sin(t), 0.9 + 0.01 * np.sin(3 * t)], axis=1)
    save_npz(path, compress=False, poses=poses, trans=trans, betas=np.zeros(16),  # as AMASS
             mocap_frame_rate=np.float64(fps), gender=np.array("neutral"),
             surface_model_type=np.array("smplx"))


def synthetic_grab(path: Path, rng: np.random.Generator) -> None:
    num = 240
    fullpose = np.zeros((num, 165))
    fullpose[:, 75:] = 0.3 * np.sin(np.linspace(0, 3, num))[:, None] * rng.uniform(0, 1, 90)
    body = {"params": {"fullpose": fullpose}}
    save_npz(path, allow_pickle=True, body=np.array(body, dtype=object),
             framerate=np.array(120.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clips", type=int, default=8)
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for i in range(args.clips):
            synthetic_amass(tmp / "amass" / f"clip{i:03d}_stageii.npz", args.seconds, 120.0, rng)
        synthetic_grab(tmp / "grab" / "s1" / "hands.npz", rng)
        start = time.perf_counter()
        stats = build_motion_library(tmp / "amass", tmp / "grab", tmp / "out", RetargetConfig(),
                                     progress=False)
        seconds = time.perf_counter() - start
        frames = stats["frames"]
        lib = np.load(tmp / "out" / "motions.npz")
        model = build_model(HumanoidConfig(floor=False))
        start = time.perf_counter()
        kin.forward_kinematics(model, lib["root_pos"].astype(float),
                               lib["root_quat"].astype(float), lib["dof_pos"].astype(float))
        fk_seconds = time.perf_counter() - start
    result = {
        "benchmark": "retarget", "clips": stats["clips_kept"], "output_frames": frames,
        "seconds": round(seconds, 3), "frames_per_s": round(frames / seconds),
        "baseline_fk_only_frames_per_s": round(frames / fk_seconds),
        "ratio_vs_fk_only": round(fk_seconds / seconds, 3),
        "target_frames_per_s": TARGET, "meets_target": frames / seconds >= TARGET,
        "amass_4M_frames_minutes": round(4e6 / (frames / seconds) / 60, 1),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
