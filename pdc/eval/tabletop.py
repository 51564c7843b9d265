"""Tabletop metrics (the paper's): success, E_pos, success by hand and per object, over a fixed
number of episodes per env with a deterministic policy (definitions: ``envs/tabletop_episodes``).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Callable

import numpy as np
import torch

from pdc.envs.tabletop_episodes import HAND_GROUPS


def _finite_stat(values, stat) -> float:
    """``stat`` of the finite ``values`` (NaN when there are none)."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=np.float64)
    return float(stat(v)) if v.size else float("nan")


def _mean(values) -> float:
    return _finite_stat(values, np.mean)


def _median(values) -> float:
    return _finite_stat(values, np.median)


def summarize(records: list[dict]) -> dict:
    """Summary metrics of per-episode records (``EpisodeTracker.records``)."""
    out = {"episodes": len(records),
           "success_rate": _mean(r["success"] for r in records),
           "pick_rate": _mean(r["picked"] for r in records),
           "epos_mm": _mean(r["epos_mm"] for r in records),
           "pregrasp_distance_m": _mean(r["pregrasp_distance_m"] for r in records),
           "pregrasp_distance_median_m": _median(r["pregrasp_distance_m"] for r in records),
           "min_pregrasp_distance_m": _mean(r["min_pregrasp_distance_m"] for r in records)}
    for g in HAND_GROUPS:
        group = [r for r in records if r["hands"] == g]
        out[f"success_{g}"] = _mean(r["success"] for r in group)
        out[f"episodes_{g}"] = len(group)
        # which hand the policy learned to bring: a mini run may learn one (docs/tabletop.md)
        out[f"pregrasp_distance_{g}_m"] = _mean(r["pregrasp_distance_m"] for r in group)
    per_object = defaultdict(list)
    for r in records:
        per_object[r["object"]].append(r)
    out["per_object"] = {name: {"episodes": len(rs), "success_rate": _mean(r["success"] for r in rs),
                                "pick_rate": _mean(r["picked"] for r in rs),
                                "epos_mm": _mean(r["epos_mm"] for r in rs),
                                "pregrasp_distance_m": _mean(r["pregrasp_distance_m"]
                                                             for r in rs),
                                "pregrasp_distance_median_m": _median(r["pregrasp_distance_m"]
                                                                      for r in rs)}
                         for name, rs in sorted(per_object.items())}
    return out


class RecurrentPolicy:
    """A recurrent model's deterministic action with its hidden state carried between calls
    (``model.step(obs, hidden) -> (mean, hidden)``, ``model.initial_hidden(n)``), zeroed where
    ``reset`` says an episode ended."""

    def __init__(self, model, num_envs: int):
        self.model = model
        self.hidden = model.initial_hidden(num_envs)

    def __call__(self, obs) -> torch.Tensor:
        with torch.no_grad():
            mean, self.hidden = self.model.step(obs, self.hidden)
        return mean

    def reset(self, done: torch.Tensor) -> None:
        self.hidden = torch.where(done[:, None], torch.zeros_like(self.hidden), self.hidden)


def evaluate_tabletop(env, policy: Callable[[torch.Tensor], torch.Tensor], rounds: int = 2,
                      seed: int = 0) -> dict:
    """``rounds`` episodes per env with ``policy`` from a fixed seed (``run_episodes``);
    ``{"summary": ..., "episodes": [records]}``."""
    kept = run_episodes(env, policy, rounds, seed)
    return {"summary": summarize(kept), "episodes": kept}


def run_episodes(env, policy: Callable[[torch.Tensor], torch.Tensor], rounds: int = 2,
                 seed: int = 0) -> list[dict]:
    """``rounds`` episodes per env (``rounds * num_envs`` in all) with ``policy`` (obs ->
    actions, no noise) from a fixed seed: each round resets every env and keeps each env's
    first finished record of ``env.tracker``, so short (failed) episodes are not over-counted.
    The env's own generator(s) are put back after (an env with ``reseed``, the
    ``MultiSceneEnv``, reseeds each scene). A policy with memory (``RecurrentPolicy``) has
    ``reset(done [N] bool)`` called at every env reset and after every step. An env's start
    curriculum (``start_progress``) is off meanwhile: the episodes are the full task's."""
    if hasattr(env, "reseed"):
        original = env.reseed(seed)
        restore = lambda: env.restore_rngs(original)  # noqa: E731
    else:
        original = env.rng
        env.rng = np.random.default_rng(seed)
        restore = lambda: setattr(env, "rng", original)  # noqa: E731
    tracker = env.tracker
    kept: list[dict] = []
    progress = getattr(env, "start_progress", None)
    if progress is not None:  # evaluate on the full task, not a start curriculum's pool
        env.set_progress(None)
    try:
        for _ in range(rounds):
            tracker.records = []
            obs = env.reset()
            reset = getattr(policy, "reset", None)
            if reset is not None:
                reset(torch.ones(env.num_envs, dtype=torch.bool))
            seen = np.zeros(env.num_envs, bool)
            while not seen.all():
                with torch.no_grad():
                    obs, _, terminated, truncated, _ = env.step(policy(obs))
                if reset is not None:
                    reset(terminated | truncated)
                for r in tracker.records:
                    if not seen[r["env"]]:
                        seen[r["env"]] = True
                        kept.append(r)
                tracker.records = []
    finally:
        tracker.records = None
        restore()
        if progress is not None:
            env.set_progress(progress)
    return kept
