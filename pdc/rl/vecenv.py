"""The vectorised-environment contract the runner trains on.

All tensors are torch, batched over ``num_envs`` (N) rows, on one device:

  reset() -> obs                                      float32 [N, obs_dim]
  step(actions [N, act_dim]) -> (obs, reward, terminated, truncated, info)
      obs         float32 [N, obs_dim]  after the step; envs auto-reset, so rows of finished
                  envs already hold the NEW episode's first observation
      reward      float32 [N]           total (weighted) reward of the step
      terminated  bool [N]              the episode ended in a terminal state (fall, failure)
      truncated   bool [N]              the episode was cut (time limit, end of the motion clip)
                                        and would have gone on: PPO bootstraps V(final_obs)
      info        dict with
        "final_obs"     float32 [N, obs_dim]  last observation before the reset; required,
                                              valid where terminated | truncated
        "reward_terms"  dict name -> float [N]  each weighted reward term (they sum to reward);
                                              required, the runner logs each term's mean
        "metrics"       dict name -> float    optional per-step diagnostics, logged (mean)

Optional hooks, used when present:
  critic_obs_dim: int and get_critic_obs() -> [N, critic_obs_dim]   privileged critic input,
      read after reset() and after every step; then info["final_critic_obs"] is required too
  rng: torch.Generator | numpy.random.Generator   its state is saved in checkpoints
  state_dict() / load_state_dict(d)   the full env state (sim state, episode clocks, rng): with
      it a resumed run continues mid-episode bit-identically; without it a resumed run calls
      reset() and continues statistically (same iteration, samples, weights, optimiser)
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import torch


@runtime_checkable
class VecEnv(Protocol):
    num_envs: int
    obs_dim: int
    act_dim: int

    def reset(self) -> torch.Tensor:
        """Reset every env; the first observations [N, obs_dim]."""

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor,
                                                   torch.Tensor, dict[str, Any]]:
        """Advance every env one control step (see the module docstring)."""


def critic_obs_of(env: Any) -> torch.Tensor | None:
    """The env's privileged critic observation, or None where it has none."""
    if getattr(env, "critic_obs_dim", None):
        return env.get_critic_obs()
    return None
