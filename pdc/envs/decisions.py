"""One decision held for several control steps (``action_repeat``): the loop over a VecEnv-like
single step, summing what the decision earned (docs/tabletop.md).

``held_step(step, actions, k)`` calls ``step`` (one control step returning the VecEnv tuple with
``reward_terms``, ``metrics``, ``final_obs`` and ``episode_metrics`` in its info) ``k`` times. An
env's reward and terms are summed up to the step its episode ended; from then on, within the
decision, its new episode gets the zero action (the prior's mean). The returned observation is
the last step's, ``final_obs`` the ending step's for an env that ended (every env's last step
otherwise), ``episode_metrics`` every ended episode (concatenated) and ``metrics`` the mean over
the steps.
"""

from __future__ import annotations

from typing import Callable

import torch


def held_step(step: Callable, actions, k: int):
    """``k`` control steps of ``step`` under one decision ``actions`` [N, act_dim]."""
    if k == 1:
        return step(actions)
    actions = torch.as_tensor(actions)
    ended = reward = terminated = truncated = final = None
    terms, metrics, episodes = {}, {}, {}
    for _ in range(k):
        a = actions if ended is None else torch.where(
            ended.to(actions.device).unsqueeze(-1), 0.0, actions)
        obs, r, te, tr, info = step(a)
        if ended is None:
            ended, terminated, truncated = (torch.zeros_like(te) for _ in range(3))
            reward, final = torch.zeros_like(r), info["final_obs"]
        keep = (~ended).to(r.dtype)
        reward = reward + r * keep
        for name, v in info["reward_terms"].items():
            terms[name] = terms.get(name, 0.0) + v * keep
        for name, v in info["metrics"].items():
            metrics[name] = metrics.get(name, 0.0) + v / k
        for name, v in info["episode_metrics"].items():
            episodes.setdefault(name, []).append(v)
        now = (te | tr) & ~ended
        terminated = torch.where(now, te, terminated)
        truncated = torch.where(now, tr, truncated)
        final = torch.where((~ended).unsqueeze(-1), info["final_obs"], final)
        ended = ended | now
    info = {"reward_terms": terms, "metrics": metrics, "final_obs": final,
            "episode_metrics": {n: torch.cat(v) for n, v in episodes.items()}}
    return obs, reward, terminated, truncated, info
