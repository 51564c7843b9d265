"""Run by tests/test_distributed.py, under ``torchrun --nproc-per-node=W`` or in one process:
the learners' updates on a fixed synthetic rollout of ``--envs`` envs in all, each rank taking
its share of the envs, so W ranks and one process see the same data.

    python -m torch.distributed.run --standalone --nproc-per-node=2 tests/distributed_worker.py OUT
    python tests/distributed_worker.py OUT          # the one-process reference

Writes ``OUT/rank<k>.pt`` (or ``OUT/single.pt``): the PPO policy's and the PULSE-X student's
state dicts after ``--iterations`` updates, and the PPO learning rate. PPO runs the imitator's
mini settings (params.yaml's MLP 256, 256, clip, lr, desired_kl) at imitator sizes (obs 2116,
act 153) with one minibatch per epoch: a minibatch is then the rank's whole rollout, and W
ranks' averaged gradient is one process's gradient over every env. The student's encoder sigma
starts at e^-20, so the latent noise each rank draws from its own generator is negligible.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from types import SimpleNamespace

import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pdc.config import from_dict, load_section  # noqa: E402
from pdc.models.mlp import MLPActorCritic  # noqa: E402
from pdc.models.pulse import Pulse, PulseConfig  # noqa: E402
from pdc.rl import distributed  # noqa: E402
from pdc.rl.dagger import LabelledRollout  # noqa: E402
from pdc.rl.ppo import PPO, gaussian_log_prob  # noqa: E402
from pdc.train.imitator import TrainImitatorConfig  # noqa: E402
from pdc.train.prior import DistillPriorConfig, PriorTrainer  # noqa: E402

OBS, ACT, PROPRIO = 2116, 153, 868  # the imitation env's observation and action sizes


def ppo_run(total: int, horizon: int, iterations: int) -> tuple[MLPActorCritic, float]:
    w, r = distributed.world_size(), distributed.rank()
    n = total // w
    rows = slice(r * n, (r + 1) * n)
    base = load_section(TrainImitatorConfig, "train_imitator", REPO / "params.yaml")
    cfg = from_dict(TrainImitatorConfig, {"ppo": {**_asdict(base.ppo), "horizon": horizon,
                                                  "epochs": 2, "minibatches": 1},
                                          "model": _asdict(base.model)})
    model = MLPActorCritic.from_configs(OBS, ACT, cfg.model, cfg.ppo,
                                        generator=torch.Generator().manual_seed(0))
    ppo = PPO(model, cfg.ppo, n, torch.Generator().manual_seed(distributed.rank_seed(0)))
    data = torch.Generator().manual_seed(123)  # the same rollouts on every rank
    std = model.action_std
    for _ in range(iterations):
        obs = 2.0 + 3.0 * torch.randn(horizon + 1, total, OBS, generator=data)
        noise = torch.randn(horizon, total, ACT, generator=data)
        rewards = torch.randn(horizon, total, generator=data)
        dones = torch.rand(horizon, total, generator=data) < 0.1
        with torch.no_grad():
            for t in range(horizon):
                mean = model.action_mean(obs[t, rows])
                actions = mean + std * noise[t, rows]
                ppo.storage.add({"obs": obs[t, rows], "actions": actions,
                                 "log_probs": gaussian_log_prob(actions, mean, std),
                                 "values": model.value(obs[t, rows]),
                                 "rewards": rewards[t, rows], "dones": dones[t, rows]})
        ppo.compute_returns(obs[horizon, rows])
        ppo.update()
    return model, ppo.lr


def dagger_run(total: int, horizon: int, iterations: int, folder: Path) -> Pulse:
    w, r = distributed.world_size(), distributed.rank()
    n = total // w
    rows = slice(r * n, (r + 1) * n)
    cfg = from_dict(DistillPriorConfig, {
        "model": {"latent_dim": 8, "encoder_hidden": [64], "decoder_hidden": [64],
                  "prior_hidden": [32], "log_sigma_min": -25.0, "encoder_log_sigma_init": -20.0},
        "dagger": {"horizon": horizon, "epochs": 2, "minibatches": 1}})
    model = Pulse(PROPRIO, OBS - PROPRIO, ACT, cfg.model, generator=torch.Generator().manual_seed(0))
    trainer = PriorTrainer(cfg, SimpleNamespace(num_envs=n), None, model, folder / f"dagger{r}",
                           {})
    data = torch.Generator().manual_seed(321)
    first = torch.zeros(horizon, total, dtype=torch.bool)
    first[0] = True  # as many consecutive pairs in every env (the smoothness term's count)
    for it in range(iterations):
        rollout = LabelledRollout(
            obs=(1.0 + 2.0 * torch.randn(horizon, total, OBS, generator=data))[:, rows],
            actions=torch.zeros(horizon, n, ACT),
            labels=torch.randn(horizon, total, ACT, generator=data)[:, rows],
            first=first[:, rows])
        trainer.update(rollout, kl_weight=0.01)
    return model


def _asdict(cfg) -> dict:
    import dataclasses
    return dataclasses.asdict(cfg)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("out", type=Path)
    p.add_argument("--envs", type=int, default=8, help="envs in all (divided among the ranks)")
    p.add_argument("--horizon", type=int, default=8)
    p.add_argument("--iterations", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(1)
    with distributed.process_group("gloo"):
        policy, lr = ppo_run(args.envs, args.horizon, args.iterations)
        student = dagger_run(args.envs, args.horizon, args.iterations, args.out)
        name = f"rank{distributed.rank()}" if distributed.active() else "single"
        args.out.mkdir(parents=True, exist_ok=True)
        torch.save({"policy": policy.state_dict(), "lr": lr, "student": student.state_dict()},
                   args.out / f"{name}.pt")


if __name__ == "__main__":
    main()
