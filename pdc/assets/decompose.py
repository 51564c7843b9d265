"""Collision geometry: CoACD convex decomposition, cached by mesh hash, or the convex hull.

The cache is a folder of ``<key>.npz`` files, one per (mesh bytes, CoACD settings, CoACD version):
a rerun, or another stage's run over the same meshes, reuses each decomposition instead of
recomputing it (the torus of the mini set takes ~5 s; a real GRAB object 5-60 s).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from pdc.assets.config import ObjectAssetConfig
from pdc.assets.mesh import LoadedMesh
from pdc.data.npz import save_npz

log = logging.getLogger(__name__)

CACHE_VERSION = 1  # bump when what is cached (or how the mesh is repaired first) changes


@dataclass
class Decomposition:
    """Convex pieces of an object (its own frame). ``method``: 'coacd' or 'convex_hull';
    ``fallback``: why the convex hull was used ('' for CoACD); ``seconds``: CoACD time (0 on a
    cache hit); ``preprocess``: CoACD's manifold preprocessing on or off."""

    hulls: list[trimesh.Trimesh]
    method: str
    fallback: str = ""
    preprocess: str = "off"
    cache_hit: bool = False
    seconds: float = 0.0
    dropped_slivers: int = 0
    warnings: list[str] = field(default_factory=list)


def preprocess_mode(cfg: ObjectAssetConfig, watertight: bool) -> str:
    """CoACD's manifold preprocessing: ``auto`` turns it off for watertight meshes (about 10x
    faster, and the mesh is already a valid volume) and on for the others."""
    if cfg.preprocess == "auto":
        return "off" if watertight else "on"
    return cfg.preprocess


def cache_key(mesh_sha: str, cfg: ObjectAssetConfig, preprocess: str) -> str:
    import coacd
    settings = {"mesh": mesh_sha, "threshold": cfg.coacd_threshold, "max_hulls": cfg.max_hulls,
                "preprocess": preprocess, "preprocess_resolution": cfg.preprocess_resolution,
                "resolution": cfg.coacd_resolution, "mcts_iterations": cfg.mcts_iterations,
                "seed": cfg.coacd_seed, "coacd": getattr(coacd, "__version__", "?"),
                "version": CACHE_VERSION}
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:32]


def _save_hulls(path: Path, parts: list[tuple[np.ndarray, np.ndarray]], seconds: float) -> None:
    verts = [np.asarray(v, dtype=np.float64) for v, _ in parts]
    faces = [np.asarray(f, dtype=np.int64) for _, f in parts]
    save_npz(path, verts=np.concatenate(verts), faces=np.concatenate(faces),
             vert_counts=np.array([len(v) for v in verts]),
             face_counts=np.array([len(f) for f in faces]), seconds=np.float64(seconds))


def _load_hulls(path: Path) -> tuple[list[tuple[np.ndarray, np.ndarray]], float]:
    with np.load(path, allow_pickle=False) as z:
        vs = np.split(z["verts"], np.cumsum(z["vert_counts"])[:-1])
        fs = np.split(z["faces"], np.cumsum(z["face_counts"])[:-1])
        return list(zip(vs, fs)), float(z["seconds"])


def run_coacd(mesh: trimesh.Trimesh, cfg: ObjectAssetConfig, preprocess: str
              ) -> list[tuple[np.ndarray, np.ndarray]]:
    """CoACD on one mesh: a list of (vertices [N, 3], faces [M, 3]) convex pieces."""
    import coacd
    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64),
                   np.asarray(mesh.faces, dtype=np.int32)),
        threshold=cfg.coacd_threshold, max_convex_hull=cfg.max_hulls, preprocess_mode=preprocess,
        preprocess_resolution=cfg.preprocess_resolution, resolution=cfg.coacd_resolution,
        mcts_iterations=cfg.mcts_iterations, seed=cfg.coacd_seed)
    return [(np.asarray(v), np.asarray(f)) for v, f in parts]


def _as_hulls(parts, min_volume: float) -> tuple[list[trimesh.Trimesh], int]:
    """Convex trimeshes of CoACD's pieces (each re-hulled: CoACD's are convex up to round-off),
    dropping slivers under ``min_volume``."""
    hulls, dropped = [], 0
    for v, _ in parts:
        try:
            hull = trimesh.convex.convex_hull(v)
        except Exception:  # noqa: BLE001  qhull: flat piece
            dropped += 1
            continue
        if hull.volume < min_volume:
            dropped += 1
            continue
        hulls.append(hull)
    return hulls, dropped


def decompose(loaded: LoadedMesh, mesh_sha: str, cfg: ObjectAssetConfig,
              cache_dir: str | Path | None, where: str) -> Decomposition:
    """Convex pieces of a loaded mesh, by the rules of docs/objects.md: a broken mesh (more
    than ``max_open_edges`` of its edges open after repair) or a CoACD failure falls back to
    the convex hull of all its vertices, with a warning naming ``where``."""
    from pdc.assets.mesh import convex_hull
    if not loaded.watertight and loaded.open_edges > cfg.max_open_edges:
        reason = (f"broken mesh: {loaded.open_edges:.0%} of its edges are open after repair "
                  f"(> {cfg.max_open_edges:.0%})")
        log.warning("%s: %s; using its convex hull", where, reason)
        return Decomposition([convex_hull(loaded.points)], "convex_hull", fallback=reason,
                             warnings=[f"{where}: {reason}"])
    preprocess = preprocess_mode(cfg, loaded.watertight)
    key = cache_key(mesh_sha, cfg, preprocess)
    cache_file = Path(cache_dir) / f"{key}.npz" if cache_dir else None
    cache_hit, seconds = False, 0.0
    try:
        if cache_file is not None and cache_file.is_file():
            parts, seconds = _load_hulls(cache_file)
            cache_hit = True
        else:
            start = time.perf_counter()
            parts = run_coacd(loaded.mesh, cfg, preprocess)
            seconds = time.perf_counter() - start
        hulls, dropped = _as_hulls(parts, cfg.min_hull_volume)
        if not hulls:
            raise RuntimeError("CoACD returned no usable hull")
    except Exception as exc:  # noqa: BLE001  any CoACD failure falls back
        reason = f"CoACD failed ({type(exc).__name__}: {exc})"
        log.warning("%s: %s; using its convex hull", where, reason)
        return Decomposition([convex_hull(loaded.points)], "convex_hull", fallback=reason,
                             preprocess=preprocess, warnings=[f"{where}: {reason}"])
    if cache_file is not None and not cache_hit:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        _save_hulls(cache_file, parts, seconds)
    return Decomposition(hulls, "coacd", preprocess=preprocess, cache_hit=cache_hit,
                         seconds=0.0 if cache_hit else seconds, dropped_slivers=dropped)
