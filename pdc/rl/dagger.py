"""Online DAgger: the student drives the env, the teacher labels every state it visits.

    collector = DaggerCollector(env)
    rollout, stats = collector.collect(horizon, student, teacher)
    # rollout.obs [T, N, obs_dim], rollout.labels [T, N, act_dim], rollout.first [T, N]

``student(obs) -> actions`` acts (its actions step the env, which auto-resets finished envs as
the VecEnv contract says); ``teacher(obs) -> labels`` is queried on the same observations and
never acts. ``first[t, i]`` marks the first step of an episode (env i was reset before step t),
for temporal terms over consecutive steps. The collector carries the next observation and the
episode clocks between calls; ``state_dict`` / ``load_state_dict`` checkpoint them.

Stats (means over the rollout): ``dagger/action_mse`` (student actions vs labels, per action
number), ``episode/length``, ``episode/count``, ``episode/terminated_frac`` (episodes that ended
this rollout), ``metrics/<name>`` (the env's ``info["metrics"]``); under torch.distributed
they pool every rank's rollout (``pdc.rl.distributed.sum_over_ranks``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

from pdc.rl import distributed

Policy = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class DaggerConfig:
    """The DAgger loop: rollouts, supervised updates, checkpoints (mini defaults)."""

    iterations: int = 40  # rollout + update rounds (a resumed run continues up to this)
    horizon: int = 32  # T, steps per env per rollout
    epochs: int = 4  # passes over each rollout
    minibatches: int = 4  # per epoch, split over envs (whole [T] sequences)
    lr: float = 5e-4  # Adam (PULSE's)
    lr_final: float = 0.0  # 0: the lr stays; > 0: linear from lr to this by the last iteration
    max_grad_norm: float = 1.0  # global grad-norm clip (<= 0: off)
    save_every: int = 10  # checkpoint every K iterations, and after the last
    keep_checkpoints: int = 2
    seed: int = 0  # the learner's generator: latent samples, minibatch shuffles
    progress: bool = True  # tqdm bar
    ema: float = 0.0  # > 0: the exported student is an exponential moving average of the
    # trained one's weights, updated after every iteration with this decay (0: the last weights)
    update_threads: int = 0  # torch intra-op threads for the update alone (0: as the process
    # has them); the simulator's threads idle meanwhile (runner.update_threads' twin)


@dataclass
class LabelledRollout:
    obs: torch.Tensor  # [T, N, obs_dim] what the student saw
    actions: torch.Tensor  # [T, N, act_dim] what the student did
    labels: torch.Tensor  # [T, N, act_dim] the teacher's action on the same observation
    first: torch.Tensor  # [T, N] bool, the first step of an episode


def linear_schedule(start: float, end: float, steps: int, step: int) -> float:
    """``start`` at step 0, linearly to ``end`` at ``steps``, ``end`` after (steps <= 0: end)."""
    if step >= steps:
        return end
    return start + (end - start) * max(step, 0) / steps


def env_minibatches(num_envs: int, minibatches: int, generator: torch.Generator
                    ) -> list[torch.Tensor]:
    """A shuffled split of the env indices into ``minibatches`` groups (whole sequences)."""
    perm = torch.randperm(num_envs, generator=generator)
    return [c for c in perm.chunk(max(1, min(minibatches, num_envs))) if len(c)]


class DaggerCollector:
    def __init__(self, env):
        self.env = env
        n = env.num_envs
        self.obs: torch.Tensor | None = None
        self.first = torch.ones(n, dtype=torch.bool)
        self.ep_length = torch.zeros(n, dtype=torch.long)

    @torch.no_grad()
    def collect(self, horizon: int, student: Policy, teacher: Policy
                ) -> tuple[LabelledRollout, dict[str, float]]:
        if self.obs is None:
            self.obs = self.env.reset()
            self.first[:] = True
            self.ep_length[:] = 0
        obs_t, act_t, lab_t, first_t = [], [], [], []
        metric_sums: dict[str, float] = {}
        lengths, n_episodes, n_terminated = 0.0, 0, 0
        for _ in range(horizon):
            obs = self.obs
            actions = student(obs)
            labels = teacher(obs)
            obs_t.append(obs)
            act_t.append(actions)
            lab_t.append(labels)
            first_t.append(self.first.clone())
            self.obs, _, terminated, truncated, info = self.env.step(actions)
            for name, value in info.get("metrics", {}).items():
                metric_sums[name] = metric_sums.get(name, 0.0) + float(value)
            done = (terminated | truncated).cpu()
            self.ep_length += 1
            n_episodes += int(done.sum())
            n_terminated += int(terminated.cpu().sum())
            lengths += float(self.ep_length[done].sum())
            self.ep_length[done] = 0
            self.first = done.clone()
        obs = torch.stack(obs_t)  # on the env's device, and the episode starts beside it
        rollout = LabelledRollout(obs, torch.stack(act_t).float(), torch.stack(lab_t).float(),
                                  torch.stack(first_t).to(obs.device))
        acc = {  # name -> (sum, count), pooled over ranks
            "dagger/action_mse": (float((rollout.actions - rollout.labels).square().mean()), 1),
            "episode/length": (lengths, n_episodes), "episode/count": (float(n_episodes), 1),
            "episode/terminated_frac": (n_terminated, n_episodes)}
        acc.update({f"metrics/{k}": (v, horizon) for k, v in metric_sums.items()})
        acc = distributed.sum_over_ranks(acc)
        stats = {k: (s if k == "episode/count" else s / c if c else math.nan)
                 for k, (s, c) in acc.items()}
        return rollout, stats

    def state_dict(self) -> dict:
        return {"obs": self.obs, "first": self.first, "ep_length": self.ep_length}

    def load_state_dict(self, d: dict) -> None:
        self.obs, self.first, self.ep_length = d["obs"], d["first"], d["ep_length"]
