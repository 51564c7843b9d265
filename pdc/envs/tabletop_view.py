"""What the tabletop agent sees: its head camera(s) rendered for every env with the perception
interface drawn in (target mask, goal arrow, hand squares). A visual policy's only task input."""

from __future__ import annotations

import numpy as np

from pdc.vision.factory import make_render_pool
from pdc.vision.overlays import pad_ids
from pdc.vision.view import MODALITIES, agent_view, default_size


# (numslices, numstacks) of the built-in meshes (capsules, cylinders, spheres) in the render
# context; the model's are 28 x 16 (docs/vision.md: 8 x 4 renders the tabletop 4-10 % faster
# and changes its images by 0.024/255 a pixel on average)
RENDER_QUALITY = (8, 4)
# the spacing in metres of the grid the floor plane is drawn as in the render context; the
# scene's 0.1 m made its 30 m floor 360,000 quads a view, most of the render's cost
# (docs/vision.md: 0.5 m renders the tabletop ~3x faster and changes its images by 0.003/255 a
# pixel on average, the kitchen's by 0.04/255: per-vertex lighting on coarser quads)
RENDER_PLANE_GRID = 0.5


def view_pool(env, modality: str, size: int | None = None, workers: int = 1):
    """The env's render pool for ``modality`` at ``size`` pixels (created once, then reused;
    a different modality or size replaces it)."""
    if modality not in MODALITIES:
        raise ValueError(f"unknown modality {modality!r}; choose one of {sorted(MODALITIES)}")
    size = int(size or default_size[modality])
    key = (modality, size)
    if env._pool is None or env._pool_key != key:
        if env._pool is not None:
            env._pool.close()
        env._pool = make_render_pool(env.render_backend, env.scene.model, MODALITIES[modality],
                                     size, size, device=env.render_device or None,
                                     depth=modality == "rgbd", segmentation=True,
                                     workers=workers, quality=RENDER_QUALITY,
                                     plane_grid=RENDER_PLANE_GRID)
        env._pool_key = key
    return env._pool


def render_agent_view(env, modality: str = "stereo", size: int | None = None,
                      ids: np.ndarray | None = None) -> np.ndarray:
    """uint8 images of envs ``ids`` (all when None): rgb [K, H, W, 3], rgbd [K, H, W, 4],
    stereo [K, 2, H, W, 3] (``pdc.vision.view.agent_view``)."""
    pool = view_pool(env, modality, size)
    ids = np.arange(env.num_envs) if ids is None else np.asarray(ids)
    qpos = env.sim.state().qpos[ids]
    mocap = env.goal[ids][:, None, :]
    geoms = pad_ids([env.scene.obj_geoms[o] for o in env.obj[ids]], len(ids))
    # the target mask from the target's depth drawn alone, not a segmentation pass
    out = pool.render(qpos, mocap_pos=mocap, targets=geoms, segmentation=False)
    cmd = env.commands(ids)
    return agent_view(out, geoms, cmd[:, 0], cmd[:, 1], modality)
