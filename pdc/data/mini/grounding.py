"""Putting a composed pose track on the floor: soles at z = 0 and a planted stance foot.

The joint rotations fix the shape of the body in every frame; only the pelvis position is free.
Per frame, the pelvis height puts the lowest sole point on z = 0. With ``pin``, the pelvis also
moves in x, y opposite to the stance foot's motion relative to the pelvis, so the foot that carries
the weight (the lower one) stays where it is on the ground: walking then moves the body forward by
exactly the distance the legs push it, and nothing slides.
"""

from __future__ import annotations

import numpy as np

from pdc.data.mini.pose import BODY, Rig

FEET = {"L": (BODY["L_Ankle"], BODY["L_Toe"]), "R": (BODY["R_Ankle"], BODY["R_Toe"])}


def sole_points_w(rig: Rig, body_pos: np.ndarray, body_rot: np.ndarray
                  ) -> dict[str, np.ndarray]:
    """Sole corner points per foot, world frame: {'L': [T, 8, 3], 'R': [T, 8, 3]} (ankle box
    corners first, then toe box corners)."""
    out = {}
    for side, bodies in FEET.items():
        pts = [body_pos[:, b, None, :] + np.einsum("tij,kj->tki", body_rot[:, b], rig.soles[b])
               for b in bodies]
        out[side] = np.concatenate(pts, axis=1)
    return out


def ground_and_pin(rig: Rig, local_h: np.ndarray, start_xy: np.ndarray | None = None,
                   pin: bool = True) -> np.ndarray:
    """Pelvis world positions [T, 3] putting the track's soles on the floor.

    ``local_h`` [T, 52, 3, 3]; ``start_xy`` [2]: pelvis x, y in the first frame (default 0).
    The stance foot of frame t is the lower foot; its pin point (the centre of its heel-to-toe
    sole box) keeps its world x, y from frame t-1 to frame t.
    """
    num = local_h.shape[0]
    pos, rots = rig.fk(local_h)  # pelvis at the origin
    soles = sole_points_w(rig, pos, rots)
    lowest = np.minimum(soles["L"][..., 2].min(axis=1), soles["R"][..., 2].min(axis=1))
    pelvis = np.zeros((num, 3))
    pelvis[:, 2] = -lowest
    if start_xy is not None:
        pelvis[:, :2] = start_xy
    if not pin or num < 2:
        return pelvis
    height = np.stack([soles["L"][..., 2].min(axis=1), soles["R"][..., 2].min(axis=1)], axis=1)
    stance = np.argmin(height, axis=1)  # 0 left, 1 right
    pins = np.stack([soles["L"][:, :4, :2].mean(axis=1), soles["R"][:, :4, :2].mean(axis=1)],
                    axis=1)  # [T, 2 feet, 2]
    frames = np.arange(1, num)
    step = pins[frames, stance[1:]] - pins[frames - 1, stance[1:]]  # [T-1, 2]
    pelvis[1:, :2] -= np.cumsum(step, axis=0)
    return pelvis


def stance_feet(rig: Rig, local_h: np.ndarray, pelvis_w: np.ndarray) -> dict[str, np.ndarray]:
    """Diagnostics of a grounded track: per foot its lowest sole height [T] and pin point [T, 2]
    (world), as {'L_height', 'R_height', 'L_pin', 'R_pin'}."""
    pos, rots = rig.fk(local_h, pelvis_w)
    soles = sole_points_w(rig, pos, rots)
    out = {}
    for side in ("L", "R"):
        out[f"{side}_height"] = soles[side][..., 2].min(axis=1)
        out[f"{side}_pin"] = soles[side][:, :4, :2].mean(axis=1)
    return out
