"""The kitchen task's reward terms: the tabletop's (``pdc.envs.tabletop_terms``) with the object
term restricted to object tasks, plus the drawer term, and approach and look_at made
non-negative; and the marker's transport trajectory. The terms take NumPy arrays or torch
tensors on any device (the array API, as ``tabletop_terms``).

Every kitchen term is >= 0, and look_at > 0 unless the head faces exactly away from the
target, so surviving a step always pays more than being terminated. The tabletop's
look_at is negative facing away (down to 1 - sqrt 2), which the kitchen's uniformly random spawn
yaw makes common, and its approach is negative while the hands drift away, as they do when the
humanoid sways or falls: holding still paid less than nothing in most idle kitchen episodes
(docs/kitchen.md, "Rewards and terminations").

Extra context keys (besides the tabletop's):

  is_drawer       [N] bool   the env's task is a drawer (the "object" is the target handle)
  drawer_open     [N]        the target drawer's opening fraction q / q_max (0 for object tasks)
  hand_dist_best  [N, 2]     each hand's smallest ``hand_dist`` of the segment before this step
                             (m; the segment's starting distance at its first step)
"""

from __future__ import annotations

import math

import numpy as np
from array_api_compat import array_namespace

from pdc.envs import tabletop_terms as tt


def approach(ctx: dict, radius: float = 0.2):
    """Progress toward the pre-grasp beyond the best so far, ``max(0, d_best - d_t)`` (m per
    step), for each used hand still farther than ``radius``; before contact start only.

    The tabletop's ``d_{t-1} - d_t`` for a hand that never backs off (the same total,
    ``d_0 - min_t d_t``, for a monotone approach); a hand that drifts away costs nothing, and
    the way back to its best distance pays nothing, so oscillating cannot farm it either."""
    xp = array_namespace(ctx["hand_dist"])
    progress = xp.maximum(ctx["hand_dist_best"] - ctx["hand_dist"], 0.0)
    far = ctx["hand_dist"] > radius
    return tt._where(ctx["before"], tt.mean_used(progress * far, ctx["hand_used"]), 0.0)


def look_at(ctx: dict):
    """``1 - sqrt((1 - gaze . e) / 2)`` (e toward the target before contact start, toward the
    marker after, as ``tabletop_terms.look_at``): the tabletop's ``1 - sqrt(1 - gaze . e)``
    mapped affinely from [1 - sqrt 2, 1] onto [0, 1]: 1 looking straight at the target, 0.29 at
    90 degrees, 0 straight away from it, rising all the way round (turning toward a target
    behind the humanoid still pays), never negative."""
    value = tt.look_at(ctx)
    return array_namespace(value).maximum(1.0 + (value - 1.0) / math.sqrt(2.0), 0.0)  # rounding


def object_(ctx: dict, k: float = 5.0):
    """The tabletop's object term (``tabletop_terms.object_``), object tasks only."""
    return tt._where(ctx["is_drawer"], 0.0, tt.object_(ctx, k))


def drawer(ctx: dict):
    """The drawer's opening fraction clipped to [0, 1], while carrying (told to grasp), drawer
    tasks only."""
    xp = array_namespace(ctx["drawer_open"])
    return tt._where(ctx["is_drawer"] & ctx["carry"], xp.clip(ctx["drawer_open"], 0.0, 1.0),
                     0.0)


REWARD_TERMS = {**tt.REWARD_TERMS, "approach": approach, "look_at": look_at, "object": object_,
                "drawer": drawer}


def marker_path(start: np.ndarray, end: np.ndarray, t: np.ndarray, contact_start: int,
                contact_end: int) -> np.ndarray:
    """[K, 3] the goal marker at segment step ``t`` [K]: at ``start`` [K, 3] until contact
    start, then along the straight line to ``end`` [K, 3] at constant speed, reaching it at
    contact end, and there after."""
    s = np.clip((np.asarray(t, float) - contact_start) / max(contact_end - contact_start, 1),
                0.0, 1.0)
    return start + s[:, None] * (end - start)
