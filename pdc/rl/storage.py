"""Rollout storage: named ``[T, N, ...]`` tensors, T = horizon, N = num_envs.

Fields are allocated on the first ``add`` with the dtype and trailing shape of the tensors
given, so uint8 image observations stay uint8 (4x smaller than float). Fields written by PPO:

  obs [T, N, obs_dim]      observation the action was taken from
  critic_obs [T, N, c]     optional privileged critic input
  actions [T, N, act_dim]  sampled actions
  log_probs [T, N]         log pi_old(a|s) at collection time
  values [T, N]            V_old(s) at collection time
  rewards [T, N]           reward, already bootstrapped on time-outs (see ppo.bootstrap_timeouts)
  dones [T, N] bool        terminated | truncated: the episode ended after this step
  returns, advantages [T, N]   filled by ``PPO.compute_returns``

Two minibatch orders: ``minibatches`` shuffles all T*N samples (feed-forward policies);
``sequence_minibatches`` splits the envs and keeps whole [T, B] sequences, which is what a
recurrent policy needs (it will also store each env's hidden state at the rollout start,
``hidden_states [N, ...]``, and reset it where ``dones`` is set).
"""

from __future__ import annotations

from collections.abc import Iterator

import torch


class RolloutStorage:
    def __init__(self, horizon: int, num_envs: int, device: str | torch.device = "cpu"):
        self.horizon, self.num_envs, self.device = horizon, num_envs, torch.device(device)
        self.data: dict[str, torch.Tensor] = {}
        self.step = 0

    @property
    def full(self) -> bool:
        return self.step == self.horizon

    def add(self, fields: dict[str, torch.Tensor]) -> None:
        """Write one time step: each value is [N, ...]."""
        if self.full:
            raise RuntimeError("rollout storage is full; call clear() after the update")
        for name, value in fields.items():
            if value.shape[0] != self.num_envs:
                raise ValueError(f"{name}: leading dim {value.shape[0]} != num_envs {self.num_envs}")
            if name not in self.data:
                self.data[name] = torch.zeros((self.horizon, *value.shape), dtype=value.dtype,
                                              device=self.device)
            self.data[name][self.step] = value.to(self.device)
        self.step += 1

    def clear(self) -> None:
        self.step = 0

    def __getitem__(self, name: str) -> torch.Tensor:
        return self.data[name]

    def __setitem__(self, name: str, value: torch.Tensor) -> None:
        self.data[name] = value

    def __contains__(self, name: str) -> bool:
        return name in self.data

    def minibatches(self, num_minibatches: int, generator: torch.Generator) -> Iterator[dict]:
        """Shuffled minibatches of flattened samples: each field [B, ...], B = T*N / num."""
        total = self.horizon * self.num_envs
        size = total // num_minibatches
        if size == 0:
            raise ValueError(f"{num_minibatches} minibatches > {total} samples")
        flat = {k: v.reshape(total, *v.shape[2:]) for k, v in self.data.items()}
        perm = torch.randperm(total, generator=generator).to(self.device)
        for i in range(num_minibatches):
            idx = perm[i * size:(i + 1) * size]
            yield {k: v[idx] for k, v in flat.items()}

    def sequence_minibatches(self, num_minibatches: int,
                             generator: torch.Generator) -> Iterator[dict]:
        """Minibatches of whole env sequences: each field [T, B, ...], B = N / num."""
        size = self.num_envs // num_minibatches
        if size == 0:
            raise ValueError(f"{num_minibatches} minibatches > {self.num_envs} envs")
        perm = torch.randperm(self.num_envs, generator=generator).to(self.device)
        for i in range(num_minibatches):
            idx = perm[i * size:(i + 1) * size]
            yield {k: v[:, idx] for k, v in self.data.items()}
