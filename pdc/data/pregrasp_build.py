"""The ``extract_pregrasps`` stage's work: GRAB sequences -> object assets + ``pregrasps.npz`` +
``stats.json`` (docs/objects.md, docs/artifacts.md)."""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pdc.assets.build import build_objects
from pdc.assets.config import ObjectAssetConfig
from pdc.assets.mesh import MeshLoadError, convex_hull, load_mesh
from pdc.data.grab import GrabSequence, find_grab_sequences, read_grab_sequence
from pdc.data.npz import save_npz
from pdc.data.pregrasp import (FINGER_DOF_NAMES, HAND_BODIES, SIDES, NoContact, Pregrasp,
                               PregraspRules, SurfaceDistance, extract_pregrasp)
from pdc.data.safe_npz import UnsafePickleError
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import HumanoidConfig, build_model
from pdc.io import write_json

log = logging.getLogger(__name__)

# The paper's object split (GRAB objects).
PAPER_TRAIN = ("torusmedium", "flashlight", "bowl", "lightbulb", "alarmclock", "hammer",
               "scissors", "cylindermedium", "stapler", "phone", "duck", "airplane", "knife",
               "cup", "wineglass", "fryingpan", "cylindersmall", "waterbottle", "banana", "mouse",
               "flute", "headphones", "stamp", "toothbrush", "watch")
PAPER_TEST = ("apple", "binoculars", "camera", "mug", "toothpaste")
DATA_HELP = ("Download GRAB (https://grab.is.tue.mpg.de) and unpack it there, or keep the "
             "default mini dataset (README, 'Real data').")


@dataclass(frozen=True)
class ExtractPregraspsConfig:
    """The ``extract_pregrasps`` params section."""

    pregrasp_offset_s: float = 0.1  # pre-grasp this long before the contact frame
    hand_use_distance: float = 0.2  # m: a hand with a joint this close at contact is used
    contact_distance: float = 0.015  # m: contact by distance, for sequences without labels
    wrist_source: str = "hand"  # hand: GRAB's MANO wrist; body: the humanoid's FK wrist
    train_objects: tuple[str, ...] = PAPER_TRAIN
    test_objects: tuple[str, ...] = PAPER_TEST
    keep_unlisted: bool = False  # keep sequences of objects in neither list (split 'other')
    objects: ObjectAssetConfig = field(default_factory=ObjectAssetConfig)

    def __post_init__(self):
        if self.wrist_source not in ("hand", "body"):
            raise ValueError(f"wrist_source must be hand or body, not {self.wrist_source!r}")
        both = set(self.train_objects) & set(self.test_objects)
        if both:
            raise ValueError(f"objects in both train and test: {sorted(both)}")

    def split(self, obj: str) -> str:
        if obj in self.train_objects:
            return "train"
        if obj in self.test_objects:
            return "test"
        return "other"

    @property
    def rules(self) -> PregraspRules:
        return PregraspRules(self.pregrasp_offset_s, self.hand_use_distance,
                             self.contact_distance, self.wrist_source)


class PregraspError(RuntimeError):
    """Nothing usable (the message says what and where)."""


def _hand_split(flags: np.ndarray) -> dict:
    """Counts and shares of right-only, left-only and both-hand pre-grasps, flags [S, 2]."""
    flags = np.asarray(flags, dtype=bool).reshape(-1, 2)
    counts = {"right": int(np.sum(~flags[:, 0] & flags[:, 1])),
              "left": int(np.sum(flags[:, 0] & ~flags[:, 1])),
              "both": int(np.sum(flags[:, 0] & flags[:, 1])),
              "none": int(np.sum(~flags[:, 0] & ~flags[:, 1]))}
    total = max(len(flags), 1)
    return {**counts, **{f"{k}_share": round(v / total, 4) for k, v in counts.items()}}


def _load_object_mesh(path: Path):
    """The canonical mesh for distances: the repaired mesh, or the convex hull of whatever
    vertices load (the same rule as the object asset)."""
    try:
        return load_mesh(path).mesh
    except MeshLoadError as exc:
        return convex_hull(exc.points if exc.points is not None else np.zeros((0, 3)))


