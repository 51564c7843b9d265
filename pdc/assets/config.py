"""Settings of the object assets (``extract_pregrasps.objects`` in params.yaml)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ObjectAssetConfig:
    """How each object mesh becomes a simulation asset (docs/objects.md)."""

    workers: int = 2  # process pool size; 0 builds in this process (tests, debugging)
    # CoACD (approximate convex decomposition)
    coacd_threshold: float = 0.05  # concavity threshold: lower gives more, tighter hulls
    max_hulls: int = 16  # CoACD's max_convex_hull (-1: no limit)
    preprocess: str = "auto"  # manifold preprocessing: auto (off for watertight meshes) | on | off
    preprocess_resolution: int = 50
    coacd_resolution: int = 2000  # CoACD's sampling resolution
    mcts_iterations: int = 150
    coacd_seed: int = 0
    max_open_edges: float = 0.05  # share of boundary edges above which a mesh is broken
    min_hull_volume: float = 1.0e-8  # m^3: smaller hulls (slivers) are dropped
    # rendering mesh
    render_max_faces: int = 20000  # larger visual meshes are simplified to this many faces
    # physics
    density: float = 1000.0  # kg/m^3
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)  # slide, torsion, roll
    condim: int = 4  # contact dimensionality (4: with torsional friction)
    # BPS shape code
    bps_points: int = 512
    bps_radius: float = 0.2  # m: basis points uniform in a ball of this radius
    bps_seed: int = 0

    def __post_init__(self):
        if self.preprocess not in ("auto", "on", "off"):
            raise ValueError(f"objects.preprocess must be auto, on or off, not {self.preprocess!r}")
        if len(self.friction) != 3:
            raise ValueError("objects.friction needs three numbers (slide, torsion, roll)")
