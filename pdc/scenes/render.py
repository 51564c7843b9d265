"""Small offscreen renders of a scene (README pictures, the render benchmark); shadows and
reflections off. Needs an OpenGL backend (``MUJOCO_GL=egl`` or ``osmesa``)."""

from __future__ import annotations

import time

import mujoco
import numpy as np


def overview_camera(model: mujoco.MjModel, azimuth: float = 135.0,
                    elevation: float = -40.0) -> mujoco.MjvCamera:
    """A free camera looking at the centre of the scene's furniture from above and in front."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ids = [g for g in range(model.ngeom) if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
    pts = data.geom_xpos[ids]
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (pts.min(0) + pts.max(0)) / 2
    cam.lookat[2] = 0.6
    cam.distance = 1.3 * float(np.linalg.norm(pts.max(0)[:2] - pts.min(0)[:2])) + 1.0
    cam.azimuth, cam.elevation = azimuth, elevation
    return cam


def render(model: mujoco.MjModel, width: int, height: int,
           cam: mujoco.MjvCamera | None = None) -> np.ndarray:
    """[height, width, 3] uint8 image of ``model`` at its zero configuration."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height, width) as r:
        r.update_scene(data, camera=cam or overview_camera(model))
        return r.render()


def frames_per_second(model: mujoco.MjModel, width: int, height: int,
                      cam: mujoco.MjvCamera, frames: int = 100) -> float:
    """Scene update + render + read-back rate (frames/s) after 5 warm-up frames."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, height, width) as r:
        for _ in range(5):
            r.update_scene(data, camera=cam)
            r.render()
        t = time.perf_counter()
        for _ in range(frames):
            r.update_scene(data, camera=cam)
            r.render()
        return frames / (time.perf_counter() - t)


def front_camera(model: mujoco.MjModel, spawns_w: np.ndarray) -> mujoco.MjvCamera:
    """The overview camera, turned to look at the furniture from the side of the spawn points."""
    cam = overview_camera(model)
    d = cam.lookat[:2] - spawns_w[:, :2].mean(0)
    cam.azimuth = float(np.degrees(np.arctan2(d[1], d[0]))) + 20.0
    return cam


def main() -> None:
    """``python -m pdc.scenes.render --kitchens data/processed/kitchens --out docs/img``: one
    small PNG per layout (``kitchen_<layout>.png``, the first scene of each)."""
    import argparse
    import os
    from pathlib import Path

    from PIL import Image

    from pdc.scenes.load import Scene, read_index
    os.environ.setdefault("MUJOCO_GL", "egl")
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("--kitchens", default="data/processed/kitchens")
    p.add_argument("--out", default="docs/img")
    p.add_argument("--size", type=int, nargs=2, default=(320, 240))
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seen = set()
    for entry in read_index(args.kitchens):
        if entry["layout"] in seen:
            continue
        seen.add(entry["layout"])
        scene = Scene.load(Path(args.kitchens) / entry["id"])
        model = scene.spec().compile()
        img = render(model, *args.size, cam=front_camera(model, scene.spawns_w))
        name = out / f"{entry['layout']}.png"
        Image.fromarray(img).save(name, optimize=True)
        print(name)


if __name__ == "__main__":
    main()
