"""The grip synergy: one number per hand that closes its fingers, an action beside the prior's
latent (``TabletopConfig.grip_synergy``; docs/plan.md, "Feasibility").

The prior's decoder holds the fingers near a relaxed pose whatever the latent: along any of
its residual directions, three typical residuals move the mean finger flexion by at most
0.07 rad, where holding an object takes about 1 rad past the pre-grasp. The synergy is the
hand's full curl (the mini data's closed fist, ``pdc.data.mini.hands``: each finger's flexion
per segment, the thumb folded under the palm and rolled in) as PD-target offsets [nu] (rad);
a grip action ``g`` adds ``g`` times it to that hand's targets, after the decoder.
"""

from __future__ import annotations

import numpy as np

from pdc.data.mini.hands import FLEX, THUMB_FLEX, THUMB_ROLL
from pdc.humanoid import skeleton as sk

SIDES = sk.SIDES


def finger_dofs(side: str):
    """(dof index, finger, segment 1-3, axis) of every finger hinge of ``side``'s hand, in
    ``skeleton.DOF_NAMES`` order (the actuators' order too)."""
    for k, name in enumerate(sk.DOF_NAMES):
        body, axis = name.rsplit("_", 1)
        if body[0] == side and body[2:-1] in sk.FINGERS:
            yield k, body[2:-1], int(body[-1]), axis


def synergy(side: str) -> np.ndarray:
    """[NUM_DOFS] the PD-target offsets (rad) of ``side``'s full curl (zero elsewhere)."""
    out = np.zeros(sk.NUM_DOFS)
    sign = -1.0 if side == "L" else 1.0
    for k, finger, seg, axis in finger_dofs(side):
        if finger != "Thumb":
            out[k] = sign * FLEX[seg - 1] if axis == "x" else 0.0
        elif axis == "y":
            out[k] = THUMB_FLEX[seg - 1]
        elif axis == "x" and seg == 1:
            out[k] = sign * THUMB_ROLL
    return out


def synergies() -> np.ndarray:
    """[2, NUM_DOFS]: the left and the right hand's."""
    return np.stack([synergy(s) for s in SIDES])
