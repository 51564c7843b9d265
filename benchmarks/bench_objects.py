"""CoACD cost per object: seconds and hulls with the chosen settings (params.yaml
``extract_pregrasps.objects``), against baselines measured in the same run: CoACD with its
manifold preprocessing on (what the settings turn off for watertight meshes) and the plain
convex hull (the fallback). The last line is JSON.

Meshes: the mini set's primitives (pdc/data/mini/objects.py) and a mug (a hollow cylinder with
a handle, from trimesh's booleans), all watertight, so the chosen settings run without
preprocessing. Runs in this process, one object at a time (no pool, no cache).

    python benchmarks/bench_objects.py [--params params.yaml] [--no-baseline] [--objects a,b]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import trimesh

from pdc.assets.decompose import run_coacd
from pdc.assets.mesh import convex_hull
from pdc.config import from_dict, load_params
from pdc.data.mini.objects import OBJECTS, object_mesh
from pdc.data.pregrasp_build import ExtractPregraspsConfig


def mug() -> trimesh.Trimesh:
    """A 10 cm mug: a cup (4 cm radius, 6 mm walls) and a ring handle; closed and concave."""
    outer = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48)
    inner = trimesh.creation.cylinder(radius=0.034, height=0.1, sections=48)
    inner.apply_translation([0.0, 0.0, 0.008])
    handle = trimesh.creation.torus(major_radius=0.025, minor_radius=0.006, major_sections=32,
                                    minor_sections=12)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.045, 0.0, 0.0])
    return outer.difference(inner).union(handle)


def meshes() -> dict[str, trimesh.Trimesh]:
    out = {name: object_mesh(prim) for name, prim in OBJECTS.items()}
    out["mug"] = mug()
    return out


def timed(fn):
    start = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--no-baseline", action="store_true",
                        help="skip CoACD with preprocessing on (the slow baseline)")
    parser.add_argument("--objects", default="", help="comma-separated subset")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    cfg = from_dict(ExtractPregraspsConfig,
                    load_params(args.params)["extract_pregrasps"]).objects
    todo = meshes()
    if args.objects:
        todo = {k: v for k, v in todo.items() if k in args.objects.split(",")}
    rows = {}
    for name, mesh in todo.items():
        assert mesh.is_watertight, name
        parts, seconds = timed(lambda: run_coacd(mesh, cfg, "off"))
        row = {"faces": int(len(mesh.faces)), "hulls": len(parts), "coacd_s": round(seconds, 3)}
        _, row["convex_hull_s"] = timed(lambda: convex_hull(mesh.vertices))
        row["convex_hull_s"] = round(row["convex_hull_s"], 4)
        if not args.no_baseline:
            parts_on, seconds_on = timed(lambda: run_coacd(mesh, cfg, "on"))
            row.update(preprocess_on_s=round(seconds_on, 3), preprocess_on_hulls=len(parts_on))
        rows[name] = row
        print(f"{name:15s} {row}", flush=True)
    mean = float(np.mean([r["coacd_s"] for r in rows.values()]))
    result = {"benchmark": "objects", "objects": len(rows),
              "settings": {"threshold": cfg.coacd_threshold, "max_hulls": cfg.max_hulls,
                           "preprocess": "off (watertight)",
                           "resolution": cfg.coacd_resolution,
                           "mcts_iterations": cfg.mcts_iterations},
              "coacd_s_per_object": round(mean, 3),
              "coacd_s_max": max(r["coacd_s"] for r in rows.values()),
              "hulls_per_object": {k: r["hulls"] for k, r in rows.items()},
              "convex_hull_s_per_object": round(float(np.mean(
                  [r["convex_hull_s"] for r in rows.values()])), 4),
              "per_object": rows}
    if not args.no_baseline:
        base = float(np.mean([r["preprocess_on_s"] for r in rows.values()]))
        result.update(preprocess_on_s_per_object=round(base, 3),
                      speedup_vs_preprocess_on=round(base / max(mean, 1e-9), 2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
