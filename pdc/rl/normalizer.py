"""Running mean / variance observation normaliser (Chan et al. parallel update).

Statistics live in float64 buffers, so they travel in the module's ``state_dict`` (and so in
every checkpoint). ``update`` is called by the learner once per rollout, never inside
``forward``: the normaliser is frozen while a rollout is collected and optimised. Under
torch.distributed (``pdc.rl.distributed``) ``update`` folds in the batch moments of every rank
together (an all-reduce: every rank must call it), so all ranks keep identical statistics, the
ones one process would hold after seeing every rank's rows.
"""

from __future__ import annotations

import torch
from torch import nn

from pdc.rl import distributed


class RunningNorm(nn.Module):
    """``y = clip((x - mean) / sqrt(var + eps), -clip, clip)`` over the last axis.

    mean, var: [dim] population statistics of every row passed to ``update`` so far. ``eps``
    (rl_games' 1e-5, as PHC) floors the std at ~3e-3: with 1e-8 a near-constant dimension (a
    hand contact force that is almost always zero) turns float noise into +-clip spikes.
    """

    def __init__(self, dim: int, clip: float = 5.0, eps: float = 1e-5):
        super().__init__()
        self.clip = float(clip)
        self.eps = float(eps)
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Fold a batch ``x`` [..., dim] (every rank's, under torch.distributed) into the
        statistics."""
        x = x.reshape(-1, self.mean.shape[0]).to(torch.float64)
        n, b_mean, b_var = distributed.moments(x)  # every rank's rows together
        if n == 0:
            return
        total = self.count + n
        delta = b_mean - self.mean
        m2 = self.var * self.count + b_var * n + delta.square() * self.count * n / total
        self.mean.add_(delta * n / total)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean = self.mean.to(x.dtype)
        std = torch.sqrt(self.var + self.eps).to(x.dtype)
        return ((x - mean) / std).clamp(-self.clip, self.clip)
