"""Typed config of the ``synth_kitchens`` params section."""

from __future__ import annotations

from dataclasses import dataclass, field

LAYOUTS = ("kitchen_single_wall", "kitchen_galley", "kitchen_l_shaped", "kitchen_u_shaped",
           "kitchen_peninsula", "kitchen_island")


@dataclass
class TabletopConfig:
    table_size: tuple[float, float, float] = (0.8, 1.2, 0.75)   # depth (x), width (y), height
    table_pos: tuple[float, float] = (0.7, 0.0)                  # centre of the top, world xy
    placement_margin: float = 0.1     # m, region inset from the table's edges
    spawn_distance: tuple[float, float] = (0.25, 0.45)  # m in front of the near edge (-x side)
    spawn_half_width: float = 0.3     # m, spawn region half width (y)


@dataclass
class SynthKitchensConfig:
    layouts: tuple[str, ...] = LAYOUTS
    scenes_per_layout: int = 1        # configurations per layout (paper: 80)
    test_fraction: float = 0.17       # share of scenes held out (chosen by split_seed)
    seed: int = 0                     # scene seed = seed + 10000*layout + 100*config + attempt
    split_seed: int = 0
    max_attempts: int = 3             # a failing configuration is retried with the next seed
    workers: int = 2                  # process pool size (0: in-process)
    num_spawns: int = 20
    num_placements: int = 64
    humanoid_radius: float = 0.35     # m, footprint kept clear of furniture at spawn points
    humanoid_height: float = 1.8      # m, furniture above this does not block a spawn point
    humanoid_arm_span: float = 0.9    # m, T-pose arm reach either side, kept clear at spawn
    object_radius: float = 0.08       # m, footprint of the largest object
    object_height: float = 0.3        # m, headroom needed above a placement
    reach: float = 0.45               # m, placements at most this far from a counter front edge
    door_damping: float = 0.5         # N m s / rad
    door_friction: float = 0.05       # N m
    drawer_damping: float = 5.0       # N s / m
    drawer_friction: float = 0.5      # N
    density: float = 500.0            # kg/m^3 of furniture parts (inertia from geometry)
    export_usd: bool = True
    tabletop: TabletopConfig = field(default_factory=TabletopConfig)
