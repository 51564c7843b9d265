"""What PPO needs from a policy: the actor-critic protocol.

Observations are ``[B, obs_dim]`` rows (``B`` = num_envs while acting, a minibatch while
updating). The policy is a Gaussian with a fixed, state-independent std ``action_std``; the
policy owns its observation normaliser so that a checkpointed model is a complete inference
policy. ``critic_obs`` is the optional privileged critic input (None: the critic reads ``obs``).

A recurrent policy (``pdc.models.visual.VisualActorCritic``) sets ``is_recurrent = True`` and
provides ``initial_hidden``, ``step`` and ``sequence`` instead of ``action_mean``; the runner then
trains it with ``pdc.rl.recurrent.RecurrentPPO``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch


@runtime_checkable
class ActorCritic(Protocol):
    is_recurrent: bool
    action_std: torch.Tensor  # [act_dim], fixed

    def action_mean(self, obs: torch.Tensor) -> torch.Tensor:
        """[B, obs_dim] -> [B, act_dim]; the deterministic (evaluation) action."""

    def value(self, obs: torch.Tensor, critic_obs: torch.Tensor | None = None) -> torch.Tensor:
        """[B, obs_dim] (and [B, critic_obs_dim]) -> [B] state value."""

    def update_normalizer(self, obs: torch.Tensor, critic_obs: torch.Tensor | None = None) -> None:
        """Fold a rollout's observations [..., dim] into the running statistics (or no-op)."""

    def parameters(self): ...

    def state_dict(self): ...

    def load_state_dict(self, state, strict: bool = True): ...
