"""The KL probe on a state oracle's checkpoint: how far one update moves the policy at each
learning rate (``pdc.rl.kl_probe``; docs/rl.md, docs/experiments/lr-floor.md).

    python -m pdc.tools.kl_probe checkpoints/tabletop_state_cpu [--lrs 0,1e-6,1e-5,1e-4]

The checkpoint (a file, or a folder: its newest) is resumed as training would resume it: its
env state, observations, exploration noise and the std its schedule gives the next
iteration; one rollout is collected, then the same update runs once per rate from the same
state, the rate held fixed. The inputs are the checkpoint's own (its config) unless named.
Printed per rate, and as one JSON line last: the update's mean approximate KL, clip fraction
and policy / critic gradient norms, the lr the checkpoint's adaptive rule held, and the rate
that would reach the run's ``desired_kl`` (log-log between the probed rates; null where they
do not bracket it); and the critic's explained variance on the collected rollout
(``explained_variance``: 1 - Var(returns - values) / Var(returns)).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

import torch

from pdc.config import from_dict
from pdc.rl.checkpoint import latest_checkpoint, load_checkpoint
from pdc.rl.kl_probe import explained_variance, kl_by_lr, lr_for_kl
from pdc.rl.runner import Runner
from pdc.train.oracle import TabletopPaths, TrainOracleConfig, make_policy, make_tabletop_env

DEFAULT_LRS = "0,1e-6,3e-6,1e-5,3e-5,1e-4,3e-4"


def _checkpoint_file(path: Path) -> Path:
    if path.is_dir():
        found = latest_checkpoint(path)
        if found is None:
            raise SystemExit(f"{path}: no checkpoint in this folder")
        return found
    if not path.is_file():
        raise SystemExit(f"{path}: no such checkpoint")
    return path


def probe(checkpoint: Path, lrs: list[float], paths: dict[str, Path] | None = None,
          threads: int = 2, seed: int = 0) -> dict:
    """The figures of the module docstring for ``checkpoint`` (a train_oracle checkpoint);
    ``paths``: inputs named instead of the checkpoint's own (scene, objects, ...)."""
    path = _checkpoint_file(checkpoint)
    config = load_checkpoint(path).get("config", {})
    if "train_oracle" not in config:
        raise SystemExit(f"{path}: not a train_oracle checkpoint (its config has no "
                         "train_oracle section)")
    cfg = from_dict(TrainOracleConfig, config["train_oracle"], f"{path}: train_oracle")
    try:
        inputs = TabletopPaths.from_config(config, paths)
    except ValueError as exc:
        raise SystemExit(f"{path}: {exc}; name them")
    torch.set_num_threads(threads)
    env = make_tabletop_env(cfg.env, cfg.num_envs, cfg.substeps, threads, seed, inputs)
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    with tempfile.TemporaryDirectory() as tmp:  # an empty folder: the runner writes nothing
        runner = Runner(env, policy, cfg.ppo, dataclasses.replace(cfg.runner, progress=False),
                        tmp, device=getattr(env, "device", "cpu"))
        runner.resume(path)
    held_lr = runner.ppo.lr
    sigma = runner.ppo.set_sigma_progress(runner.iteration / cfg.runner.iterations)
    if runner.obs is None:
        runner.obs = env.reset()
    runner.collect()
    ev = explained_variance(runner.ppo)
    rows = kl_by_lr(runner.ppo, lrs)
    env.close()
    env.sim.close()
    target = cfg.ppo.desired_kl
    return {"checkpoint": str(path), "iteration": runner.iteration,
            "samples_per_update": cfg.ppo.horizon * cfg.num_envs,
            "action_sigma": float(sigma), "held_lr": held_lr, "desired_kl": target,
            "lr_for_desired_kl": lr_for_kl(rows, target) if target > 0 else None,
            "explained_variance": ev,
            "rows": rows}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", type=Path, help="a checkpoint file or a checkpoint folder")
    p.add_argument("--lrs", default=DEFAULT_LRS, help="comma-separated learning rates")
    p.add_argument("--prior", type=Path, help="the PULSE-X folder (default: the checkpoint's)")
    p.add_argument("--scene", type=Path)
    p.add_argument("--objects", type=Path)
    p.add_argument("--pregrasps", type=Path)
    p.add_argument("--motions", type=Path)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0, help="the env's generator for new episodes")
    args = p.parse_args(argv)
    try:
        lrs = [float(x) for x in args.lrs.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"--lrs {args.lrs!r}: not a comma-separated list of numbers")
    named = {k: getattr(args, k) for k in ("scene", "objects", "pregrasps", "motions", "prior")
             if getattr(args, k) is not None}
    out = probe(args.checkpoint, lrs, named, args.threads, args.seed)
    print(f"{out['checkpoint']}: iteration {out['iteration']}, std {out['action_sigma']:.3f}, "
          f"lr held {out['held_lr']:.2e}, the critic explains {out['explained_variance']:.3f} of "
          "the returns' variance")
    for r in out["rows"]:
        print(f"  lr {r['lr']:.1e}: KL {r['approx_kl']:.4f}, clip {r['clip_fraction']:.3f}, "
              f"grad {r['grad_norm']:.1f} (critic {r['value_grad_norm']:.1f})")
    if out["lr_for_desired_kl"] is not None:
        print(f"  KL {out['desired_kl']} at lr ~{out['lr_for_desired_kl']:.1e}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
