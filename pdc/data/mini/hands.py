"""Finger poses: a one-number-per-finger curl from the flat T-pose hand to a closed fist.

Signs (humanoid axes, checked by forward kinematics): the fingers flex toward the palm (palm
faces -z in the T-pose) with a negative x rotation on the left hand and a positive one on the
right; the thumb (pointing +x, forward) folds under the palm with a positive y rotation on both
hands, helped by an x rotation of the same sign as the fingers'. Every angle stays inside the
humanoid's finger joint ranges (``skeleton.joint_range``).
"""

from __future__ import annotations

import numpy as np

from pdc.data.mini.pose import BODY, hinge_rot, ramp
from pdc.humanoid.skeleton import FINGERS

# flexion (rad) of segments 1, 2, 3 at full curl, non-thumb fingers
FLEX = (1.35, 1.5, 1.0)
THUMB_FLEX = (0.7, 0.5, 0.6)  # about y, segments 1-3
THUMB_ROLL = 0.45  # about x, segment 1
SPREAD = {"Index": 0.08, "Middle": 0.0, "Ring": -0.06, "Pinky": -0.12, "Thumb": 0.0}
RELAXED = 0.22  # curl of a relaxed hand
OPEN = (0.05, 0.05, 0.05, 0.05, -0.4)  # a hand opened to grasp: fingers straight, thumb out


def set_fingers(local_h: np.ndarray, side: str, curl: np.ndarray) -> None:
    """Write finger rotations into ``local_h`` [T, 52, 3, 3] in place.

    ``curl`` [T, 5] in [0, 1], one column per finger in ``skeleton.FINGERS`` order
    (Index, Middle, Pinky, Ring, Thumb): 0 flat, 1 fully closed; the thumb also takes values down
    to -1 (opened away from the palm). Spread shrinks as fingers close.
    """
    flex_sign = -1.0 if side == "L" else 1.0
    for k, finger in enumerate(FINGERS):
        c = curl[:, k]
        for seg in (1, 2, 3):
            name = f"{side}_{finger}{seg}"
            if finger == "Thumb":  # below 0 the thumb opens away from the palm (segment 1)
                angles = {"y": THUMB_FLEX[seg - 1] * (c if seg == 1 else np.maximum(c, 0.0))}
                if seg == 1:
                    angles["x"] = flex_sign * THUMB_ROLL * c
            else:
                angles = {"x": flex_sign * FLEX[seg - 1] * c}
                if seg == 1:
                    # fingers fan out (away from the middle finger) in the palm plane, about z
                    angles["z"] = flex_sign * SPREAD[finger] * (1.0 - c)
            local_h[:, BODY[name]] = hinge_rot(name, **angles)


def curl_track(t: np.ndarray, times: list[float], closed: np.ndarray,
               open_curl: float = RELAXED) -> np.ndarray:
    """[T, 5] curls that go from ``open_curl`` to ``closed`` [5] at times[0]..times[1] and, if
    four times are given, back open at times[2]..times[3]."""
    w = ramp(t, times[0], times[1])
    if len(times) == 4:
        w = w * (1.0 - ramp(t, times[2], times[3]))
    return open_curl + w[:, None] * (np.asarray(closed)[None, :] - open_curl)
