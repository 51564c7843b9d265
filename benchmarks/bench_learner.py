"""Learner throughput of recurrent PPO on the image policy: samples per second of the update
(epochs x minibatches of truncated-BPTT chunks) and of acting (the rollout's forward passes),
for the mini network (MLP 256, 256) and the paper's (MLP 2048, 2048, 1024, 1024, 512, 512, for
the actor and the critic), in one run. Data are synthetic but shaped as the tabletop task's:
uint8 stereo 80x80 images, proprio 868, privileged critic obs 1421, act dim 48 (the latent).

    python benchmarks/bench_learner.py [--envs 16] [--steps 32] [--epochs 1] [--minibatches 4]
        [--seq-len 16] [--modality stereo] [--size 80] [--threads 1]

The last line is JSON: per network ``update_samples_per_s`` (epochs x steps x envs / update
time), ``act_samples_per_s``, ``params``; ``paper_vs_mini`` (the ratio of update rates measured
in this run) and the storage ``bytes_per_sample``. One torch thread by default: on a shared
2-core machine two threads ran 15x slower here (a parallel region waits for a descheduled
thread).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import torch

from pdc.models.visual import VisualActorCritic, VisualPolicyConfig
from pdc.rl.config import PPOConfig
from pdc.rl.recurrent import RecurrentPPO, bytes_per_sample

PROPRIO, CRITIC, ACT = 868, 1421, 48
PAPER_MLP = (2048, 2048, 1024, 1024, 512, 512)


def synthetic_obs(cfg: VisualPolicyConfig, n: int, g: torch.Generator) -> dict:
    return {"image": torch.randint(0, 256, (n, *cfg.image_shape()), generator=g,
                                   dtype=torch.uint8),
            "proprio": torch.randn(n, PROPRIO, generator=g)}


def fill(ppo: RecurrentPPO, cfg: VisualPolicyConfig, envs: int, steps: int,
         g: torch.Generator) -> float:
    """One synthetic rollout (some episodes end) through act / process_step; seconds acting."""
    acting = 0.0
    for _ in range(steps):
        obs, cobs = synthetic_obs(cfg, envs, g), torch.randn(envs, CRITIC, generator=g)
        t = time.perf_counter()
        ppo.act(obs, cobs)
        acting += time.perf_counter() - t
        done = torch.rand(envs, generator=g) < 0.05
        ppo.process_step(torch.randn(envs, generator=g), done, torch.zeros_like(done))
    ppo.compute_returns(synthetic_obs(cfg, envs, g), torch.randn(envs, CRITIC, generator=g))
    return acting


def measure(mlp_hidden: tuple[int, ...], args) -> dict:
    cfg = VisualPolicyConfig(modality=args.modality, image_size=args.size,
                             mlp_hidden=mlp_hidden, critic_hidden=mlp_hidden)
    ppo_cfg = PPOConfig(horizon=args.steps, seq_len=args.seq_len, epochs=args.epochs,
                        minibatches=args.minibatches, action_sigma=0.36)
    model = VisualActorCritic.from_configs(PROPRIO, ACT, cfg, ppo_cfg, CRITIC,
                                           torch.Generator().manual_seed(0))
    ppo = RecurrentPPO(model, ppo_cfg, args.envs, torch.Generator().manual_seed(1))
    g = torch.Generator().manual_seed(2)
    with torch.no_grad():  # warm-up (kernel selection) outside the timings
        model.step(synthetic_obs(cfg, args.envs, g), model.initial_hidden(args.envs))
    acting = fill(ppo, cfg, args.envs, args.steps, g)
    t = time.perf_counter()
    ppo.update()
    update = time.perf_counter() - t
    samples = args.steps * args.envs
    return {"update_samples_per_s": args.epochs * samples / update,
            "act_samples_per_s": samples / acting, "update_s": update,
            "params": sum(p.numel() for p in model.parameters())}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--steps", type=int, default=32, help="horizon T")
    p.add_argument("--epochs", type=int, default=1)
    p.add_argument("--minibatches", type=int, default=4)
    p.add_argument("--seq-len", type=int, default=16)
    p.add_argument("--modality", default="stereo")
    p.add_argument("--size", type=int, default=80)
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads (0: torch's default; more than the free cores stalls)")
    args = p.parse_args()
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    cfg = VisualPolicyConfig(modality=args.modality, image_size=args.size)
    per_sample = bytes_per_sample(synthetic_obs(cfg, 1, torch.Generator()), CRITIC, ACT,
                                  cfg.gru_hidden, args.seq_len)
    result = {"modality": args.modality, "size": args.size, "envs": args.envs,
              "steps": args.steps, "epochs": args.epochs, "minibatches": args.minibatches,
              "seq_len": args.seq_len, "threads": torch.get_num_threads(),
              "cpus": os.cpu_count(), "bytes_per_sample": per_sample}
    for name, hidden in (("mini", VisualPolicyConfig().mlp_hidden), ("paper", PAPER_MLP)):
        r = measure(hidden, args)
        result[name] = {k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}
        print(f"{name} (MLP {', '.join(map(str, hidden))}; {r['params'] / 1e6:.2f} M params): "
              f"update {r['update_samples_per_s']:.0f} samples/s ({r['update_s']:.2f} s for "
              f"{args.epochs} x {args.minibatches} minibatches), acting "
              f"{r['act_samples_per_s']:.0f} samples/s")
    result["paper_vs_mini"] = round(result["paper"]["update_samples_per_s"]
                                    / result["mini"]["update_samples_per_s"], 4)
    print(f"paper / mini update rate: {result['paper_vs_mini']:.3f}; storage "
          f"{per_sample:.0f} B per sample")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
