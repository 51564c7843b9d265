"""GRAB's primitive objects and a table, as closed triangle meshes, with analytic geometry.

Each object is centred on its own origin, symmetric about its z axis (cylinders and the torus
stand on a flat face / lie flat when their frame is upright). Sizes are plausible for GRAB's
"small" and "medium" primitives (metres). ``signed_distance`` and ``support`` are exact for the
ideal shapes, used to close fingers on an object and to put a palm against it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh


@dataclass(frozen=True)
class Primitive:
    """``kind``: sphere (radius), box (half-extent), cylinder (radius, half-height) or torus
    (major radius, minor radius)."""

    name: str
    kind: str
    size: tuple[float, ...]

    @property
    def half_height(self) -> float:
        """Distance from the centre to the bottom when upright."""
        return self.size[1] if self.kind in ("cylinder", "torus") else self.size[0]


OBJECTS: dict[str, Primitive] = {p.name: p for p in (
    Primitive("cylindersmall", "cylinder", (0.025, 0.06)),
    Primitive("cylindermedium", "cylinder", (0.035, 0.08)),
    Primitive("torusmedium", "torus", (0.09, 0.018)),
    Primitive("cubesmall", "box", (0.025,)),
    Primitive("spheremedium", "sphere", (0.04,)),
)}

TABLE_TOP = (0.8, 1.2, 0.04)  # table top x, y size and thickness (m)
TABLE_LEG = 0.05  # square leg side (m)
MAX_EDGE = 0.008  # remeshing: longest edge of a box mesh (m), so contacts are dense


def _cylinder(radius: float, half: float, sections: int = 40) -> trimesh.Trimesh:
    """A closed cylinder along z with rings every ~8 mm on the side and on the caps (a
    revolved profile), so its vertices cover the surface evenly."""
    side = np.linspace(-half, half, int(np.ceil(2 * half / MAX_EDGE)) + 1)
    cap = np.linspace(0.0, radius, max(int(np.ceil(radius / MAX_EDGE)), 2) + 1)
    profile = np.concatenate([
        np.stack([cap, np.full(len(cap), -half)], 1),
        np.stack([np.full(len(side) - 2, radius), side[1:-1]], 1),
        np.stack([cap[::-1], np.full(len(cap), half)], 1)])
    return trimesh.creation.revolve(profile, sections=sections)


def object_mesh(prim: Primitive) -> trimesh.Trimesh:
    """A watertight mesh of the primitive with vertices spread over its surface (GRAB's object
    contacts are per vertex)."""
    if prim.kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=4, radius=prim.size[0])
    elif prim.kind == "box":
        mesh = trimesh.creation.box(extents=[2 * prim.size[0]] * 3)
    elif prim.kind == "cylinder":
        mesh = _cylinder(*prim.size)
    elif prim.kind == "torus":
        mesh = trimesh.creation.torus(major_radius=prim.size[0], minor_radius=prim.size[1],
                                      major_sections=64, minor_sections=20)
    else:
        raise ValueError(f"unknown primitive kind {prim.kind}")
    if prim.kind == "box":
        verts, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, MAX_EDGE)
        mesh = trimesh.Trimesh(verts, faces, process=True)
    return mesh


def table_mesh(height: float) -> trimesh.Trimesh:
    """A table whose top surface is at z = ``height``, centred on the origin in x, y, feet on
    z = 0: a top slab and four legs (each a closed box)."""
    sx, sy, thick = TABLE_TOP
    parts = [trimesh.creation.box(extents=[sx, sy, thick],
                                  transform=trimesh.transformations.translation_matrix(
                                      [0, 0, height - 0.5 * thick]))]
    leg_h = height - thick
    for x in (-1, 1):
        for y in (-1, 1):
            centre = [x * (0.5 * sx - TABLE_LEG), y * (0.5 * sy - TABLE_LEG), 0.5 * leg_h]
            parts.append(trimesh.creation.box(
                extents=[TABLE_LEG, TABLE_LEG, leg_h],
                transform=trimesh.transformations.translation_matrix(centre)))
    return trimesh.util.concatenate(parts)


def write_ply(path: Path, mesh: trimesh.Trimesh) -> Path:
    """Binary PLY (trimesh's writer: no timestamps, the same mesh gives the same bytes)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(mesh.export(file_type="ply"))
    return path


def signed_distance(prim: Primitive, pts: np.ndarray) -> np.ndarray:
    """Signed distance [...] of points [..., 3] (object frame) to the ideal surface; < 0 inside."""
    if prim.kind == "sphere":
        return np.linalg.norm(pts, axis=-1) - prim.size[0]
    if prim.kind == "box":
        q = np.abs(pts) - prim.size[0]
        return (np.linalg.norm(np.maximum(q, 0.0), axis=-1)
                + np.minimum(np.max(q, axis=-1), 0.0))
    if prim.kind == "cylinder":
        radius, half = prim.size
        d = np.stack([np.linalg.norm(pts[..., :2], axis=-1) - radius,
                      np.abs(pts[..., 2]) - half], axis=-1)
        return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(np.max(d, axis=-1), 0.0)
    big, small = prim.size
    ring = np.linalg.norm(pts[..., :2], axis=-1) - big
    return np.hypot(ring, pts[..., 2]) - small


def support(prim: Primitive, direction: np.ndarray) -> float:
    """Extent of the object along a unit ``direction`` (object frame): max over the surface of
    point . direction."""
    d = np.asarray(direction, dtype=np.float64)
    if prim.kind == "sphere":
        return prim.size[0]
    if prim.kind == "box":
        return float(prim.size[0] * np.abs(d).sum())
    if prim.kind == "cylinder":
        return float(prim.size[0] * np.hypot(d[0], d[1]) + prim.size[1] * abs(d[2]))
    return float(prim.size[0] * np.hypot(d[0], d[1]) + prim.size[1])
