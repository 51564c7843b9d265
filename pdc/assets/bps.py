"""Basis point set (BPS) shape codes: distances from fixed basis points to an object's surface.

The basis is ``num`` points drawn uniformly in a ball of ``radius`` metres around the object's
origin, from a fixed seed, so every object (and every run) shares it. An object's code is the
distance from each basis point to the nearest point on its canonical mesh (object frame,
unsigned, metres): a fixed-length description of its shape and size for the state-space oracle.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree


def bps_basis(num: int = 512, radius: float = 0.2, seed: int = 0) -> np.ndarray:
    """[num, 3] basis points, uniform in the ball of ``radius`` (m), from ``seed``."""
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(num, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return direction * (radius * rng.uniform(size=(num, 1)) ** (1.0 / 3.0))


def bps_code(mesh: trimesh.Trimesh, basis: np.ndarray, samples: int = 20000,
             candidates: int = 16) -> np.ndarray:
    """[num] float32 distances (m) from each basis point to the nearest point of ``mesh``'s
    surface.

    Exact point-triangle distances over candidate triangles: those of the ``candidates`` surface
    samples nearest each point (``samples`` area-weighted samples from a fixed seed). Far faster
    than testing every triangle whose bounds are in reach, which for a far point on a convex
    object is nearly all of them; a miss (the true nearest triangle among none of the
    candidates) overestimates by at most the sample spacing, about 1 mm on GRAB's objects."""
    pts, face_idx = trimesh.sample.sample_surface(mesh, samples, seed=0)
    pts = np.concatenate([pts, mesh.vertices])
    vertex_face = mesh.vertex_faces[:, 0]  # one face of each vertex (-1 padded; 0th is real)
    face_idx = np.concatenate([face_idx, vertex_face])
    _, nearest = cKDTree(pts).query(basis, k=min(candidates, len(pts)))
    faces = face_idx[nearest]  # [num, k]
    tri = mesh.triangles[faces.reshape(-1)]
    query = np.repeat(basis, faces.shape[1], axis=0)
    closest = trimesh.triangles.closest_point(tri, query)
    dist = np.linalg.norm(closest - query, axis=1).reshape(faces.shape)
    return dist.min(axis=1).astype(np.float32)
