"""Batched offscreen rendering of a model's fixed cameras: ``RenderPool``.

One pool owns ``workers`` dedicated threads; each thread creates, once, its own OpenGL context
(EGL contexts are current per thread, so a context is created and used in the same thread), an
``MjrContext``, an ``MjvScene`` and an ``MjData``. A call copies each env's ``qpos`` (and mocap
pose) into that ``MjData``, runs ``mj_kinematics`` + ``mj_comPos`` + ``mj_camlight``, builds the
scene once per env (``mjv_updateScene`` for the first camera, ``mjv_updateCamera`` for the
others), renders and reads colour and depth in one ``mjr_readPixels``; segmentation is a second
render of the same scene with ``mjRND_SEGMENT`` and ``mjRND_IDCOLOR`` on. Shadows, reflections,
skybox, fog, haze and post-processing are off. Needs ``MUJOCO_GL=egl`` (or ``osmesa``).
"""

from __future__ import annotations

import ctypes
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import mujoco
import numpy as np

from pdc.vision.overlays import pad_ids

_OFF_FLAGS = ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX", "mjRND_FOG", "mjRND_HAZE",
              "mjRND_POST_PROCESSING")


def depth_from_buffer(buf: np.ndarray, model: mujoco.MjModel) -> np.ndarray:
    """Depth buffer values [...] (reversed z, ``mjDEPTH_ZEROFAR``: 1 at the near plane, 0 at the
    far one) -> float32 [...] metres along the camera's view axis, for a perspective camera;
    near/far are ``model.vis.map.znear/zfar * model.stat.extent`` (as ``mujoco.Renderer``)."""
    near = np.float32(model.vis.map.znear * model.stat.extent)
    far = np.float32(model.vis.map.zfar * model.stat.extent)
    c = -(far + near) / (far - near)
    d = -(np.float32(2) * far * near) / (far - near)
    c, d = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
    return (d / (buf.astype(np.float64) + c)).astype(np.float32)


def camera_ids(model: mujoco.MjModel, cameras: Sequence[str], width: int, height: int,
               workers: int, geomgroups: Sequence[int]) -> list[int]:
    """The ids of ``cameras`` in ``model``, after checking a render pool's arguments (shared
    by every render backend)."""
    if isinstance(cameras, str):
        raise TypeError(f"cameras must be a sequence of names, got the string {cameras!r}")
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    unknown = [c for c in cameras if c not in names]
    if unknown or not cameras:
        raise ValueError(f"unknown camera(s) {unknown or list(cameras)}; the model has {names}")
    if width < 1 or height < 1 or workers < 1:
        raise ValueError(f"need width, height, workers >= 1; got {width}, {height}, {workers}")
    bad = [g for g in geomgroups if not 0 <= g < 6]
    if bad:
        raise ValueError(f"geom groups must lie in 0..5, got {bad}")
    return [names.index(c) for c in cameras]


def check_mocap(model: mujoco.MjModel, arr, n: int, k: int, name: str) -> np.ndarray | None:
    """``arr`` as float64 [n, nmocap, k], or None when None."""
    if arr is None:
        return None
    arr = np.asarray(arr, np.float64)
    want = (n, model.nmocap, k)
    if arr.shape != want:
        raise ValueError(f"{name} must be [N, nmocap, {k}] = {want}, got {arr.shape}")
    return arr


_SIZE_OFFSET = 40  # bytes before mjvGeom.size: ten ints (type ... segid), mjvisualize.h
_OBJTYPE, _OBJID, _SEGID = 8, 12, 36  # byte offsets of mjvGeom.objtype, objid, segid
MAX_BUFFER = 1536  # side in pixels of the tiled offscreen buffer (at least one image)
MASK_REL = 1e-3  # a target pixel: its depth drawn alone within this fraction of the scene's


