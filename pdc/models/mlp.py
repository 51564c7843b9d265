"""MLP actor-critic with a fixed action std (PHC-X imitator policy, state-only tasks).

actor:  obs [B, obs_dim] --norm--> MLP(actor_hidden) --> mean [B, act_dim]
critic: (critic_obs or obs) --norm--> MLP(critic_hidden) --> value [B]
The std is a buffer (saved, never learned): ``action_sigma`` from the PPO config.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from pdc.rl.config import MLPConfig, PPOConfig
from pdc.rl.normalizer import RunningNorm

ACTIVATIONS = {"silu": nn.SiLU, "elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int, activation: str,
        out_gain: float, generator: torch.Generator | None) -> nn.Sequential:
    """Linear layers with orthogonal init (gain sqrt 2 hidden, ``out_gain`` last), zero bias."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"activation '{activation}': expected one of {sorted(ACTIVATIONS)}")
    dims = [in_dim, *hidden, out_dim]
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        lin = nn.Linear(a, b)
        last = i == len(dims) - 2
        nn.init.orthogonal_(lin.weight, gain=out_gain if last else math.sqrt(2.0),
                            generator=generator)
        nn.init.zeros_(lin.bias)
        layers.append(lin)
        if not last:
            layers.append(ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


class MLPActorCritic(nn.Module):
    is_recurrent = False

    def __init__(self, obs_dim: int, act_dim: int, cfg: MLPConfig, action_sigma: float,
                 normalize_obs: bool = True, obs_clip: float = 5.0,
                 critic_obs_dim: int | None = None, generator: torch.Generator | None = None):
        super().__init__()
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.critic_obs_dim = critic_obs_dim
        c_dim = critic_obs_dim or obs_dim
        self.actor = mlp(obs_dim, tuple(cfg.actor_hidden), act_dim, cfg.activation, 0.01, generator)
        self.critic = mlp(c_dim, tuple(cfg.critic_hidden), 1, cfg.activation, 1.0, generator)
        self.obs_norm = RunningNorm(obs_dim, obs_clip) if normalize_obs else nn.Identity()
        self.critic_norm = (RunningNorm(critic_obs_dim, obs_clip)
                            if normalize_obs and critic_obs_dim else None)
        self.register_buffer("action_std", torch.full((act_dim,), float(action_sigma)))

    @classmethod
    def from_configs(cls, obs_dim: int, act_dim: int, mlp_cfg: MLPConfig, ppo_cfg: PPOConfig,
                     critic_obs_dim: int | None = None,
                     generator: torch.Generator | None = None) -> "MLPActorCritic":
        return cls(obs_dim, act_dim, mlp_cfg, ppo_cfg.action_sigma, ppo_cfg.normalize_obs,
                   ppo_cfg.obs_clip, critic_obs_dim, generator)

    def action_mean(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor(self.obs_norm(obs))

    def value(self, obs: torch.Tensor, critic_obs: torch.Tensor | None = None) -> torch.Tensor:
        if self.critic_obs_dim:
            if critic_obs is None:
                raise ValueError("this critic reads privileged critic_obs; none was given")
            x = self.critic_norm(critic_obs) if self.critic_norm is not None else critic_obs
        else:
            x = self.obs_norm(obs)
        return self.critic(x).squeeze(-1)

    @torch.no_grad()
    def set_action_bias(self, bias: torch.Tensor) -> None:
        """Set the actor's output bias [act_dim]: the mean action before any training."""
        self.actor[-1].bias.copy_(bias)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic action (for export and evaluation)."""
        return self.action_mean(obs)

    @torch.no_grad()
    def update_normalizer(self, obs: torch.Tensor, critic_obs: torch.Tensor | None = None) -> None:
        if isinstance(self.obs_norm, RunningNorm):
            self.obs_norm.update(obs)
        if self.critic_norm is not None and critic_obs is not None:
            self.critic_norm.update(critic_obs)
