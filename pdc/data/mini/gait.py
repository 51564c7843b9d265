"""Walking and stepping, driven by foot trajectories and solved with leg IK.

Each foot follows a cycle u in [0, 1) in the heading frame (x forward, relative to the pelvis):
stance for u < ``stance`` (flat on the floor, sweeping back at a constant rate), then swing
(lifted along sin^2 and carried forward along a cubic Hermite whose end slopes equal the stance
sweep, so the foot meets the floor with no speed relative to it). The right foot runs half a cycle
behind the left. The pelvis height is the highest at which the stance feet stay within reach
(smoothed from below: it bobs like an inverted pendulum), and two-bone IK gives hips and knees
(knees toward the heading); ``pose.flat_feet`` then levels the feet. Moving the pelvis is left to
``grounding.ground_and_pin``: it follows from the planted foot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdc.data.mini.ik import two_bone
from pdc.data.mini.pose import BODY, Rig, axis_rot, flat_feet


@dataclass(frozen=True)
class GaitParams:
    """One gait. ``step``: metres a stance foot travels back relative to the pelvis (0: stepping
    in place); ``clearance``: peak swing-foot height (m); ``cycle_s``: one full cycle (two steps).
    Walking speed is step / (stance * cycle_s)."""

    cycle_s: float = 1.0
    step: float = 0.6
    stance: float = 0.6
    clearance: float = 0.07
    reach: float = 0.985  # fraction of the straight leg the pelvis height allows
    arm_swing: float = 0.25
    pelvis_yaw: float = 0.06
    pelvis_roll: float = 0.03


def foot_cycle(u: np.ndarray, step: np.ndarray, stance: float) -> tuple[np.ndarray, np.ndarray]:
    """Foot forward position (m, relative to its rest place) and lift in [0, 1] over u [T]."""
    slope = -step / stance  # per unit u in stance
    s = np.clip((u - stance) / (1.0 - stance), 0.0, 1.0)
    m = slope * (1.0 - stance)  # end slopes in units of s
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    swing = 0.5 * step * (h01 - h00) + (h10 + h11) * m
    in_stance = u < stance
    x = np.where(in_stance, 0.5 * step + slope * u, swing)
    lift = np.where(in_stance, 0.0, np.sin(np.pi * s) ** 2)
    return x, lift


def smooth_below(x: np.ndarray, window: int) -> np.ndarray:
    """A smooth curve that never exceeds ``x`` [T]: a moving average of a moving minimum over
    the same window (every averaged minimum covers the frame itself)."""
    if window < 2:
        return x.copy()
    half = window // 2
    padded = np.pad(x, half, mode="edge")
    mins = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).min(axis=1)
    padded = np.pad(mins, half, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).mean(axis=1)


def apply_gait(rig: Rig, local_h: np.ndarray, phase: np.ndarray, amp: np.ndarray,
               heading: np.ndarray, params: GaitParams, fps: float) -> None:
    """Write pelvis orientation, legs, feet, trunk counter-rotation and arm swing into
    ``local_h`` [T, 52, 3, 3] in place. ``phase`` [T]: gait cycles elapsed (left foot);
    ``amp`` [T] in [0, 1]: 0 standing still, 1 the full gait; ``heading`` [T]: yaw (rad).

    The trunk (rows above the pelvis) and arms must already hold their base pose."""
    num = len(phase)
    angle = 2 * np.pi * phase
    # the pelvis turns with the forward leg and dips toward the swing side; the trunk turns back
    yaw = params.pelvis_yaw * amp * np.cos(angle)
    roll = params.pelvis_roll * amp * np.sin(angle)
    root = axis_rot("z", heading) @ axis_rot("z", -yaw) @ axis_rot("x", roll)
    local_h[:, 0] = root
    local_h[:, BODY["Spine"]] = local_h[:, BODY["Spine"]] @ axis_rot("z", yaw)
    turn = axis_rot("z", heading)
    forward = turn[:, :, 0]
    targets, limits, hips = {}, [], {}
    for side, offset in (("L", 0.0), ("R", 0.5)):
        hip, knee, ankle = (BODY[f"{side}_{p}"] for p in ("Hip", "Knee", "Ankle"))
        u = np.mod(phase + offset, 1.0)
        x, lift = foot_cycle(u, params.step * amp, params.stance)
        sole = rig.soles[ankle].mean(axis=0)  # pin point below the ankle, ankle frame
        rest = rig.offsets[hip] + rig.offsets[knee] + rig.offsets[ankle]  # ankle rel. pelvis
        ankle_xy = np.stack([x + rest[0], np.full(num, rest[1])], axis=1)
        ankle_w = np.einsum("tij,tj->ti", turn[:, :, :2], ankle_xy)  # xy rel. pelvis; z below
        ankle_w[:, 2] = params.clearance * amp * lift - sole[2]  # height above the floor
        hip_w = np.einsum("tij,j->ti", root, rig.offsets[hip])  # rel. pelvis
        leg = params.reach * (np.linalg.norm(rig.offsets[knee])
                              + np.linalg.norm(rig.offsets[ankle]))
        horiz = np.linalg.norm(ankle_w[:, :2] - hip_w[:, :2], axis=1)
        limit = ankle_w[:, 2] - hip_w[:, 2] + np.sqrt(np.maximum(leg**2 - horiz**2, 0.0))
        limits.append(np.where(u < params.stance, limit, np.inf))  # only stance legs bound it
        targets[side], hips[side] = ankle_w, hip_w
    height = smooth_below(np.minimum(limits[0], limits[1]), int(round(0.15 * fps)))
    for side in ("L", "R"):
        hip, knee = BODY[f"{side}_Hip"], BODY[f"{side}_Knee"]
        target = targets[side] - np.stack([np.zeros(num), np.zeros(num), height], axis=1)
        upper, phi, _ = two_bone(rig.offsets[knee], rig.offsets[BODY[f"{side}_Ankle"]], "y",
                                 1.0, hips[side], root, target, forward)
        local_h[:, hip] = upper
        local_h[:, knee] = axis_rot("y", phi)
    flat_feet(local_h, heading)
    swing = params.arm_swing * amp * np.cos(angle)
    for side, sign in (("L", 1.0), ("R", -1.0)):
        shoulder = BODY[f"{side}_Shoulder"]
        local_h[:, shoulder] = axis_rot("y", sign * swing) @ local_h[:, shoulder]
