"""Spawn points on free floor and object placements on countertops, from a compiled scene.

Furniture is seen through its collision boxes' world-frame axis-aligned bounds (conservative
for rotated parts). Frames: world, z up, floor at z = 0."""

from __future__ import annotations

import mujoco
import numpy as np
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from pdc.scenes.mjcf import COLLISION_GROUP


def furniture_boxes(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """World AABBs of the collision boxes at the zero configuration: lo [G, 3], hi [G, 3]
    and their body names."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ids = [g for g in range(model.ngeom) if model.geom_group[g] == COLLISION_GROUP
           and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    lo, hi, names = [], [], []
    for g in ids:
        R = data.geom_xmat[g].reshape(3, 3)
        half = np.abs(R) @ model.geom_size[g]
        lo.append(data.geom_xpos[g] - half)
        hi.append(data.geom_xpos[g] + half)
        names.append(model.body(model.geom_bodyid[g]).name)
    return np.array(lo), np.array(hi), names


def _disc_hits(lo, hi, xy, r, z0, z1) -> bool:
    """Does a vertical cylinder (centre ``xy``, radius ``r``, z in [z0, z1]) overlap a box?"""
    zmask = (lo[:, 2] < z1) & (hi[:, 2] > z0)
    if not zmask.any():
        return False
    c = np.clip(xy, lo[zmask, :2], hi[zmask, :2])
    return bool((np.sum((c - xy) ** 2, axis=1) < r * r).any())


def sample_spawns(model, rng: np.random.Generator, n: int, radius: float, height: float,
                  supports: list[dict], arm_span: float = 0.9,
                  max_tries: int = 20000) -> np.ndarray:
    """[n, 3] (x, y, yaw) humanoid spawn points on free floor: a disc of ``radius`` clear of
    every furniture box below ``height``, not directly behind a cabinet's back, within 1.2 m
    of a countertop; yaw faces the nearest countertop point, turned (up to 90 degrees) until
    the T-pose arms (``arm_span`` either side at shoulder height) are clear too. Fewer than
    ``n`` raise."""
    lo, hi, names = furniture_boxes(model)
    region_lo = lo[:, :2].min(0) - 1.0
    region_hi = hi[:, :2].max(0) + 1.0
    backs = _cabinet_backs(model)
    counters = [Polygon(s["polygon_w"]) for s in supports]
    out = []
    for _ in range(max_tries):
        if len(out) == n:
            break
        xy = rng.uniform(region_lo, region_hi)
        if _disc_hits(lo, hi, xy, radius, 0.02, height):
            continue
        if any(_behind(b, xy) for b in backs):
            continue
        p = Point(xy)
        dists = [c.exterior.distance(p) for c in counters]
        if not dists or min(dists) > 1.2:
            continue
        near = counters[int(np.argmin(dists))].exterior
        q = near.interpolate(near.project(p))
        yaw = _clear_yaw(lo, hi, xy, np.arctan2(q.y - xy[1], q.x - xy[0]), arm_span)
        if yaw is not None:
            out.append([xy[0], xy[1], yaw])
    if len(out) < n:
        raise RuntimeError(f"only {len(out)} of {n} spawn points found")
    return np.array(out)


def _clear_yaw(lo, hi, xy, yaw0: float, arm_span: float) -> float | None:
    """The yaw nearest ``yaw0`` whose T-pose arm line (1.2-1.6 m high) misses the furniture."""
    for dy in np.radians([0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90, -90]):
        yaw = yaw0 + dy
        left = np.array([-np.sin(yaw), np.cos(yaw)])
        if not any(_disc_hits(lo, hi, xy + t * left, 0.08, 1.2, 1.6)
                   for t in np.linspace(-arm_span, arm_span, 13)):
            return float(np.arctan2(np.sin(yaw), np.cos(yaw)))
    return None


def _cabinet_backs(model) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(origin, rotation, half width) of every cabinet corpus; its front faces -y."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    out = []
    for b in range(model.nbody):
        name = model.body(b).name
        if not name.endswith("corpus") or name.startswith("wall_cabinet"):
            continue
        R = data.xmat[b].reshape(3, 3)
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == b
                 and model.geom_group[g] == COLLISION_GROUP]
        if not geoms:
            continue
        half = max(abs(model.geom_pos[g][0]) + model.geom_size[g][0] for g in geoms)
        out.append((data.xpos[b].copy(), R.copy(), half))
    return out


def _behind(back, xy, depth: float = 1.5) -> bool:
    o, R, half = back
    local = R[:2, :2].T @ (xy - o[:2])
    return 0.0 < local[1] < depth and abs(local[0]) < half


def _front_edges(poly: Polygon, lo, hi, z: float) -> list[LineString]:
    """Edges of a countertop whose outside (15 cm out, knee height) is free floor."""
    ring = np.asarray(poly.exterior.coords)
    out = []
    for a, b in zip(ring[:-1], ring[1:]):
        d = b - a
        if np.linalg.norm(d) < 1e-6:
            continue
        nrm = np.array([d[1], -d[0]]) / np.linalg.norm(d)
        mid = (a + b) / 2
        if poly.contains(Point(mid + 0.01 * nrm)):
            nrm = -nrm
        probe = mid + 0.15 * nrm
        if not _disc_hits(lo, hi, probe, 0.02, 0.3, z - 0.05):
            out.append(LineString([a, b]))
    return out


def sample_placements(model, rng: np.random.Generator, supports: list[dict], n: int,
                      radius: float, height: float, reach: float,
                      max_tries: int = 20000) -> tuple[np.ndarray, list[str]]:
    """[n, 3] object placement points (x, y, z of the support's top) on countertops: the
    object's footprint disc (``radius``) inside the support polygon, ``height`` of headroom,
    within ``reach`` of a front edge, on a countertop geom found by a ray cast down; and each
    point's support geom name. Fewer than ``n`` raise."""
    lo, hi, _ = furniture_boxes(model)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    regions = []
    for s in supports:
        poly = Polygon(s["polygon_w"], s.get("holes_w") or None)
        inner = poly.buffer(-radius)
        edges = _front_edges(poly, lo, hi, s["z"])
        if inner.is_empty or not edges:
            continue
        near = inner.intersection(unary_union([e.buffer(reach) for e in edges]))
        if near.area > 1e-4:
            regions.append((near, s))
    if not regions:
        raise RuntimeError("no countertop region within reach")
    areas = np.array([r.area for r, _ in regions])
    pts, supp = [], []
    geomid = np.zeros(1, np.int32)
    groups = np.zeros(6, np.uint8)
    groups[COLLISION_GROUP] = 1
    for _ in range(max_tries):
        if len(pts) == n:
            break
        k = rng.choice(len(regions), p=areas / areas.sum())
        region, s = regions[k]
        x0, y0, x1, y1 = region.bounds
        xy = rng.uniform([x0, y0], [x1, y1])
        if not region.contains(Point(xy)):
            continue
        start = np.array([xy[0], xy[1], s["z"] + height])
        dist = mujoco.mj_ray(model, data, start, np.array([0.0, 0.0, -1.0]), groups, 1, -1,
                             geomid)
        if dist < 0 or geomid[0] < 0:
            continue
        g = int(geomid[0])
        body = model.body(model.geom_bodyid[g]).name
        z = float(start[2] - dist)
        if "countertop" not in body or abs(z - s["z"]) > 0.05:
            continue   # something stands on the counter here
        if _disc_hits(lo, hi, xy, radius, z + 0.005, z + height):
            continue
        pts.append([xy[0], xy[1], z])
        supp.append(model.geom(g).name)
    if len(pts) < n:
        raise RuntimeError(f"only {len(pts)} of {n} placements found")
    return np.array(pts), supp
