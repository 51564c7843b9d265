"""Per-episode results of the tabletop task: success, E_pos, by hand (docs/tabletop.md).

An episode **succeeds** when the commanded hand(s) pick the object up (it rises ``lift_height``
above its start while every used hand touches it, between contact start and end), it comes
within ``success_distance`` of the marker while carried, and it is put down: the episode runs to
its end (no termination) with no hand touching the object at the last step. **E_pos** is the
mean object-to-marker distance (mm) over the carrying steps after the pick-up (NaN when it was
never picked up).
"""

from __future__ import annotations

import numpy as np
import torch

from pdc.envs.tabletop_terms import correct_touch, mean_used, picked_up

HAND_GROUPS = ("left", "right", "both")


def hand_group(hand_used: np.ndarray) -> np.ndarray:
    """[K] str: 'left', 'right' or 'both' for hand flags [K, 2] (L, R)."""
    return np.where(hand_used.all(1), "both", np.where(hand_used[:, 0], "left", "right"))


class TrackerState:
    """Checkpointing of a tracker: every array named in ``_KEYS``."""

    _KEYS: tuple[str, ...] = ()

    def state_dict(self) -> dict:
        return {k: torch.from_numpy(np.array(getattr(self, k))) for k in self._KEYS}

    def load_state_dict(self, d: dict) -> None:
        for k in self._KEYS:
            getattr(self, k)[...] = np.asarray(d[k])


class EpisodeTracker(TrackerState):
    """Accumulates each env's episode; ``finish`` returns the finished ones' results."""

    _KEYS = ("picked", "reached", "epos_sum", "epos_n", "start_z", "pregrasp_dist",
             "min_pregrasp_dist", "last_touch")

    def __init__(self, num_envs: int):
        n = num_envs
        self.picked = np.zeros(n, bool)
        self.reached = np.zeros(n, bool)
        self.epos_sum = np.zeros(n)
        self.epos_n = np.zeros(n, np.int64)
        self.start_z = np.zeros(n)
        self.pregrasp_dist = np.full(n, np.nan)  # mean used-hand distance at contact start
        self.min_pregrasp_dist = np.full(n, np.inf)
        self.last_touch = np.zeros(n, bool)
        self.records: list[dict] | None = None  # a list: keep every finished episode (eval)

    def start(self, ids: np.ndarray, start_z: np.ndarray) -> None:
        self.picked[ids] = self.reached[ids] = self.last_touch[ids] = False
        self.epos_sum[ids], self.epos_n[ids] = 0.0, 0
        self.start_z[ids] = start_z
        self.pregrasp_dist[ids] = np.nan
        self.min_pregrasp_dist[ids] = np.inf

    def update(self, ctx: dict, t: np.ndarray, contact_start: int, lift_height: float,
               success_distance: float) -> None:
        carry, used = ctx["carry"], ctx["hand_used"]
        self.picked |= picked_up(carry, correct_touch(ctx["touch"], used),
                                 ctx["obj_pos"][:, 2] - self.start_z, lift_height)
        dist = np.linalg.norm(ctx["obj_pos"] - ctx["target_pos"], axis=-1)
        track = carry & self.picked
        self.epos_sum += np.where(track, dist, 0.0)
        self.epos_n += track
        self.reached |= track & (dist < success_distance)
        hand = mean_used(ctx["hand_dist"], used)
        self.min_pregrasp_dist = np.where(ctx["before"], np.minimum(self.min_pregrasp_dist,
                                                                    hand), self.min_pregrasp_dist)
        at_start = (t == contact_start) | (ctx["before"] & np.isnan(self.pregrasp_dist))
        self.pregrasp_dist = np.where(at_start, hand, self.pregrasp_dist)
        self.last_touch = ctx["touch"].any(axis=1)

    def finish(self, ids: np.ndarray, truncated: np.ndarray, hand_used: np.ndarray,
               objects: np.ndarray | None = None) -> dict[str, torch.Tensor]:
        """Results [K] of the episodes of envs ``ids`` that just ended (``truncated`` [K]: ran
        to the end): success, picked, reached, released, epos_mm (NaN: never picked up),
        pregrasp_distance_m; also ``success_<left|right|both>`` (NaN for the other groups)."""
        released = truncated & ~self.last_touch[ids]
        success = self.picked[ids] & self.reached[ids] & released
        epos = np.where(self.epos_n[ids] > 0, 1000 * self.epos_sum[ids]
                        / np.maximum(self.epos_n[ids], 1), np.nan)
        out = {"success": success, "picked": self.picked[ids], "reached": self.reached[ids],
               "released": released, "epos_mm": epos,
               "pregrasp_distance_m": self.pregrasp_dist[ids],
               "min_pregrasp_distance_m": np.where(np.isfinite(self.min_pregrasp_dist[ids]),
                                                   self.min_pregrasp_dist[ids], np.nan)}
        groups = hand_group(hand_used)
        for g in HAND_GROUPS:
            out[f"success_{g}"] = np.where(groups == g, success, np.nan)
        if self.records is not None:
            for i in range(len(ids)):
                self.records.append({**{k: float(v[i]) for k, v in out.items()},
                                     "env": int(ids[i]), "hands": str(groups[i]),
                                     "object": "" if objects is None else str(objects[i])})
        return {k: torch.as_tensor(np.asarray(v, dtype=np.float32)) for k, v in out.items()}