def _read_all(grab_dir: Path, cfg: ExtractPregraspsConfig):
    seqs, dropped, unlisted, warnings = [], [], Counter(), []
    for path in find_grab_sequences(grab_dir):
        try:
            seq = read_grab_sequence(path, grab_dir)
        except (UnsafePickleError, ValueError) as exc:
            log.warning("skipping %s", exc)
            dropped.append({"sequence": str(path.relative_to(grab_dir)), "reason": "unreadable",
                            "detail": str(exc)})
            continue
        warnings += seq.warnings
        if cfg.split(seq.obj_name) == "other" and not cfg.keep_unlisted:
            unlisted[seq.obj_name] += 1
            continue
        seqs.append(seq)
    return seqs, dropped, dict(sorted(unlisted.items())), warnings


def _pack(pregrasps: list[Pregrasp], seqs: list[GrabSequence], cfg: ExtractPregraspsConfig
          ) -> dict[str, np.ndarray]:
    f32 = lambda key: np.stack([getattr(p, key) for p in pregrasps]).astype(np.float32)  # noqa
    return {
        "names": np.array([p.name for p in pregrasps], dtype=str),
        "objects": np.array([p.obj_name for p in pregrasps], dtype=str),
        "subjects": np.array([s.subject for s in seqs], dtype=str),
        "intents": np.array([s.intent for s in seqs], dtype=str),
        "splits": np.array([cfg.split(p.obj_name) for p in pregrasps], dtype=str),
        "fps": np.array([s.fps for s in seqs], dtype=np.float64),
        "num_frames": np.array([s.num_frames for s in seqs], dtype=np.int64),
        "contact_frame": np.array([p.contact_frame for p in pregrasps], dtype=np.int64),
        "pregrasp_frame": np.array([p.pregrasp_frame for p in pregrasps], dtype=np.int64),
        "contact_source": np.array([p.contact_source for p in pregrasps], dtype=str),
        "sides": np.array(SIDES, dtype=str),
        "hand_used": np.stack([p.hand_used for p in pregrasps]).astype(bool),
        "label_hands": np.stack([p.label_hands for p in pregrasps]).astype(bool),
        "wrist_pos_o": f32("wrist_pos_o"), "wrist_quat_o": f32("wrist_quat_o"),
        "finger_dof": f32("finger_dof"),
        "finger_dof_names": np.array([FINGER_DOF_NAMES[s] for s in SIDES], dtype=str),
        "hand_body_names": np.array([HAND_BODIES[s] for s in SIDES], dtype=str),
        "hand_pos_o": f32("hand_pos_o"), "hand_quat_o": f32("hand_quat_o"),
        "hand_distance": f32("hand_distance"),
        "object_pos_w": f32("object_pos_w"), "object_quat_w": f32("object_quat_w"),
        "rest_height": f32("rest_height"),
        "table_pos_w": f32("table_pos_w"), "table_quat_w": f32("table_quat_w"),
        "table_top_z": f32("table_top_z"),
        "pregrasp_offset_s": np.float64(cfg.pregrasp_offset_s),
        "wrist_source": np.array(cfg.wrist_source),
    }


