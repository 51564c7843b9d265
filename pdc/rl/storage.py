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

A dict observation (the image policy's ``{"image": uint8, "proprio": float32}``) is stored
flat, one field per key: ``obs/image [T, N, ...] uint8``, ``obs/proprio [T, N, P]``; reading
``storage["obs"]`` and every minibatch rebuild the dict.

Three minibatch orders: ``minibatches`` shuffles all T*N samples (feed-forward policies);
``sequence_minibatches`` splits the envs and keeps whole [T, B] sequences;
``chunk_minibatches`` cuts each env's rollout into chunks of ``seq_len`` steps and shuffles the
(chunk, env) sequences, for truncated BPTT (pdc.rl.recurrent, which keeps the hidden state at
each chunk start beside the storage).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import torch

Obs = Any  # torch.Tensor [N, ...] or dict[str, torch.Tensor [N, ...]]


def map_obs(fn: Callable[[torch.Tensor], torch.Tensor], obs: Obs) -> Obs:
    """``fn`` applied to a tensor observation, or to each value of a dict observation."""
    if isinstance(obs, dict):
        return {k: fn(v) for k, v in obs.items()}
    return fn(obs)


def flatten_fields(fields: dict[str, Obs]) -> dict[str, torch.Tensor]:
    """Dict values become ``name/key`` fields: {"obs": {"image": x}} -> {"obs/image": x}."""
    flat: dict[str, torch.Tensor] = {}
    for name, value in fields.items():
        if isinstance(value, dict):
            flat.update({f"{name}/{k}": v for k, v in value.items()})
        else:
            flat[name] = value
    return flat


def nest_fields(flat: dict[str, torch.Tensor]) -> dict[str, Obs]:
    """The inverse of ``flatten_fields``: ``name/key`` fields regrouped into dicts."""
    out: dict[str, Obs] = {}
    for key, value in flat.items():
        name, sep, sub = key.partition("/")
        if sep:
            out.setdefault(name, {})[sub] = value
        else:
            out[key] = value
    return out


class RolloutStorage:
    def __init__(self, horizon: int, num_envs: int, device: str | torch.device = "cpu"):
        self.horizon, self.num_envs, self.device = horizon, num_envs, torch.device(device)
        self.data: dict[str, torch.Tensor] = {}
        self.step = 0

    @property
    def full(self) -> bool:
        return self.step == self.horizon

    def add(self, fields: dict[str, Obs]) -> None:
        """Write one time step: each value is [N, ...] (or a dict of them, stored flat)."""
        if self.full:
            raise RuntimeError("rollout storage is full; call clear() after the update")
        for name, value in flatten_fields(fields).items():
            if value.shape[0] != self.num_envs:
                raise ValueError(f"{name}: leading dim {value.shape[0]} != num_envs {self.num_envs}")
            if name not in self.data:
                self.data[name] = torch.zeros((self.horizon, *value.shape), dtype=value.dtype,
                                              device=self.device)
            self.data[name][self.step] = value.to(self.device)
        self.step += 1

    def clear(self) -> None:
        self.step = 0

    def __getitem__(self, name: str) -> Obs:
        """The field [T, N, ...], or the dict of a dict field's keys."""
        if name in self.data:
            return self.data[name]
        sub = {k.partition("/")[2]: v for k, v in self.data.items() if k.startswith(name + "/")}
        if not sub:
            raise KeyError(name)
        return sub

    def __setitem__(self, name: str, value: torch.Tensor) -> None:
        self.data[name] = value

    def __contains__(self, name: str) -> bool:
        return name in self.data or any(k.startswith(name + "/") for k in self.data)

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
            yield nest_fields({k: v[idx] for k, v in flat.items()})

    def sequence_minibatches(self, num_minibatches: int,
                             generator: torch.Generator) -> Iterator[dict]:
        """Minibatches of whole env sequences: each field [T, B, ...], B = N / num."""
        size = self.num_envs // num_minibatches
        if size == 0:
            raise ValueError(f"{num_minibatches} minibatches > {self.num_envs} envs")
        perm = torch.randperm(self.num_envs, generator=generator).to(self.device)
        for i in range(num_minibatches):
            idx = perm[i * size:(i + 1) * size]
            yield nest_fields({k: v[:, idx] for k, v in self.data.items()})

    def chunk_minibatches(self, seq_len: int, num_minibatches: int, generator: torch.Generator,
                          steps: dict[str, torch.Tensor] | None = None,
                          chunks: dict[str, torch.Tensor] | None = None) -> Iterator[dict]:
        """Minibatches of shuffled chunks: each env's T steps cut into C = T / seq_len chunks,
        the C*N (chunk, env) sequences shuffled and split ``num_minibatches`` ways.

        Each stored field, and each of ``steps`` (extra [T, N, ...] tensors), comes as
        [seq_len, B, ...] with B = C*N / num_minibatches; each of ``chunks`` ([C, N, ...]: one
        value per chunk, e.g. the hidden state at its first step) as [B, ...].
        """
        if self.horizon % seq_len:
            raise ValueError(f"horizon {self.horizon} is not a multiple of seq_len {seq_len}")
        n_chunks = self.horizon // seq_len
        total = n_chunks * self.num_envs
        size = total // num_minibatches
        if size == 0:
            raise ValueError(f"{num_minibatches} minibatches > {total} chunks")
        per_step = {**self.data, **(steps or {})}
        perm = torch.randperm(total, generator=generator).to(self.device)
        for i in range(num_minibatches):
            idx = perm[i * size:(i + 1) * size]
            c, n = idx // self.num_envs, idx % self.num_envs
            # v viewed [C, L, N, ...]; indexing dims 0 and 2 gives [B, L, ...] -> [L, B, ...]
            mb = {k: v.view(n_chunks, seq_len, *v.shape[1:])[c, :, n].transpose(0, 1)
                  for k, v in per_step.items()}
            mb.update({k: v[c, n] for k, v in (chunks or {}).items()})
            yield nest_fields(mb)
