"""Learning the state oracle from planned demonstrations (``plan_demos``; docs/plan.md).

Two levers, each off at 0 (then the oracle is pure PPO):

* **Behaviour cloning** (``bc_epochs`` > 0): before PPO's first iteration, the policy's mean
  action regresses the demonstrations' actions (mean squared error over every step of the kept
  demonstrations, Adam at ``bc_lr``, the observation normaliser fitted to their observations
  first). A run resumed from a checkpoint skips it (its weights are in the checkpoint).
* **The demonstrations' term in every PPO step** (``aug_coef`` > 0, DAPG's augmented gradient,
  Rajeswaran et al. 2018): each minibatch's loss adds ``aug_coef * aug_decay^k`` times the
  demonstrations' mean negative log-likelihood under the policy (``k`` the PPO iteration; a
  minibatch of ``aug_batch`` demonstration steps drawn from a generator seeded by the seed and
  ``k``, so a resumed run draws the same ones).

``only_picked`` keeps the demonstrations whose object was picked up (all, where none was).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pdc.plan.demos import load_dataset
from pdc.rl.checkpoint import latest_checkpoint
from pdc.rl.ppo import gaussian_log_prob

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoConfig:
    """The ``demos`` part of the ``train_oracle`` params."""

    bc_epochs: int = 0       # behaviour-cloning passes over the demonstrations before PPO
    bc_lr: float = 1e-3
    bc_batch: int = 256
    aug_coef: float = 0.0    # weight of the demonstrations' NLL in every PPO minibatch loss
    aug_decay: float = 0.98  # ... times this per PPO iteration
    aug_batch: int = 256     # demonstration steps per PPO minibatch
    only_picked: bool = True  # learn from the demonstrations that picked the object up

    @property
    def used(self) -> bool:
        return self.bc_epochs > 0 or self.aug_coef > 0


def demo_steps(path: Path, cfg: DemoConfig, obs_dim: int, act_dim: int
               ) -> tuple[torch.Tensor, torch.Tensor]:
    """(obs [T, obs_dim], actions [T, act_dim]) of the kept demonstrations of ``path``."""
    d = load_dataset(path)
    keep = np.ones(len(d["picked"]), bool)
    if cfg.only_picked and d["picked"].any():
        keep = d["picked"].astype(bool)
    rows = keep[d["episode"]]
    obs, actions = d["obs"][rows], d["actions"][rows]
    if obs.shape[1] != obs_dim or actions.shape[1] != act_dim:
        raise ValueError(f"{path}: demonstrations of {obs.shape[1]} observations and "
                         f"{actions.shape[1]} actions, the oracle has {obs_dim} and {act_dim} "
                         "(plan them with this train_oracle.env: `dvc repro plan_demos`)")
    log.info("demonstrations: %d of %d episodes, %d steps", int(keep.sum()), len(keep), len(obs))
    return torch.from_numpy(obs).float(), torch.from_numpy(actions).float()


def behaviour_clone(policy, obs: torch.Tensor, actions: torch.Tensor, cfg: DemoConfig,
                    generator: torch.Generator) -> list[float]:
    """Fit ``policy``'s mean action to ``actions`` (module docstring); the mean loss of each
    epoch."""
    policy.update_normalizer(obs)
    params = [p for n, p in policy.named_parameters() if not n.startswith("critic")]
    opt = torch.optim.Adam(params, lr=cfg.bc_lr)
    losses = []
    for _ in range(cfg.bc_epochs):
        order = torch.randperm(len(obs), generator=generator)
        total = 0.0
        for i in range(0, len(obs), cfg.bc_batch):
            idx = order[i:i + cfg.bc_batch]
            loss = (policy.action_mean(obs[idx]) - actions[idx]).square().sum(-1).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(obs))
    return losses


class DemoLoss:
    """DAPG's term (module docstring) as ``PPO.aux_loss``: called once per minibatch with the
    model, ``end_update`` once per update (it logs the weight and the last NLL)."""

    def __init__(self, obs: torch.Tensor, actions: torch.Tensor, cfg: DemoConfig, seed: int,
                 iteration: int = 0):
        self.obs, self.actions, self.cfg, self.seed = obs, actions, cfg, seed
        self.iteration = iteration  # PPO iterations done (a resumed run: the runner's)
        self._gen: torch.Generator | None = None
        self._nll = 0.0

    @property
    def weight(self) -> float:
        return self.cfg.aug_coef * self.cfg.aug_decay ** self.iteration

    def __call__(self, model) -> torch.Tensor:
        if self._gen is None:
            self._gen = torch.Generator().manual_seed(self.seed * 1_000_003 + self.iteration)
        idx = torch.randint(len(self.obs), (self.cfg.aug_batch,), generator=self._gen)
        mean = model.action_mean(self.obs[idx])
        nll = -gaussian_log_prob(self.actions[idx], mean, model.action_std).mean()
        self._nll = float(nll.detach())
        return self.weight * nll

    def end_update(self) -> dict[str, float]:
        out = {"demo_weight": self.weight, "demo_nll": self._nll}
        self.iteration += 1
        self._gen = None
        return out


def learn_from_demos(policy, path: Path, cfg: DemoConfig, env, seed: int, checkpoints: Path):
    """A training stage's use of the demonstrations of ``path`` for ``policy`` on ``env``
    (its ``obs_dim`` and ``act_dim``): behaviour cloning now where the run starts fresh (no
    checkpoint in ``checkpoints``), and the PPO hook that installs ``DemoLoss`` where
    ``aug_coef`` > 0. Returns (BC's figures for the details, ``prepare(runner)`` or None)."""
    obs, actions = demo_steps(Path(path), cfg, env.obs_dim, env.act_dim)
    figures = {}
    if cfg.bc_epochs and latest_checkpoint(checkpoints) is None:
        start = time.perf_counter()
        losses = behaviour_clone(policy, obs, actions, cfg, torch.Generator().manual_seed(seed))
        figures = {"bc_loss_first": losses[0], "bc_loss_last": losses[-1], "bc_steps": len(obs),
                   "bc_seconds": round(time.perf_counter() - start, 1)}
        log.info("behaviour cloning: %d epochs over %d steps, loss %.3f -> %.3f",
                 cfg.bc_epochs, len(obs), losses[0], losses[-1])

    def prepare(runner) -> None:
        runner.ppo.aux_loss = DemoLoss(obs, actions, cfg, seed, runner.iteration)
    return figures, (prepare if cfg.aug_coef > 0 else None)
