"""The ``synth_kitchens`` stage: kitchens of every layout, in a process pool, each written to a
temporary folder and renamed into place; the index lists only finished scenes."""

from __future__ import annotations

import logging
import multiprocessing as mp
import shutil
import time
from dataclasses import asdict
from pathlib import Path

import mujoco
import numpy as np

from pdc.io import write_json
from pdc.scenes import generate, sampling
from pdc.scenes.config import SynthKitchensConfig
from pdc.scenes.mjcf import HANDLE_GROUP, Joints, build_scene_spec
from pdc.scenes.urdf import read_urdf

log = logging.getLogger(__name__)
SCENE_XML = "scene.xml"
SCENE_JSON = "scene.json"


def save_spec(spec: mujoco.MjSpec, folder: Path) -> Path:
    """Write ``spec`` as ``folder/scene.xml`` with its meshes under ``folder/assets``."""
    abs_dir = spec.meshdir
    spec.compile()
    xml = spec.to_xml().replace(f'meshdir="{abs_dir}', 'meshdir="assets')
    path = folder / SCENE_XML
    path.write_text(xml)
    return path


def build_scene(layout: str, seed: int, folder: Path, cfg: SynthKitchensConfig) -> dict:
    """One kitchen into ``folder`` (which must not exist): URDF and USD exports, ``scene.xml``
    + ``assets/`` (merged visuals), ``scene.json`` (spawns, placements, drawers, doors)."""
    t0 = time.time()
    folder.mkdir(parents=True)
    scene, pal = generate.make_kitchen(layout, seed)
    supports = generate.countertop_supports(scene)
    paths = generate.export(scene, folder, usd=cfg.export_usd)
    urdf = read_urdf(paths["urdf"])
    joints = Joints(cfg.door_damping, cfg.door_friction, cfg.drawer_damping,
                    cfg.drawer_friction, cfg.density)
    spec, parts = build_scene_spec(urdf, folder / "assets", joints=joints,
                                   floor_rgba=tuple(pal["floor"]))
    xml = save_spec(spec, folder)
    model = mujoco.MjModel.from_xml_path(str(xml))
    rng = np.random.default_rng([seed, 11])
    spawns = sampling.sample_spawns(model, rng, cfg.num_spawns, cfg.humanoid_radius,
                                    cfg.humanoid_height, supports, cfg.humanoid_arm_span)
    placements, support_geoms = sampling.sample_placements(
        model, rng, supports, cfg.num_placements, cfg.object_radius, cfg.object_height,
        cfg.reach)
    excluded = parts.pop("_excluded_at_rest")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    drawers, doors = [], []
    for name, p in parts.items():
        if not p["handles"]:
            continue
        gid = model.geom(p["handles"][0]).id
        entry = {"body": name, "joint": p["joint"], "axis_w": p["axis_w"],
                 "range": p["range"], "handle_geoms": p["handles"],
                 "handle_pos_w": data.geom_xpos[gid].tolist()}
        (drawers if p["kind"] == "slide" else doors).append(entry)
    info = {"layout": layout, "seed": seed, "spawns": spawns.tolist(),
            "spawns_note": "x, y (m, world) and yaw (rad) facing the nearest countertop",
            "placements": placements.tolist(), "placement_support_geoms": support_geoms,
            "supports": supports, "drawers": drawers, "doors": doors,
            "handle_group": HANDLE_GROUP, "excluded_rest_contacts": excluded,
            "palette": {k: v.tolist() for k, v in pal.items()},
            "ngeom": int(model.ngeom), "nbody": int(model.nbody),
            "seconds": round(time.time() - t0, 2)}
    write_json(folder / SCENE_JSON, info)
    return info


def _job(args) -> dict:
    layout, config, base_seed, out, cfg = args
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    sid = f"{layout}_{config:03d}"
    failures = []
    for attempt in range(cfg.max_attempts):
        seed = base_seed + attempt
        tmp = out / f".tmp_{sid}"
        shutil.rmtree(tmp, ignore_errors=True)
        try:
            info = build_scene(layout, seed, tmp, cfg)
        except Exception as exc:  # a failing configuration: log, retry with the next seed
            log.warning("%s seed %d failed: %s: %s", sid, seed, type(exc).__name__, exc)
            failures.append({"seed": seed, "error": f"{type(exc).__name__}: {exc}"})
            shutil.rmtree(tmp, ignore_errors=True)
            continue
        final = out / sid
        shutil.rmtree(final, ignore_errors=True)
        tmp.rename(final)
        return {"id": sid, "layout": layout, "seed": seed, "failures": failures,
                "seconds": info["seconds"], "placements": len(info["placements"]),
                "drawers": len(info["drawers"]), "doors": len(info["doors"])}
    return {"id": sid, "layout": layout, "seed": None, "failures": failures}


def synth_kitchens(cfg: SynthKitchensConfig, out: Path) -> dict:
    """Every scene of ``cfg`` into ``out`` (``index.json``, ``stats.json``, one folder per
    scene, ``tabletop/``); returns the stats."""
    from pdc.scenes.tabletop import build_tabletop
    t0 = time.time()
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(layout, c, cfg.seed + 10000 * li + 100 * c, out, cfg)
            for li, layout in enumerate(cfg.layouts) for c in range(cfg.scenes_per_layout)]
    if cfg.workers > 0:
        with mp.get_context("spawn").Pool(min(cfg.workers, len(jobs))) as pool:
            results = pool.map(_job, jobs, chunksize=1)
    else:
        results = [_job(j) for j in jobs]
    done = [r for r in results if r["seed"] is not None]
    rng = np.random.default_rng(cfg.split_seed)
    n_test = int(round(cfg.test_fraction * len(done)))
    test = set(rng.choice(len(done), size=n_test, replace=False).tolist()) if n_test else set()
    index = {"scenes": [{"id": r["id"], "layout": r["layout"], "seed": r["seed"],
                         "split": "test" if i in test else "train"}
                        for i, r in enumerate(done)],
             "tabletop": "tabletop"}
    build_tabletop(cfg.tabletop, out / "tabletop", cfg)
    write_json(out / "index.json", index)
    secs = [r["seconds"] for r in done]
    stats = {"scenes": len(done), "failed_configurations": [r for r in results if r["seed"] is None],
             "retries": [{"id": r["id"], **f} for r in results for f in r["failures"]],
             "per_layout": {lay: sum(r["layout"] == lay for r in done) for lay in cfg.layouts},
             "train": sum(s["split"] == "train" for s in index["scenes"]),
             "test": sum(s["split"] == "test" for s in index["scenes"]),
             "seconds_per_scene": round(float(np.mean(secs)), 2) if secs else None,
             "seconds_total": round(time.time() - t0, 2),
             "placements_found": sum(r["placements"] for r in done),
             "drawers": sum(r["drawers"] for r in done), "doors": sum(r["doors"] for r in done),
             "config": asdict(cfg)}
    write_json(out / "stats.json", stats)
    return stats
