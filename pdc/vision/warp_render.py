"""Batched rendering with MuJoCo Warp's ray-casting batch renderer: ``WarpRenderPool``.

Same constructor and ``render`` contract as ``RenderPool`` (RGB uint8, depth in metres along
the view axis, segmentation as geom ids, top row first), so the perception code downstream
(``view.agent_view``) does not know which renderer ran. Every env is one world of a MuJoCo
Warp Data that holds only the rendered configuration: a call copies ``qpos`` and the mocap
poses in, runs kinematics, ``com_pos`` and ``camlight``, refits the scene BVH and casts one
ray per pixel for every camera of every env in one launch. Needs the ``warp`` extra
(``pip install -e .[warp]``); runs on a CUDA GPU, or on Warp's CPU device (one thread: slow,
for tests). docs/gpu_backend.md lists how its images differ from the OpenGL pool's.

As in ``RenderPool``: shadows, reflections, skybox, fog, haze and anti-aliasing are off; geom
colours and materials are read from the model at every render (``overlays.paint_geoms``).
Geom groups are fixed when the pool is made. Background depth is the far plane
(``vis.map.zfar * stat.extent``), as the OpenGL pool reads it.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from pdc.sim.warp import default_device, import_warp
from pdc.vision.overlays import target_mask
from pdc.vision.render import camera_ids, check_mocap


class WarpRenderPool:
    """Renders ``cameras`` of ``model`` for a batch of configurations; see the module doc.

    ``workers`` is accepted for the ``RenderPool`` signature and not used (one launch renders
    the whole batch); ``multisample`` must stay False (the ray caster takes one sample per
    pixel). ``quality`` and ``plane_grid`` (the GL tessellation of built-in meshes and planes)
    are accepted for the signature and not used: the ray caster intersects the exact shapes.
    ``device``: a Warp device name (None: the first CUDA GPU, else the CPU).
    """

    def __init__(self, model: mujoco.MjModel, cameras: Sequence[str], width: int, height: int,
                 depth: bool = False, segmentation: bool = False, workers: int = 1,
                 geomgroups: Sequence[int] = (0, 1, 2), multisample: bool = False,
                 quality: tuple[int, int] | None = None, plane_grid: float | None = None,
                 device: str | None = None):
        self._cam_ids = camera_ids(model, cameras, width, height, workers, geomgroups)
        if multisample:
            raise ValueError("WarpRenderPool takes one sample per pixel (multisample=False)")
        wp, mjw = import_warp()
        self._wp, self._mjw = wp, mjw
        self.device = wp.get_device(device or default_device(wp))
        self.model, self.cameras = model, tuple(cameras)
        self.width, self.height, self.depth, self.segmentation = width, height, depth, segmentation
        self.geomgroups = tuple(int(g) for g in geomgroups)
        self.far = np.float32(model.vis.map.zfar * model.stat.extent)
        data = mujoco.MjData(model)
        self._mpos0, self._mquat0 = data.mocap_pos.copy(), data.mocap_quat.copy()
        with wp.ScopedDevice(self.device):
            self._m = mjw.put_model(model)
        self._batches = {}  # N -> (Data, RenderContext): made on first use of each batch size

    def render(self, qpos: np.ndarray, mocap_pos: np.ndarray | None = None,
               mocap_quat: np.ndarray | None = None, targets=None,
               segmentation: bool | None = None) -> dict[str, np.ndarray]:
        """As ``RenderPool.render``: qpos [N, nq]; mocap_pos [N, nmocap, 3], mocap_quat
        [N, nmocap, 4] (w, x, y, z) or None for the model's defaults. Returns ``"rgb"`` uint8
        [N, C, H, W, 3], ``"depth"`` float32 [N, C, H, W] metres, ``"seg"`` int32
        [N, C, H, W] geom ids (-1 background or non-geom), as asked for at construction."""
        if self._m is None:
            raise RuntimeError("WarpRenderPool.render called after close()")
        wp, mjw, m, model = self._wp, self._mjw, self._m, self.model
        qpos = np.asarray(qpos, np.float64)
        if qpos.ndim != 2 or qpos.shape[1] != model.nq:
            raise ValueError(f"qpos must be [N, nq={model.nq}], got {qpos.shape}")
        n = qpos.shape[0]
        mpos = check_mocap(model, mocap_pos, n, 3, "mocap_pos")
        mquat = check_mocap(model, mocap_quat, n, 4, "mocap_quat")
        if mpos is None:
            mpos = np.broadcast_to(self._mpos0, (n, model.nmocap, 3))
        if mquat is None:
            mquat = np.broadcast_to(self._mquat0, (n, model.nmocap, 4))
        with wp.ScopedDevice(self.device):
            d, rc = self._batch(n)
            m.geom_rgba.assign(model.geom_rgba[None].astype(np.float32))
            m.geom_matid.assign(model.geom_matid[None].astype(np.int32))
            d.qpos.assign(qpos.astype(np.float32))
            if model.nmocap:
                d.mocap_pos.assign(np.ascontiguousarray(mpos, np.float32))
                d.mocap_quat.assign(np.ascontiguousarray(mquat, np.float32))
            mjw.kinematics(m, d)
            mjw.com_pos(m, d)
            mjw.camlight(m, d)
            mjw.refit_bvh(m, d, rc)
            mjw.render(m, d, rc)
            shape = (n, len(self.cameras), self.height, self.width)
            packed = rc.rgb_data.numpy().reshape(shape)
            out = {"rgb": np.stack([(packed >> s & 0xFF).astype(np.uint8) for s in (16, 8, 0)],
                                   axis=-1)}
            seg = rc.seg_data.numpy().reshape(*shape, 2)  # the hit ids: depth, seg, mask
            hit = seg[..., 0] >= 0
            if self.depth:
                depth = rc.depth_data.numpy().reshape(shape).astype(np.float32)
                out["depth"] = np.where(hit, depth, self.far)
            do_seg = self.segmentation if segmentation is None else bool(segmentation)
            if do_seg or targets is not None:
                geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
                ids = np.where(hit & geom, seg[..., 0], -1).astype(np.int32)
                if do_seg:
                    out["seg"] = ids
                if targets is not None:  # the ray caster's hit ids are the mask's source
                    out["mask"] = target_mask(ids, targets)
        return out

    def _batch(self, n: int):
        """(Data, RenderContext) for ``n`` envs, made once per batch size."""
        if n not in self._batches:
            mjw, model = self._mjw, self.model
            d = mjw.make_data(model, nworld=n, nconmax=0, njmax=0)
            rc = mjw.create_render_context(
                model, nworld=n, cam_res=(self.width, self.height), render_rgb=True,
                render_depth=self.depth, render_seg=True,  # seg: the hit mask for depth
                cam_active=list(self._cam_ids), enabled_geom_groups=list(self.geomgroups),
                use_shadows=False, render_skybox=False, samples_per_pixel=1)
            self._batches[n] = (d, rc)
        return self._batches[n]

    def close(self) -> None:
        """Free the device arrays; idempotent."""
        self._batches = {}
        self._m = None

    def __enter__(self) -> "WarpRenderPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