def extract_pregrasps(grab_dir: str | Path, objects_out: str | Path, pregrasps_out: str | Path,
                      cache_dir: str | Path | None, cfg: ExtractPregraspsConfig) -> dict:
    """Build the object assets of every kept sequence's object, then every pre-grasp; write
    ``pregrasps_out/pregrasps.npz`` and ``stats.json``; return the stats plus ``run`` (timings,
    cache hits: not written). ``PregraspError`` if nothing usable remains."""
    start = time.perf_counter()
    grab_dir, pregrasps_out = Path(grab_dir), Path(pregrasps_out)
    if not grab_dir.is_dir():
        raise PregraspError(f"{grab_dir}: GRAB folder not found. {DATA_HELP}")
    seqs, dropped, unlisted, warnings = _read_all(grab_dir, cfg)
    if not seqs:
        raise PregraspError(f"{grab_dir}: no usable GRAB sequence ({len(dropped)} unreadable, "
                            f"unlisted objects {unlisted}). {DATA_HELP}")
    meshes = {}
    for seq in seqs:
        meshes.setdefault(seq.obj_name, seq.obj_mesh)
    objects = build_objects(meshes, objects_out, cache_dir, cfg.objects)
    object_seconds = time.perf_counter() - start

    skeleton = sk.Skeleton.default()
    model = build_model(HumanoidConfig(floor=False), skeleton)
    surfaces, tables, kept, pregrasps = {}, {}, [], []
    for seq in seqs:
        if seq.obj_name in objects["failed"]:
            dropped.append({"sequence": seq.name, "reason": "object_failed",
                            "detail": objects["failed"][seq.obj_name]})
            continue
        if seq.obj_name not in surfaces:
            mesh = _load_object_mesh(seq.obj_mesh)
            surfaces[seq.obj_name] = (mesh, SurfaceDistance(mesh))
        mesh, surface = surfaces[seq.obj_name]
        table = None
        if seq.table_mesh is not None:
            if seq.table_mesh not in tables:
                try:
                    tables[seq.table_mesh] = load_mesh(seq.table_mesh).mesh
                except MeshLoadError as exc:
                    log.warning("%s: table mesh unreadable (%s)", seq.path, exc)
                    warnings.append(f"{seq.path}:table: mesh unreadable ({exc})")
                    tables[seq.table_mesh] = None
            table = tables[seq.table_mesh]
        try:
            pregrasps.append(extract_pregrasp(seq, mesh, model, skeleton, cfg.rules, surface,
                                              table))
            kept.append(seq)
        except NoContact as exc:
            log.warning("dropping %s", exc)
            dropped.append({"sequence": seq.name, "reason": "no_contact", "detail": str(exc)})
    if not pregrasps:
        raise PregraspError(f"{grab_dir}: none of the {len(seqs)} sequences gave a pre-grasp; "
                            "see the warnings")
    pregrasps_out.mkdir(parents=True, exist_ok=True)
    arrays = _pack(pregrasps, kept, cfg)
    save_npz(pregrasps_out / "pregrasps.npz", **arrays)
    stats = _stats(arrays, pregrasps, dropped, unlisted, warnings, objects, cfg)
    write_json(pregrasps_out / "stats.json", stats)
    run = {"seconds": round(time.perf_counter() - start, 3),
           "object_seconds": round(object_seconds, 3), "objects": objects["run"]}
    log.info("%d pre-grasps from %d sequences, %d objects in %.1f s", len(pregrasps),
             len(seqs), len(objects["objects"]), run["seconds"])
    return {**stats, "run": run}


def _stats(arrays, pregrasps, dropped, unlisted, warnings, objects, cfg) -> dict:
    used = arrays["hand_used"]
    splits = arrays["splits"]
    dist = arrays["hand_distance"][used]
    agree = int(np.sum(np.all(arrays["hand_used"] == arrays["label_hands"], axis=1)
                       & (arrays["contact_source"] == "labels")))
    return {
        "sequences": len(pregrasps),
        "sequences_read": len(pregrasps) + len(dropped) + sum(unlisted.values()),
        "dropped": dict(sorted(Counter(d["reason"] for d in dropped).items())),
        "dropped_sequences": dropped,
        "unlisted_objects": unlisted,
        "objects": len(set(arrays["objects"])),
        "objects_by_split": {s: sorted(set(arrays["objects"][splits == s]))
                             for s in ("train", "test", "other") if np.any(splits == s)},
        "sequences_by_split": {s: int(np.sum(splits == s)) for s in ("train", "test", "other")
                               if np.any(splits == s)},
        "hand_use": {"all": _hand_split(used),
                     **{s: _hand_split(used[splits == s]) for s in ("train", "test", "other")
                        if np.any(splits == s)}},
        "hand_use_matches_labels": agree,
        "contact_source": dict(sorted(Counter(arrays["contact_source"].tolist()).items())),
        "pregrasp_offset_frames": sorted(set((arrays["contact_frame"]
                                              - arrays["pregrasp_frame"]).tolist())),
        "pregrasp_joint_distance_m": {
            "mean": round(float(dist.mean()), 5) if dist.size else None,
            "max": round(float(dist.max()), 5) if dist.size else None},
        "wrist_gap_max_m": round(max(p.wrist_gap for p in pregrasps), 5),
        "rest_motion_max_m": round(max(p.rest_motion for p in pregrasps), 5),
        "object_hulls": {n: o["hulls"] for n, o in objects["objects"].items()},
        "object_methods": dict(sorted(Counter(o["method"] for o in
                                              objects["objects"].values()).items())),
        "object_fallbacks": objects["fallbacks"],
        "objects_failed": objects["failed"],
        "read_warnings": warnings,
    }
