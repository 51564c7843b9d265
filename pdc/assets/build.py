"""Building every object asset: mesh -> repair -> collision hulls -> MJCF + BPS code, in a pool.

Output (``out_dir``): one folder per object (``mjcf.py``), and ``objects.npz`` (names, BPS codes
and basis, masses, hull counts) and ``objects.json`` (every object's ``info.json``, fallbacks
and failures). Layout and keys: docs/artifacts.md.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import mujoco
import numpy as np
import trimesh

from pdc.assets.bps import bps_basis, bps_code
from pdc.assets.config import ObjectAssetConfig
from pdc.assets.decompose import Decomposition, decompose
from pdc.assets.mesh import LoadedMesh, MeshLoadError, convex_hull, file_hash, load_mesh
from pdc.assets.mesh import simplify_for_rendering
from pdc.assets.mjcf import INFO_NAME, write_object_xml
from pdc.data.npz import save_npz
from pdc.io import write_json

log = logging.getLogger(__name__)


class ObjectBuildError(RuntimeError):
    """An object with nothing usable: no vertices to take a convex hull of."""


def _mass_properties(loaded: LoadedMesh | None, hulls: list[trimesh.Trimesh], density: float
                     ) -> tuple[dict, str]:
    """Mass, centre of mass and inertia (about the centre, object frame) from the repaired
    mesh when it is a closed volume, else from the union of the hulls (overlaps count twice)."""
    if loaded is not None and loaded.watertight and loaded.mesh.volume > 0:
        mesh, source = loaded.mesh, "mesh"
    else:
        mesh, source = trimesh.util.concatenate(hulls), "hulls"
    mesh = mesh.copy()
    mesh.density = density
    props = {"volume": float(mesh.volume), "mass": float(mesh.mass),
             "com": np.asarray(mesh.center_mass, dtype=float),
             "inertia": np.asarray(mesh.moment_inertia, dtype=float)}
    return props, source


def _write_geometry(folder: Path, visual: trimesh.Trimesh, hulls: list[trimesh.Trimesh]
                    ) -> list[str]:
    (folder / "visual.obj").write_text(visual.export(file_type="obj", include_normals=False))
    names = []
    for i, hull in enumerate(hulls):
        names.append(f"hull_{i:03d}.obj")
        (folder / names[-1]).write_text(hull.export(file_type="obj", include_normals=False))
    return names


def build_object(name: str, mesh_path: str | Path, out_dir: str | Path,
                 cache_dir: str | Path | None, cfg: ObjectAssetConfig) -> dict:
    """Build one object into ``out_dir/name``; returns its info (as in ``info.json``) plus
    ``bps`` [bps_points] float32 and ``run`` (cache hit, seconds: kept out of the files, which
    depend on the inputs only). ``ObjectBuildError`` when nothing usable is in the file."""
    start = time.perf_counter()
    mesh_path = Path(mesh_path)
    where = f"{name} ({mesh_path})"
    folder = Path(out_dir) / name
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    if not mesh_path.is_file():
        raise ObjectBuildError(f"{where}: mesh file not found")
    sha = file_hash(mesh_path)
    loaded: LoadedMesh | None = None
    try:
        loaded = load_mesh(mesh_path)
        dec = decompose(loaded, sha, cfg, cache_dir, where)
        canonical = loaded.mesh
    except MeshLoadError as exc:
        try:
            hull = convex_hull(exc.points if exc.points is not None else np.zeros((0, 3)))
        except ValueError as hull_exc:
            raise ObjectBuildError(f"{where}: {exc}; no convex hull either ({hull_exc})") from exc
        reason = f"mesh failed to load ({exc})"
        log.warning("%s: %s; using the convex hull of its vertices", where, reason)
        dec = Decomposition([hull], "convex_hull", fallback=reason, warnings=[f"{where}: {reason}"])
        canonical = hull
    visual, simplified = simplify_for_rendering(canonical, cfg.render_max_faces)
    props, mass_from = _mass_properties(loaded, dec.hulls, cfg.density)
    hull_files = _write_geometry(folder, visual, dec.hulls)
    write_object_xml(folder, name, hull_files, props["mass"], props["com"], props["inertia"],
                     cfg.friction, cfg.condim)
    mujoco.MjModel.from_xml_path(str(folder / "object.xml"))  # it must compile
    hull_pts = np.concatenate([h.vertices for h in dec.hulls])
    info = {
        "name": name, "source": str(mesh_path), "sha256": sha,
        "vertices": int(len(canonical.vertices)), "faces": int(len(canonical.faces)),
        "watertight_input": bool(loaded.watertight_input) if loaded else False,
        "watertight": bool(loaded.watertight) if loaded else False,
        "open_edges": round(loaded.open_edges, 6) if loaded else 1.0,
        "repairs": loaded.repairs if loaded else [],
        "method": dec.method, "fallback": dec.fallback, "preprocess": dec.preprocess,
        "hulls": len(dec.hulls), "dropped_slivers": dec.dropped_slivers,
        "hull_files": hull_files, "visual_faces": int(len(visual.faces)),
        "visual_simplified": simplified,
        "mass_from": mass_from, "density": cfg.density, "volume": props["volume"],
        "mass": props["mass"], "com": props["com"].tolist(),
        "inertia": props["inertia"].tolist(),
        "bounds": canonical.bounds.tolist(), "extents": canonical.extents.tolist(),
        "bottom_z": float(hull_pts[:, 2].min()),
        "friction": list(cfg.friction), "condim": cfg.condim,
        "warnings": dec.warnings,
    }
    write_json(folder / INFO_NAME, info)
    basis = bps_basis(cfg.bps_points, cfg.bps_radius, cfg.bps_seed)
    code = bps_code(canonical, basis)
    run = {"cache_hit": dec.cache_hit, "coacd_seconds": round(dec.seconds, 3),
           "seconds": round(time.perf_counter() - start, 3)}
    return {**info, "bps": code, "run": run}


def _build_one(args) -> dict:
    """Pool entry point: never raises, so one bad object cannot stop the others."""
    name, path, out_dir, cache_dir, cfg = args
    try:
        return build_object(name, path, out_dir, cache_dir, cfg)
    except Exception as exc:  # noqa: BLE001  reported as a failed object
        shutil.rmtree(Path(out_dir) / name, ignore_errors=True)
        log.warning("object %s failed: %s", name, exc)
        return {"name": name, "source": str(path), "failed": f"{type(exc).__name__}: {exc}"}


def build_objects(meshes: dict[str, str | Path], out_dir: str | Path,
                  cache_dir: str | Path | None, cfg: ObjectAssetConfig) -> dict:
    """Build every object (name -> mesh path) into ``out_dir`` with ``cfg.workers`` processes
    (spawned: a script calling this needs the ``if __name__ == "__main__"`` guard);
    write ``objects.npz`` and ``objects.json``; return the summary: ``objects`` (info by name),
    ``fallbacks`` (name -> reason), ``failed`` (name -> reason), and, not written to the files,
    ``run`` (name -> cache hit and seconds) and ``seconds``."""
    start = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = [(name, Path(path), out_dir, cache_dir, cfg) for name, path in sorted(meshes.items())]
    if cfg.workers > 0 and len(jobs) > 1:
        # largest files first, so one big mesh does not start last and hold up the pool
        order = sorted(jobs, key=lambda j: -(j[1].stat().st_size if j[1].is_file() else 0))
        # spawn: a clean interpreter per worker (no forked MuJoCo or thread state)
        with ProcessPoolExecutor(min(cfg.workers, len(jobs)),
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            by_name = {r["name"]: r for r in pool.map(_build_one, order)}
        results = [by_name[j[0]] for j in jobs]
    else:
        results = [_build_one(job) for job in jobs]
    built = [r for r in results if "failed" not in r]
    failed = {r["name"]: r["failed"] for r in results if "failed" in r}
    fallbacks = {r["name"]: r["fallback"] for r in built if r["fallback"]}
    basis = bps_basis(cfg.bps_points, cfg.bps_radius, cfg.bps_seed)
    save_npz(out_dir / "objects.npz",
             names=np.array([r["name"] for r in built], dtype=str),
             bps=np.stack([r["bps"] for r in built]) if built
             else np.zeros((0, cfg.bps_points), np.float32),
             bps_basis=basis.astype(np.float32),
             mass=np.array([r["mass"] for r in built], dtype=np.float64),
             hulls=np.array([r["hulls"] for r in built], dtype=np.int64),
             bottom_z=np.array([r["bottom_z"] for r in built], dtype=np.float64),
             extents=np.array([r["extents"] for r in built], dtype=np.float64).reshape(-1, 3))
    summary = {
        "objects": {r["name"]: {k: v for k, v in r.items() if k not in ("bps", "run")}
                    for r in built},
        "fallbacks": fallbacks, "failed": failed,
    }
    write_json(out_dir / "objects.json", summary)
    summary["run"] = {r["name"]: r["run"] for r in built}
    summary["seconds"] = round(time.perf_counter() - start, 3)
    for name, reason in sorted(fallbacks.items()):
        log.warning("object %s: convex hull fallback (%s)", name, reason)
    return summary


def load_bps(out_dir: str | Path) -> dict[str, np.ndarray]:
    """BPS codes by object name from ``objects.npz`` (plain arrays, no pickles)."""
    with np.load(Path(out_dir) / "objects.npz", allow_pickle=False) as z:
        return {str(n): z["bps"][i] for i, n in enumerate(z["names"])}


def read_summary(out_dir: str | Path) -> dict:
    return json.loads((Path(out_dir) / "objects.json").read_text())
