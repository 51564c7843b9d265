"""Where a training iteration's time goes: end-to-end PPO samples/s on the imitation env beside
the physics-only bound for the same envs, in one run.

    python benchmarks/bench_train.py [--envs 32] [--iterations 6] [--warmup 2] [--threads 0]
        [--update-threads -1] [--motions data/processed/motions/motions.npz]

The env, networks and PPO settings are the mini ``train_imitator`` params (``--envs`` replaces
num_envs). Two measurements in this process:

- **physics only**: a second copy of the envs stepped ``iterations x horizon`` times with PD
  targets following each env's reference clip (``sim.set_targets`` + ``sim.step``,
  precomputed targets, nothing else; a held pose would cost less than the moving,
  contact-making bodies of training): the bound training cannot beat on this machine. It runs
  in blocks of one horizon, each just before a timed training iteration, so the two see the
  same machine (on a shared one the speed drifts by tens of percent within minutes);
- **training**: ``warmup`` untimed, then ``iterations`` timed PPO iterations (the runner's
  ``collect`` and ``PPO.update``), with the time split into physics (``sim.step``),
  observations (``env._observe``), the policy (``PPO.act``: the actor and critic forward
  passes and sampling), the update, and the rest (rewards, resets, bookkeeping).

The last line is JSON: ``train_samples_per_s``, ``physics_samples_per_s``, ``ratio`` (training
over physics only: the share of the physics bound training reaches; target >= 0.6),
``share`` (fractions of the training time) and ``ratio_ceiling_update`` (the ratio were
collection free beyond the physics bound: physics over physics plus the update, the ceiling
the PPO update's arithmetic leaves; epochs x minibatches Adam steps of two 256-256 MLPs on a
2,116-number observation). The 1-minute load average is printed beside them:
another job on the machine moves every figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


class Timer:
    """Accumulates the wall time of wrapped callables by name."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
        return timed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=0, help="envs (0: the mini params' num_envs)")
    p.add_argument("--iterations", type=int, default=6, help="timed PPO iterations")
    p.add_argument("--warmup", type=int, default=2, help="untimed iterations first")
    p.add_argument("--threads", type=int, default=0, help="simulation threads (0: every CPU)")
    p.add_argument("--update-threads", type=int, default=-1,
                   help="torch threads for the update (-1: the params' runner.update_threads)")
    p.add_argument("--motions", default=str(REPO / "data/processed/motions/motions.npz"))
    args = p.parse_args()
    if not Path(args.motions).is_file():
        sys.exit(f"{args.motions}: missing (run `dvc repro retarget`, or pass --motions)")

    import numpy as np
    import torch

    from pdc.config import load_section
    from pdc.data.motionlib import MotionLibrary
    from pdc.rl.runner import Runner, intra_op_threads
    from pdc.train.imitator import TrainImitatorConfig, make_env, make_policy

    base = load_section(TrainImitatorConfig, "train_imitator", REPO / "params.yaml")
    torch.set_num_threads(max(base.torch_threads, 1))
    cfg = dataclasses.replace(
        base, num_envs=args.envs or base.num_envs, num_threads=args.threads,
        runner=dataclasses.replace(base.runner, iterations=1 << 30, save_every=1 << 30,
                                   progress=False))  # the params' update_threads kept
    library = MotionLibrary.load(args.motions)
    env = make_env(cfg, library)
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    horizon, n = cfg.ppo.horizon, cfg.num_envs
    steps = args.iterations * horizon
    load_start = os.getloadavg()[0]

    # physics only: a second copy of the envs from the same kind of starts, PD targets
    # following each env's reference clip frame by frame (so the bodies move and touch the
    # floor as in training; a held pose costs less), nothing but the simulator. Its blocks of
    # one horizon alternate with the training iterations, so both see the same machine (a
    # shared machine's speed drifts by tens of percent from minute to minute)
    bound = make_env(cfg, library)
    bound.reset()
    refs = [np.clip(bound.reference_action() * bound.action_scale, bound.ctrl_lo,
                    bound.ctrl_hi)]
    for _ in range(steps + horizon - 1):
        bound.t += 1  # the reference only: clamped at each clip's last frame, no resets
        refs.append(np.clip(bound.reference_action() * bound.action_scale, bound.ctrl_lo,
                            bound.ctrl_hi))

    def physics_block(block: list) -> float:
        t0 = time.perf_counter()
        for targets in block:
            bound.sim.set_targets(targets)
            bound.sim.step()
        return time.perf_counter() - t0

    physics_block(refs[:horizon])  # warm up
    physics_s = 0.0

    timer = Timer()
    with tempfile.TemporaryDirectory() as tmp:
        runner = Runner(env, policy, cfg.ppo, cfg.runner, Path(tmp) / "ckpt")
        runner.obs = env.reset()
        threads = cfg.runner.update_threads if args.update_threads < 0 else args.update_threads

        def update():
            with intra_op_threads(threads):
                return runner.ppo.update()

        for _ in range(args.warmup):
            runner.collect()
            update()
        env.sim.step = timer.wrap("physics", env.sim.step)
        env._observe = timer.wrap("observations", env._observe)
        runner.ppo.act = timer.wrap("policy", runner.ppo.act)
        train_s = 0.0
        for i in range(args.iterations):
            physics_s += physics_block(refs[(i + 1) * horizon:(i + 2) * horizon])
            t0 = time.perf_counter()
            runner.collect()
            timer.wrap("update", update)()
            train_s += time.perf_counter() - t0
    bound.sim.close()
    env.sim.close()

    samples = steps * n
    parts = dict(timer.seconds)
    parts["rest"] = train_s - sum(parts.values())
    result = {
        "benchmark": "train", "task": "imitation (train_imitator mini params)", "envs": n,
        "sim_threads": env.sim.num_threads, "update_threads": threads, "horizon": horizon,
        "iterations": args.iterations,
        "samples": samples, "cpus": os.cpu_count(),
        "train_samples_per_s": round(samples / train_s, 1),
        "physics_samples_per_s": round(samples / physics_s, 1),
        "ratio": round(physics_s / train_s, 3),
        # the ratio if collecting cost no more than the physics bound: the update alone caps it
        "ratio_ceiling_update": round(physics_s / (physics_s + parts["update"]), 3),
        "share": {k: round(v / train_s, 3) for k, v in parts.items()},
        "seconds_per_iteration": {k: round(v / args.iterations, 4) for k, v in parts.items()},
        "load_avg_start": round(load_start, 2), "load_avg_end": round(os.getloadavg()[0], 2)}
    print(f"{n} envs: training {result['train_samples_per_s']:.0f} samples/s, physics only "
          f"{result['physics_samples_per_s']:.0f} (ratio {result['ratio']:.2f}); shares "
          + ", ".join(f"{k} {v:.0%}" for k, v in result["share"].items()))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
