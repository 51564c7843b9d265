"""The mini dataset: a handful of AMASS-like motions and GRAB-like grasps in the real formats.

Output (``out`` is the dataset root, e.g. ``data/raw/mini``)::

    amass/MiniSet/subject1/<clip>_stageii.npz   SMPL-X stage-II files (gender 'neutral')
    amass/MiniSet/subject2/<clip>_poses.npz     SMPL-H files, plus AMASS's shape.npz
    amass/MiniLab/trial01/<clip>_stageii.npz    more SMPL-X files (gender stored as bytes)
    amass/MiniReach/subject3/reach_random_<k>_<side>_stageii.npz   ``random_reaches`` reaches to
                                                random points in front (alternating hands)
    amass/MiniReach/subject3/reach_table_<k>_<side>_stageii.npz    ``table_reaches`` reaches down
                                                to just above a table top (alternating hands)
    grab/s1/<object>_lift.npz ...               GRAB sequences
    grab/tools/object_meshes/contact_meshes/<object>.ply, table.ply

Every file is a pure function of the config: the same seed gives byte-identical files.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from pdc.data.mini import amass_format as af
from pdc.data.mini import grab, motions
from pdc.data.mini.objects import OBJECTS, object_mesh, table_mesh, write_ply
from pdc.data.mini.pose import Motion, Rig

NON_WHOLE_RATE = 119.99998  # a real AMASS quirk: rates that are not whole numbers


@dataclass(frozen=True)
class MiniDataConfig:
    """The ``mini_data`` params section."""

    seed: int = 0
    duration_scale: float = 1.0  # every clip's nominal length (3-8 s) times this (tests: ~0.3)
    amass: bool = True
    grab: bool = True
    table_height: float = 0.9  # m, GRAB table top
    random_reaches: int = 12  # extra clips reaching to random points (the prior's variety)
    table_reaches: int = 12  # clips reaching down to just above a table top ...
    reach_table_height: float = 0.75  # ... this high (m): the tabletop's and kitchens' tops


@dataclass(frozen=True)
class ClipSpec:
    """One AMASS file: which motion, where, in which layout ('smplx' or 'smplh'), at what rate,
    stored as what dtype, with which gender encoding, and with finger motion or flat hands."""

    relpath: str
    make: Callable[..., Motion]
    layout: str
    fps: float
    dtype: type
    fingers: bool
    gender: str
    gender_bytes: bool = False


CLIPS: tuple[ClipSpec, ...] = (
    ClipSpec("MiniSet/subject1/idle_stageii.npz", motions.idle, "smplx", 120.0, np.float64,
             False, "neutral"),
    ClipSpec("MiniSet/subject1/walk_curve_stageii.npz", motions.walk_curve, "smplx",
             NON_WHOLE_RATE, np.float32, False, "neutral"),
    ClipSpec("MiniSet/subject1/reach_forward_right_stageii.npz", motions.reach_forward_right,
             "smplx", 120.0, np.float64, True, "neutral"),
    ClipSpec("MiniSet/subject2/walk_straight_poses.npz", motions.walk_straight, "smplh", 120.0,
             np.float64, False, "male"),
    ClipSpec("MiniSet/subject2/turn_in_place_poses.npz", motions.turn_in_place, "smplh", 60.0,
             np.float32, False, "male"),
    ClipSpec("MiniSet/subject2/reach_left_left_poses.npz", motions.reach_left_left, "smplh",
             60.0, np.float32, True, "male"),
    ClipSpec("MiniLab/trial01/reach_right_right_stageii.npz", motions.reach_right_right,
             "smplx", 60.0, np.float32, True, "neutral", True),
    ClipSpec("MiniLab/trial01/crouch_stageii.npz", motions.crouch, "smplx", NON_WHOLE_RATE,
             np.float64, False, "neutral", True),
)
SUBJECT_GENDER = {"MiniSet/subject2": "male"}
REACH_FOLDER = "MiniReach/subject3"


def clip_specs(cfg: MiniDataConfig) -> tuple[ClipSpec, ...]:
    """Every AMASS clip of the config: ``CLIPS``, then ``cfg.random_reaches`` random reaches,
    then ``cfg.table_reaches`` reaches down to the table (each family with hands alternating,
    left first; each clip its own random target from its index's generator).
    Without the random reaches a latent prior has little to encode: from a state of one of
    eight clips the next action is nearly determined, so its decoder learns to ignore z."""
    reaches = []
    for k in range(cfg.random_reaches):
        side = "LR"[k % 2]
        make = functools.partial(motions.reach_random, side=side)
        reaches.append(ClipSpec(f"{REACH_FOLDER}/reach_random_{k:02d}_{side.lower()}_stageii.npz",
                                make, "smplx", 60.0, np.float32, True, "neutral"))
    for k in range(cfg.table_reaches):  # after the others: their generators stay as they were
        side = "LR"[k % 2]
        make = functools.partial(motions.reach_table, side=side,
                                 table_height=cfg.reach_table_height)
        reaches.append(ClipSpec(f"{REACH_FOLDER}/reach_table_{k:02d}_{side.lower()}_stageii.npz",
                                make, "smplx", 60.0, np.float32, True, "neutral"))
    return CLIPS + tuple(reaches)  # SMPL-H subject folders get a shape.npz


def _betas(seed: int, folder: str) -> np.ndarray:
    """One subject's 16 shape coefficients (small, so the body stays near the mean)."""
    tag = sum(ord(c) * (i + 1) for i, c in enumerate(folder))
    return np.random.default_rng([seed, 1000, tag]).normal(0.0, 0.5, af.NUM_BETAS)


def write_amass(out: Path, cfg: MiniDataConfig, rig: Rig) -> list[Path]:
    """Write the AMASS clips under ``out``; returns their paths."""
    paths = []
    for key in ("random_reaches", "table_reaches"):
        if getattr(cfg, key) < 0:
            raise ValueError(f"mini_data.{key} must be >= 0, got {getattr(cfg, key)}")
    if not 0.3 <= cfg.reach_table_height <= 1.2:
        raise ValueError("mini_data.reach_table_height must be a table top height in m "
                         f"(0.3-1.2), got {cfg.reach_table_height}")
    for k, spec in enumerate(clip_specs(cfg)):
        rng = np.random.default_rng([cfg.seed, k])
        motion = spec.make(rig, spec.fps, cfg.duration_scale, rng, fingers=spec.fingers)
        folder = str(Path(spec.relpath).parent)
        betas = _betas(cfg.seed, folder)
        path = out / spec.relpath
        if spec.layout == "smplx":
            af.write_smplx_stageii(path, motion, betas, spec.dtype, spec.gender,
                                   spec.gender_bytes)
        else:
            af.write_smplh(path, motion, betas, spec.dtype, spec.gender, spec.gender_bytes)
        paths.append(path)
    for folder, gender in SUBJECT_GENDER.items():
        paths.append(af.write_shape(out / folder / "shape.npz", _betas(cfg.seed, folder), gender))
    return paths


def write_grab(out: Path, cfg: MiniDataConfig, rig: Rig) -> list[Path]:
    """Write the object meshes and GRAB sequences under ``out``; returns their paths."""
    paths = []
    meshes = {}
    for name, prim in OBJECTS.items():
        meshes[name] = object_mesh(prim)
        paths.append(write_ply(out / grab.MESH_DIR / f"{name}.ply", meshes[name]))
    paths.append(write_ply(out / grab.MESH_DIR / f"{grab.TABLE_NAME}.ply",
                           table_mesh(cfg.table_height)))
    for k, spec in enumerate(grab.SEQUENCES):
        rng = np.random.default_rng([cfg.seed, 100 + k])
        scene = grab.compose(rig, spec, np.asarray(meshes[spec.obj].vertices), cfg.table_height,
                             cfg.duration_scale, rng)
        paths.append(grab.write_sequence(out / spec.relpath, rig, scene))
    return paths


def generate_mini(out: str | Path, cfg: MiniDataConfig) -> dict:
    """Generate the mini dataset under ``out`` (``amass/`` and ``grab/``); returns a summary:
    file counts, total bytes and seconds taken."""
    if cfg.duration_scale <= 0:
        raise ValueError(f"mini_data.duration_scale must be > 0, got {cfg.duration_scale}")
    out = Path(out)
    start = time.perf_counter()
    rig = Rig.default()
    files = {"amass": [], "grab": []}
    if cfg.amass:
        files["amass"] = write_amass(out / "amass", cfg, rig)
    if cfg.grab:
        files["grab"] = write_grab(out / "grab", cfg, rig)
    every = files["amass"] + files["grab"]
    return {"out": str(out), "amass_files": len(files["amass"]),
            "grab_files": len(files["grab"]), "bytes": int(sum(p.stat().st_size for p in every)),
            "seconds": round(time.perf_counter() - start, 2),
            "files": [str(p.relative_to(out)) for p in every]}
