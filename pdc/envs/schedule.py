"""The tabletop task's time schedule: when each hand should reach, grasp and let go.

Per env, in policy steps since the episode started: ``contact_start`` (the object should be
in the commanded hand(s) from here) and ``contact_end`` (released from here). Hand commands, the
states the corner squares show (``pdc.vision.overlays``): a used hand is READY (reach, no contact
yet) before contact start, GRASP between contact start and end, IDLE after; an unused hand is
always IDLE. All functions are pure, over batched arrays [N, ...]; hand axes [2] = (L, R).
"""

from __future__ import annotations

import numpy as np

IDLE, READY, GRASP = 0, 1, 2  # the same codes as pdc.vision.overlays.HAND_*


def phase_masks(step: np.ndarray, contact_start: np.ndarray, contact_end: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[N] bool each: before contact start, carrying (start <= step < end), after the end."""
    before = step < contact_start
    after = step >= contact_end
    return before, ~before & ~after, after


def hand_commands(step: np.ndarray, contact_start: np.ndarray, contact_end: np.ndarray,
                  hand_used: np.ndarray) -> np.ndarray:
    """[N, 2] int (IDLE / READY / GRASP) of each hand at ``step`` [N]; ``hand_used`` [N, 2]."""
    before, carry, _ = phase_masks(step, contact_start, contact_end)
    state = np.where(before, READY, np.where(carry, GRASP, IDLE))[:, None]
    return np.where(hand_used, state, IDLE).astype(np.int64)


def future_contacts(step: np.ndarray, contact_start: np.ndarray, contact_end: np.ndarray,
                    hand_used: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """[N, K, 2] float32: 1 where a hand should hold the object ``offsets`` [K] steps ahead
    (the oracle's future contact schedule; the paper: 10 offsets 0.1 s apart)."""
    ahead = step[:, None] + np.asarray(offsets)[None]  # [N, K]
    holding = (ahead >= contact_start[:, None]) & (ahead < contact_end[:, None])
    return (holding[:, :, None] & hand_used[:, None, :]).astype(np.float32)


def one_hot_commands(commands: np.ndarray) -> np.ndarray:
    """[N, 2 * 3] float32 one-hot of ``hand_commands`` (L's three states, then R's)."""
    return np.eye(3, dtype=np.float32)[commands].reshape(len(commands), -1)
