"""RenderPool frames/s on the humanoid (53 geoms with its floor) plus ``--boxes`` small boxes in
view (default 50: a ~100-geom scene): 1 vs 2 worker threads, mono and stereo head cameras,
16 envs, 80x80 and 128x128 (a frame = one camera image of one env).

    MUJOCO_GL=egl python benchmarks/bench_render_pool.py [--envs 16] [--calls 10] [--boxes 50]

The last line is JSON: {"<cams>_<size>_w<workers>[_seg]": frames_per_second, ...}.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

import mujoco  # noqa: E402

from pdc.humanoid.builder import HumanoidConfig, build_spec  # noqa: E402
from pdc.vision.render import RenderPool  # noqa: E402


def scene(boxes: int) -> mujoco.MjModel:
    """The humanoid with ``boxes`` 4 cm boxes on a grid 0.5-1.5 m in front of its head."""
    spec = build_spec(HumanoidConfig())
    for k in range(boxes):
        x, y, z = 0.5 + 0.1 * (k % 10), 0.1 * (k // 10 % 5) - 0.2, 1.0 + 0.1 * (k // 50)
        spec.worldbody.add_geom(name=f"box{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                size=[0.02] * 3, pos=[x, y, z], rgba=[0.2, 0.6, 0.9, 1])
    return spec.compile()


def fps(model, cams, size, workers, envs, calls, seg=False) -> float:
    """Camera images per second of ``RenderPool.render`` after two warm-up calls."""
    rng = np.random.default_rng(0)
    qpos = np.tile(model.qpos0, (envs, 1))
    qpos[:, 7:] += rng.normal(0, 0.1, (envs, model.nq - 7))
    with RenderPool(model, cams, size, size, depth=seg, segmentation=seg, workers=workers) as p:
        for _ in range(2):
            p.render(qpos)
        t = time.perf_counter()
        for _ in range(calls):
            p.render(qpos)
        return calls * envs * len(cams) / (time.perf_counter() - t)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--calls", type=int, default=10)
    p.add_argument("--boxes", type=int, default=50)
    args = p.parse_args()
    model = scene(args.boxes)
    out = {"ngeom": int(model.ngeom), "cpus": os.cpu_count()}
    for cams, tag in ((("head_cam",), "mono"), (("head_cam_left", "head_cam_right"), "stereo")):
        for size in (80, 128):
            for workers in (1, 2):
                key = f"{tag}_{size}_w{workers}"
                out[key] = round(fps(model, cams, size, workers, args.envs, args.calls), 1)
                print(key, out[key], flush=True)
    for workers in (1, 2):
        key = f"mono_80_w{workers}_depth_seg"
        out[key] = round(fps(model, ("head_cam",), 80, workers, args.envs, args.calls, True), 1)
        print(key, out[key], flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
