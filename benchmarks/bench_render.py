"""Render speed of one kitchen as imported (one geom per URDF visual) against merged (one mesh
per body and colour), same scene, camera and size.

    MUJOCO_GL=egl python benchmarks/bench_render.py [--layout kitchen_galley] [--seed 0]
        [--size 80] [--frames 200]

The last line is JSON: {"imported_fps", "merged_fps", "ratio", ...}.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from pdc.scenes import generate  # noqa: E402
from pdc.scenes.mjcf import build_scene_spec  # noqa: E402
from pdc.scenes.render import frames_per_second, overview_camera  # noqa: E402
from pdc.scenes.urdf import read_urdf  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--layout", default="kitchen_galley")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size", type=int, default=80)
    p.add_argument("--frames", type=int, default=200)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scene, _ = generate.make_kitchen(args.layout, args.seed)
        urdf = read_urdf(generate.export(scene, tmp, usd=False)["urdf"])
        models = {}
        for name, merge in (("imported", False), ("merged", True)):
            spec, _ = build_scene_spec(urdf, tmp / name, merge=merge)
            models[name] = spec.compile()
        cam = overview_camera(models["merged"])
        fps = {}
        for name, model in models.items():
            fps[name] = frames_per_second(model, args.size, args.size, cam, args.frames)
            nvis = sum(int(model.geom_group[g]) in (0, 1, 2) for g in range(model.ngeom))
            print(f"{name}: {nvis} rendered geoms, {fps[name]:.1f} frames/s at "
                  f"{args.size}x{args.size}")
    print(json.dumps({"layout": args.layout, "seed": args.seed, "size": args.size,
                      "imported_fps": round(fps["imported"], 1),
                      "merged_fps": round(fps["merged"], 1),
                      "ratio": round(fps["merged"] / fps["imported"], 2)}))


if __name__ == "__main__":
    main()
