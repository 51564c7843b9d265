"""Closing a hand on an object and labelling contacts with GRAB's body-part ids.

The hand surface is approximated by points: along every finger segment (the builder's capsules,
with their radii) and on the palm's inner face. Fingers close one by one until they touch the
object (analytic signed distance), and a contact is an object vertex within ``CONTACT_TOL`` of
the hand surface, labelled with the id of the nearest hand part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from pdc.data.grab_ids import GRAB_CONTACT_IDS, LEFT_HAND_IDS, RIGHT_HAND_IDS  # noqa: F401
from pdc.data.mini import hands
from pdc.data.mini.objects import Primitive, signed_distance
from pdc.data.mini.pose import BODY, Rig, identity_track
from pdc.humanoid import skeleton as sk

NUM_SMPLX_VERTICES = 10475
CONTACT_TOL = 0.006  # m beyond the hand surface that still counts as touching
TOUCH_TOL = 0.002  # m: a closing finger stops this close to the surface
PALM_HALF_THICKNESS = 0.012  # the builder's palm box


def grab_part_name(body: str) -> str:
    """GRAB part name of one of our bodies (our finger names are GRAB's; wrists are hands)."""
    return f"{body[0]}_Hand" if body.endswith("Wrist") else body


def body_contact_vertices() -> dict[int, np.ndarray]:
    """GRAB id -> SMPL-X vertex indices standing in for that hand part in ``contact['body']``.

    Approximate, not SMPL-X's segmentation (its mesh is licensed): 64 vertices per palm and 24
    per finger segment, in two blocks (left hand from 4600, right hand from 7330) roughly where
    SMPL-X keeps its hand vertices."""
    out = {}
    for side, start in (("L", 4600), ("R", 7330)):
        names = [f"{side}_Hand"] + [f"{side}_{f}{k}" for f in sk.FINGERS for k in (1, 2, 3)]
        for name in names:
            count = 64 if name.endswith("Hand") else 24
            out[GRAB_CONTACT_IDS[name]] = np.arange(start, start + count)
            start += count
    return out


@dataclass(frozen=True)
class HandSurface:
    """Sample points of one hand: ``body`` [P] body index, ``local`` [P, 3] point in that body's
    frame, ``radius`` [P] surface offset (capsule radius; 0 on the palm face), ``part`` [P] GRAB
    id."""

    body: np.ndarray
    local: np.ndarray
    radius: np.ndarray
    part: np.ndarray

    def world(self, body_pos: np.ndarray, body_rot: np.ndarray) -> np.ndarray:
        """Points [T, P, 3] in the world for body poses [T, 52, 3] / [T, 52, 3, 3]."""
        return body_pos[:, self.body] + np.einsum("tpij,pj->tpi", body_rot[:, self.body],
                                                  self.local)


def hand_surface(rig: Rig, side: str, per_segment: int = 5) -> HandSurface:
    """Points along the finger capsules (as the builder sizes them) and a 5 x 5 grid on the
    palm's inner face (-z of the wrist)."""
    bodies, local, radius, part = [], [], [], []
    for finger in sk.FINGERS:
        r = 0.011 if finger == "Thumb" else 0.0085
        for seg in (1, 2, 3):
            name = f"{side}_{finger}{seg}"
            i = BODY[name]
            if seg < 3:
                end = 0.85 * rig.offsets[BODY[f"{side}_{finger}{seg + 1}"]]
            else:
                own = rig.offsets[i]
                end = own / np.linalg.norm(own) * sk.FINGERTIP[finger]
            for s in np.linspace(0.0, 1.0, per_segment):
                bodies.append(i), local.append(s * end), radius.append(r)
                part.append(GRAB_CONTACT_IDS[name])
    wrist = BODY[f"{side}_Wrist"]
    middle = rig.offsets[BODY[f"{side}_Middle1"]][1]
    for x in np.linspace(-0.035, 0.035, 5):
        for y in np.linspace(0.1, 0.9, 5):
            bodies.append(wrist), local.append([x, y * middle, -PALM_HALF_THICKNESS])
            radius.append(0.0), part.append(GRAB_CONTACT_IDS[f"{side}_Hand"])
    return HandSurface(np.array(bodies), np.array(local, float), np.array(radius),
                       np.array(part))


def palm_centre(rig: Rig, side: str) -> np.ndarray:
    """Centre of the palm's inner face, wrist frame."""
    middle = rig.offsets[BODY[f"{side}_Middle1"]][1]
    return np.array([0.0, 0.5 * middle, -PALM_HALF_THICKNESS])


def hand_points_in_wrist(rig: Rig, side: str, curl: np.ndarray) -> tuple[np.ndarray, HandSurface]:
    """Hand surface points [K, P, 3] in the wrist frame for K finger curls ``curl`` [K, 5]."""
    local = identity_track(curl.shape[0])
    hands.set_fingers(local, side, curl)
    pos, rots = rig.fk(local)
    wrist = BODY[f"{side}_Wrist"]
    surf = hand_surface(rig, side)
    pts = surf.world(pos, rots)
    return np.einsum("kji,kpj->kpi", rots[:, wrist], pts - pos[:, wrist, None]), surf


def _gap(prim: Primitive, pts_obj: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Clearance of hand points (object frame, upright object) to the object and to the table
    plane it stands on (z = -half height)."""
    to_object = signed_distance(prim, pts_obj) - radius
    to_table = pts_obj[..., 2] + prim.half_height - radius
    return np.minimum(to_object, to_table)


def rest_against_palm(rig: Rig, side: str, prim: Primitive, obj_rot_wr: np.ndarray,
                      shift: float, rise: float = 0.0) -> np.ndarray:
    """Object centre [3] in the wrist frame: on the palm's normal line (moved ``shift`` along the
    fingers and ``rise`` against the thumb), as close to the flat hand (palm and fingers; the
    thumb closes later) as it gets without touching it or the table (1 mm gap)."""
    pts, surf = hand_points_in_wrist(rig, side, np.zeros((1, 5)))
    fingers = np.array([0.0, 1.0 if side == "L" else -1.0, 0.0])
    base = palm_centre(rig, side) + shift * fingers - rise * np.array([1.0, 0.0, 0.0])
    lam = np.arange(0.0, 0.25, 0.0005)  # distance below the palm face
    centres = base[None] + lam[:, None] * np.array([0.0, 0.0, -1.0])
    keep = ~np.isin(surf.part, [GRAB_CONTACT_IDS[f"{side}_Thumb{k}"] for k in (1, 2, 3)])
    rel = (pts[0][None, keep] - centres[:, None]) @ obj_rot_wr  # [L, P, 3] object frame
    clear = _gap(prim, rel, surf.radius[keep]).min(axis=1) >= 0.001
    return centres[np.argmax(clear)] if clear.any() else centres[-1]


def close_fingers(rig: Rig, side: str, prim: Primitive, obj_pos_wr: np.ndarray,
                  obj_rot_wr: np.ndarray, steps: int = 41) -> np.ndarray:
    """Curl [5] of each finger that just touches the object or the table (0.5 if neither); the
    thumb starts opened out (curl -0.6) and folds in.

    ``obj_pos_wr`` [3], ``obj_rot_wr`` [3, 3]: the object's pose in the wrist frame."""
    grid = np.linspace(0.0, 1.0, steps)
    grids = np.repeat(grid[:, None], 5, axis=1)
    grids[:, 4] = np.linspace(-0.6, 1.0, steps)
    pts_wr, surf = hand_points_in_wrist(rig, side, grids)
    pts_obj = (pts_wr - obj_pos_wr) @ obj_rot_wr  # object frame: R^T (p - c)
    gap = _gap(prim, pts_obj, surf.radius)  # [K, P]
    curls = np.full(5, 0.5)  # a finger that never touches stays half closed
    for k, finger in enumerate(sk.FINGERS):
        ids = [GRAB_CONTACT_IDS[f"{side}_{finger}{s}"] for s in (1, 2, 3)]
        touching = np.where(gap[:, np.isin(surf.part, ids)].min(axis=1) <= TOUCH_TOL)[0]
        if len(touching):
            first = touching[0]
            deep = gap[first, np.isin(surf.part, ids)].min() < -TOUCH_TOL
            curls[k] = grids[max(first - 1, 0) if deep else first, k]
    return curls


def label_contacts(surfaces: list[HandSurface], body_pos: np.ndarray, body_rot: np.ndarray,
                   verts_w: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """GRAB ids [T, V] (int8) of the hand part touching each object vertex, per frame.

    ``verts_w`` [T, V, 3]: object vertices in the world; only ``frames`` (indices) are checked,
    every other frame is 0."""
    num, nv = verts_w.shape[:2]
    out = np.zeros((num, nv), dtype=np.int8)
    radius = np.concatenate([s.radius for s in surfaces])
    part = np.concatenate([s.part for s in surfaces])
    for t in frames:
        pts = np.concatenate([s.world(body_pos[t:t + 1], body_rot[t:t + 1])[0] for s in surfaces])
        dist, idx = cKDTree(pts).query(verts_w[t], k=4)
        gap = dist - radius[idx]
        best = np.argmin(gap, axis=1)
        rows = np.arange(nv)
        hit = gap[rows, best] <= CONTACT_TOL
        out[t, hit] = part[idx[rows, best]][hit]
    return out


def body_contacts(object_contact: np.ndarray) -> np.ndarray:
    """[T, 10475] int8: per frame, the stand-in SMPL-X vertices of every hand part that touches
    the object carry that part's id."""
    out = np.zeros((object_contact.shape[0], NUM_SMPLX_VERTICES), dtype=np.int8)
    for part, verts in body_contact_vertices().items():
        touching = (object_contact == part).any(axis=1)
        out[np.ix_(touching, verts)] = part
    return out
