"""Loading, checking and repairing object meshes (trimesh), and shrinking them for rendering.

Frames: meshes stay in their own (canonical) frame, metres, as the data set ships them; GRAB's
objects are centred on their origin and stand upright in it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh


class MeshLoadError(ValueError):
    """A mesh file that gives no triangles (``points``: whatever vertices could be read)."""

    def __init__(self, message: str, points: np.ndarray | None = None):
        super().__init__(message)
        self.points = points


@dataclass
class LoadedMesh:
    """A repaired mesh and what was done to it.

    ``points`` [N, 3]: every vertex in the file, referenced by a face or not (for the convex hull
    fallback). ``watertight_input``: closed as loaded; ``watertight``: closed after repair;
    ``open_edges``: share of edges used by one face only, after repair."""

    mesh: trimesh.Trimesh
    points: np.ndarray
    watertight_input: bool
    watertight: bool
    open_edges: float
    repairs: list[str] = field(default_factory=list)


def file_hash(path: str | Path) -> str:
    """sha256 of a file's bytes (the cache key of its decomposition)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _open_edge_share(mesh: trimesh.Trimesh) -> float:
    if len(mesh.faces) == 0:
        return 1.0
    edges = mesh.edges_sorted
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return float(np.mean(counts == 1))


def load_mesh(path: str | Path) -> LoadedMesh:
    """Load a mesh and repair what trimesh can: merge duplicate vertices, drop degenerate and
    duplicate faces and unused vertices, fill small holes, make the winding consistent and
    outward. ``MeshLoadError`` when the file gives no triangles."""
    path = Path(path)
    try:
        raw = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for a bad file  # noqa: BLE001
        raise MeshLoadError(f"{path}: cannot load ({type(exc).__name__}: {exc})") from exc
    points = np.asarray(getattr(raw, "vertices", np.zeros((0, 3))), dtype=np.float64)
    if not isinstance(raw, trimesh.Trimesh) or len(raw.faces) == 0:
        raise MeshLoadError(f"{path}: no triangles in the file", points)
    if not np.isfinite(points).all():
        raise MeshLoadError(f"{path}: NaN or inf vertices", points[np.isfinite(points).all(1)])
    mesh = raw.copy()
    watertight_input = bool(mesh.is_watertight)
    repairs = []
    before = (len(mesh.vertices), len(mesh.faces))
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if (len(mesh.vertices), len(mesh.faces)) != before:
        repairs.append(f"cleaned {before[0]}->{len(mesh.vertices)} vertices, "
                       f"{before[1]}->{len(mesh.faces)} faces")
    if len(mesh.faces) == 0:
        raise MeshLoadError(f"{path}: only degenerate triangles", points)
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
        if mesh.is_watertight:
            repairs.append("filled holes")
    if not mesh.is_winding_consistent or (mesh.is_watertight and mesh.volume < 0):
        trimesh.repair.fix_normals(mesh)
        repairs.append("fixed normals")
    return LoadedMesh(mesh=mesh, points=points, watertight_input=watertight_input,
                      watertight=bool(mesh.is_watertight), open_edges=_open_edge_share(mesh),
                      repairs=repairs)


def convex_hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of points [N, 3] (N >= 4, not coplanar); ``ValueError`` otherwise."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 4:
        raise ValueError(f"{len(points)} points: too few for a convex hull")
    try:
        hull = trimesh.convex.convex_hull(points)
    except Exception as exc:  # qhull errors on flat point sets  # noqa: BLE001
        raise ValueError(f"no convex hull ({exc})") from exc
    if hull.volume <= 0:
        raise ValueError("flat point set: the convex hull has no volume")
    return hull


def _cluster(mesh: trimesh.Trimesh, pitch: float) -> trimesh.Trimesh:
    """Vertex clustering: vertices in one cubic cell of side ``pitch`` become their mean."""
    cells = np.floor(mesh.vertices / pitch).astype(np.int64)
    _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    verts = np.zeros((len(counts), 3))
    np.add.at(verts, inverse, mesh.vertices)
    verts /= counts[:, None]
    faces = inverse[mesh.faces]
    keep = ((faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2])
            & (faces[:, 0] != faces[:, 2]))
    out = trimesh.Trimesh(verts, faces[keep], process=False)
    out.update_faces(out.unique_faces())
    out.remove_unreferenced_vertices()
    return out


def simplify_for_rendering(mesh: trimesh.Trimesh, max_faces: int) -> tuple[trimesh.Trimesh, str]:
    """At most ``max_faces`` faces: quadric decimation where ``fast_simplification`` is
    installed, else vertex clustering on a grid coarsened until the mesh fits. Returns the mesh
    and the method used ('' when it already fits)."""
    if len(mesh.faces) <= max_faces:
        return mesh, ""
    try:
        out = mesh.simplify_quadric_decimation(face_count=max_faces)
        if 0 < len(out.faces) <= max_faces:
            return out, "quadric"
    except (ImportError, ValueError):
        pass
    pitch = float(np.linalg.norm(mesh.extents)) / np.sqrt(max_faces)
    out = _cluster(mesh, pitch)
    while len(out.faces) > max_faces:
        pitch *= 1.25
        out = _cluster(mesh, pitch)
    return out, "clustering"