def geom_rows(scn: mujoco.MjvScene) -> np.ndarray:
    """uint8 [maxgeom, sizeof(mjvGeom)] view of ``scn.geoms``' memory (rows are copied to
    draw a subset of a scene's geoms); checked against the field accessors once."""
    if scn.maxgeom < 2:
        raise ValueError("geom_rows needs a scene with maxgeom >= 2")
    a0 = scn.geoms[0].size.__array_interface__["data"][0]
    stride = scn.geoms[1].size.__array_interface__["data"][0] - a0
    buf = (ctypes.c_ubyte * (stride * scn.maxgeom)).from_address(a0 - _SIZE_OFFSET)
    rows = np.ctypeslib.as_array(buf).reshape(scn.maxgeom, stride)
    g = scn.geoms[1]
    saved = g.objtype, g.objid
    g.objtype, g.objid = 7, 123457
    ok = (rows[1, _OBJTYPE:_OBJTYPE + 4].view(np.int32)[0] == 7
          and rows[1, _OBJID:_OBJID + 4].view(np.int32)[0] == 123457)
    g.objtype, g.objid = saved
    if not ok:
        raise RuntimeError("unexpected mjvGeom layout (mujoco version?)")
    return rows


class _Worker:
    """GL context + MjrContext + MjvScenes + MjData, living in (and only used from) one thread.

    Tiled: the offscreen buffer holds ``cols`` x ``rows`` images; every view of a chunk of envs
    (colour, segmentation and target passes) is drawn into its own tile with
    ``mjr_render(MjrRect(tile), ...)`` and the chunk is read back with one ``mjr_readPixels``.
    """

    def __init__(self, model, cam_ids, width, height, option, depth, seg, cols, rows):
        os.environ.setdefault("MUJOCO_GL", "egl")  # headless; only if no backend chosen yet
        # llvmpipe: rasterise in the calling thread (read when the first GL context of the
        # process is made; docs/vision.md: its helper threads cost more than they give here)
        os.environ.setdefault("LP_NUM_THREADS", "0")
        from mujoco.gl_context import GLContext
        self.model, self.cam_ids, self.depth, self.seg = model, cam_ids, depth, seg
        self.option, self.w, self.h, self.cols, self.rows = option, width, height, cols, rows
        self.gl = GLContext(cols * width, rows * height)
        self.gl.make_current()
        self.con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.con)
        self.con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self.scn = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))
        self.tscn = mujoco.MjvScene(model, maxgeom=max(2, model.ngeom))  # the targets alone
        for scn in (self.scn, self.tscn):
            for name in _OFF_FLAGS:
                scn.flags[getattr(mujoco.mjtRndFlag, name)] = 0
        self.rows_s, self.rows_t = geom_rows(self.scn), geom_rows(self.tscn)
        self.data = mujoco.MjData(model)
        self.mpos0, self.mquat0 = self.data.mocap_pos.copy(), self.data.mocap_quat.copy()
        self.cams = []
        for cid in cam_ids:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = cid
            self.cams.append(cam)
        self.pert = mujoco.MjvPerturb()

    def _rect(self, k: int) -> mujoco.MjrRect:
        return mujoco.MjrRect((k % self.cols) * self.w, (k // self.cols) * self.h, self.w, self.h)

    def run(self, lo, hi, qpos, mpos, mquat, rgb, zbuf, seg, targets, mask):
        """Render envs ``lo:hi`` into the (bottom-up) output slices: ``seg`` (None: no
        segmentation pass), ``targets`` int [N, K] (-1 padded) and ``mask`` (None: none)."""
        ncam = len(self.cams)
        passes = 1 + (seg is not None) + (mask is not None)
        per_chunk = max(1, self.cols * self.rows // (passes * ncam))
        # env i always uses the tiles of slot i % per_chunk, whatever the split into workers:
        # depth values differ in their last bits between tile positions (colours do not)
        a = lo
        while a < hi:
            b = min(hi, (a // per_chunk + 1) * per_chunk)
            self._chunk(a, b, a % per_chunk, passes, qpos, mpos, mquat, rgb, zbuf, seg,
                        targets, mask)
            a = b

    def _chunk(self, lo, hi, slot, passes, qpos, mpos, mquat, rgb, zbuf, seg, targets, mask):
        m, d, scn, con = self.model, self.data, self.scn, self.con
        ncam, n = len(self.cams), hi - lo
        luts, found = [], np.zeros(n, bool)
        for j, i in enumerate(range(lo, hi)):
            d.qpos[:] = qpos[i]
            d.mocap_pos[:] = self.mpos0 if mpos is None else mpos[i]
            d.mocap_quat[:] = self.mquat0 if mquat is None else mquat[i]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_camlight(m, d)
            base = (slot + j) * passes * ncam
            for c, cam in enumerate(self.cams):
                if c == 0:
                    mujoco.mjv_updateScene(m, d, self.option, self.pert, cam,
                                           mujoco.mjtCatBit.mjCAT_ALL.value, scn)
                else:
                    mujoco.mjv_updateCamera(m, d, cam, scn)
                mujoco.mjr_render(self._rect(base + c), scn, con)
            p = 1
            if seg is not None:
                scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
                scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
                try:
                    for c, cam in enumerate(self.cams):
                        mujoco.mjv_updateCamera(m, d, cam, scn)
                        mujoco.mjr_render(self._rect(base + p * ncam + c), scn, con)
                finally:
                    scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
                    scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
                luts.append(self._lut())
                p += 1
            if mask is not None:
                found[j] = self._targets_alone(targets[i], base + p * ncam)
        used = -(-(slot + n) * passes * ncam // self.cols)  # rows of tiles drawn
        full_w, full_h = self.cols * self.w, used * self.h
        cbuf = np.empty((full_h, full_w, 3), np.uint8)
        need_z = self.depth or mask is not None
        zb = np.empty((full_h, full_w), np.float32) if need_z else None
        mujoco.mjr_readPixels(cbuf, zb, mujoco.MjrRect(0, 0, full_w, full_h), con)
        tiles = self._tiles(cbuf, slot, n, passes)  # [n, passes, C, H, W, 3]
        rgb[lo:hi] = tiles[:, 0]
        zt = self._tiles(zb, slot, n, passes) if need_z else None
        if self.depth:
            zbuf[lo:hi] = zt[:, 0]
        p = 1
        if seg is not None:
            b = tiles[:, p].astype(np.int32)
            segid = b[..., 0] + b[..., 1] * 256 + b[..., 2] * 65536  # 0: background
            for j, lut in enumerate(luts):
                seg[lo + j] = lut[np.clip(segid[j], 0, len(lut) - 1)]
            p += 1
        if mask is not None:
            alone, full = zt[:, p], zt[:, 0]
            hit = (alone > 0) & (np.abs(alone - full) <= MASK_REL * alone) & found[:, None, None, None]
            mask[lo:hi] = hit

    def _tiles(self, buf, slot, n, passes):
        """[rows * H, cols * W, ...] read-back buffer -> [n, passes, C, H, W, ...] images of
        the envs in slots ``slot``, ..., ``slot + n - 1``."""
        h, w, cols = self.h, self.w, self.cols
        extra = buf.shape[2:]
        t = buf.reshape(-1, h, cols, w, *extra).swapaxes(1, 2).reshape(-1, h, w, *extra)
        k = passes * len(self.cams)
        return t[slot * k:(slot + n) * k].reshape(n, passes, len(self.cams), h, w, *extra)

    def _lut(self) -> np.ndarray:
        """segid + 1 -> geom id (-1: background or not a geom) of the current scene."""
        scn = self.scn
        ng = scn.ngeom
        r = self.rows_s[:ng]
        objtype = r[:, _OBJTYPE:_OBJTYPE + 4].copy().view(np.int32)[:, 0]
        objid = r[:, _OBJID:_OBJID + 4].copy().view(np.int32)[:, 0]
        segid = r[:, _SEGID:_SEGID + 4].copy().view(np.int32)[:, 0]
        lut = np.full(max(ng, segid.max(initial=-1) + 1) + 1, -1, np.int32)
        keep = (objtype == int(mujoco.mjtObj.mjOBJ_GEOM)) & (segid >= 0)
        lut[segid[keep] + 1] = objid[keep]
        return lut

    def _targets_alone(self, ids, first: int) -> bool:
        """Draw only the scene's geoms whose ids are in ``ids`` (the current env's scene, all
        cameras) into tiles ``first``...; False (nothing drawn) when none is in the scene."""
        scn, tscn = self.scn, self.tscn
        ids = ids[ids >= 0]
        if not ids.size:
            return False
        r = self.rows_s[:scn.ngeom]
        objtype = r[:, _OBJTYPE:_OBJTYPE + 4].copy().view(np.int32)[:, 0]
        objid = r[:, _OBJID:_OBJID + 4].copy().view(np.int32)[:, 0]
        sel = np.flatnonzero((objtype == int(mujoco.mjtObj.mjOBJ_GEOM)) & np.isin(objid, ids))
        if not sel.size:
            return False
        self.rows_t[:sel.size] = r[sel]
        tscn.ngeom = sel.size
        tscn.nlight = 0
        m, d = self.model, self.data
        for c, cam in enumerate(self.cams):
            mujoco.mjv_updateCamera(m, d, cam, tscn)
            mujoco.mjr_render(self._rect(first + c), tscn, self.con)
        return True

    def close(self):
        self.gl.make_current()
        self.con.free()
        self.gl.free()


class RenderPool:
    """Renders ``cameras`` of ``model`` for a batch of configurations; see the module doc.

    ``geomgroups``: the geom groups drawn (3 holds collision geoms, hidden by default).
    ``multisample``: keep the model's MSAA (``vis.quality.offsamples``); off by default, which
    halves the cost on llvmpipe and keeps segmentation ids exact at edges (MSAA averages id
    colours). The offscreen buffer is made at least ``width`` x ``height``; the model itself is
    left as it was (geom colours and groups are read from it at every render).
    ``quality``: (numslices, numstacks) of the built-in meshes in the render context (None: the
    model's). ``plane_grid``: the spacing in metres of the grid plane geoms are drawn as (their
    third size, read once when the context is made; None: the model's). A 30 m floor at the
    model's 0.1 m is 360,000 quads in every view, most of the render's cost on llvmpipe
    (docs/vision.md).
    """

    def __init__(self, model: mujoco.MjModel, cameras: Sequence[str], width: int, height: int,
                 depth: bool = False, segmentation: bool = False, workers: int = 1,
                 geomgroups: Sequence[int] = (0, 1, 2), multisample: bool = False,
                 quality: tuple[int, int] | None = None, plane_grid: float | None = None):
        cam_ids = camera_ids(model, cameras, width, height, workers, geomgroups)
        if plane_grid is not None and not plane_grid > 0:
            raise ValueError(f"plane_grid must be a spacing > 0 in metres, got {plane_grid}")
        self.model, self.cameras = model, tuple(cameras)
        self.width, self.height, self.depth, self.segmentation = width, height, depth, segmentation
        self.quality = quality
        option = mujoco.MjvOption()
        option.geomgroup[:] = [int(g in geomgroups) for g in range(6)]
        cols, rows = max(1, MAX_BUFFER // width), max(1, MAX_BUFFER // height)
        self._threads = [ThreadPoolExecutor(1, thread_name_prefix=f"render{k}")
                         for k in range(workers)]
        self._workers = []
        # the MjrContext reads the offscreen size, the samples, the built-in meshes'
        # tessellation and the planes' grids once, at creation: set them for the pool, then
        # restore the caller's model
        vis = model.vis
        saved = (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples,
                 vis.quality.numslices, vis.quality.numstacks)
        planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
        saved_grid = model.geom_size[planes, 2].copy()
        vis.global_.offwidth = max(saved[0], cols * width)
        vis.global_.offheight = max(saved[1], rows * height)
        vis.quality.offsamples = saved[2] if multisample else 0
        if quality is not None:
            vis.quality.numslices, vis.quality.numstacks = (int(q) for q in quality)
        if plane_grid is not None:
            model.geom_size[planes, 2] = plane_grid
        try:
            for ex in self._threads:
                self._workers.append(ex.submit(_Worker, model, cam_ids, width, height, option,
                                               depth, segmentation, cols, rows).result())
        except Exception:
            self.close()
            raise
        finally:
            (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples,
             vis.quality.numslices, vis.quality.numstacks) = saved
            model.geom_size[planes, 2] = saved_grid

    def render(self, qpos: np.ndarray, mocap_pos: np.ndarray | None = None,
               mocap_quat: np.ndarray | None = None, targets=None,
               segmentation: bool | None = None) -> dict[str, np.ndarray]:
        """qpos [N, nq] (N may change between calls); mocap_pos [N, nmocap, 3] and mocap_quat
        [N, nmocap, 4] (w, x, y, z) world frame, or None to keep the model's defaults;
        targets: per-env geom ids (``overlays.pad_ids``) whose visible pixels make ``"mask"``;
        segmentation: this call's segmentation pass (None: the pool's ``segmentation``).

        Returns ``{"rgb": uint8 [N, C, H, W, 3]}``, plus ``"depth"``: float32 [N, C, H, W]
        metres along the view axis when ``depth``, plus ``"seg"``: int32 [N, C, H, W] geom ids
        (-1 background or non-geom) when segmentation, plus ``"mask"``: bool [N, C, H, W]
        (the pixels where a target geom is the nearest surface) when ``targets`` is given;
        C = len(cameras), top row first.
        """
        if not self._workers:
            raise RuntimeError("RenderPool.render called after close()")
        m = self.model
        qpos = np.asarray(qpos, np.float64)
        if qpos.ndim != 2 or qpos.shape[1] != m.nq:
            raise ValueError(f"qpos must be [N, nq={m.nq}], got {qpos.shape}")
        n = qpos.shape[0]
        mpos = self._mocap(mocap_pos, n, 3, "mocap_pos")
        mquat = self._mocap(mocap_quat, n, 4, "mocap_quat")
        do_seg = self.segmentation if segmentation is None else bool(segmentation)
        ids = None if targets is None else pad_ids(targets, n)
        shape = (n, len(self.cameras), self.height, self.width)
        rgb = np.empty((*shape, 3), np.uint8)
        zbuf = np.empty(shape, np.float32) if self.depth else None
        seg = np.empty(shape, np.int32) if do_seg else None
        mask = np.empty(shape, bool) if ids is not None else None
        bounds = np.linspace(0, n, len(self._workers) + 1).round().astype(int)
        futures = [ex.submit(w.run, lo, hi, qpos, mpos, mquat, rgb, zbuf, seg, ids, mask)
                   for ex, w, lo, hi in zip(self._threads, self._workers, bounds[:-1], bounds[1:])
                   if hi > lo]
        for f in futures:
            f.result()
        out = {"rgb": np.ascontiguousarray(rgb[:, :, ::-1])}
        if self.depth:
            out["depth"] = depth_from_buffer(zbuf[:, :, ::-1], m)
        if do_seg:
            out["seg"] = np.ascontiguousarray(seg[:, :, ::-1])
        if mask is not None:
            out["mask"] = np.ascontiguousarray(mask[:, :, ::-1])
        return out

    def _mocap(self, arr, n: int, k: int, name: str) -> np.ndarray | None:
        return check_mocap(self.model, arr, n, k, name)

    def close(self) -> None:
        """Free the GL resources in their own threads and stop the threads; idempotent."""
        workers, self._workers = getattr(self, "_workers", []), []
        threads, self._threads = getattr(self, "_threads", []), []
        for ex, w in zip(threads, workers):
            ex.submit(w.close).result()
        for ex in threads:
            ex.shutdown(wait=True)

    def __enter__(self) -> "RenderPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: threads may already be gone
            pass
