"""Sleeping islands on the tabletop task: env-steps per second of the oracle's env with
``env.sleep`` off (the baseline) and on, measured in the same run, with the contacts per env
and the share of the objects asleep.

Every object of the split lives in every env's model; all but the task's are parked on the
floor, and each parked object rests on it through its convex pieces (a torus of 16 pieces
makes about 48 contacts). With sleep on, MuJoCo takes a body at rest out of the pipeline until
something touches or moves it, so those contacts leave every step (docs/sim.md, "Sleeping").

Both envs (the same seed, inputs and params: ``train_oracle`` in ``--params`` merged with
``--overrides``, ``--envs`` replacing num_envs) step the same random latent actions
(std ``--sigma`` in the basis, fresh each step, an episode reset wherever the task ends one);
they alternate in blocks of ``--block`` steps, best-of over the blocks for each, so both see
the same machine. The last line is JSON: ``steps_per_s`` for each, ``ratio`` (sleep over
baseline), ``contacts_per_env`` for each, ``asleep_share`` (objects asleep, mean over the
timed steps), and the 1-minute load average before and after.

    python benchmarks/bench_sleep.py [--envs 64 --blocks 6 --block 64 --threads 2]
        [--prior models/pulse_x_cpu --overrides params-cpu.yaml]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from pdc.config import from_dict, load_params  # noqa: E402
from pdc.tools.cpu_run import merge  # noqa: E402
from pdc.train.oracle import TabletopPaths, TrainOracleConfig, make_tabletop_env  # noqa: E402


def make_env(cfg: TrainOracleConfig, sleep: bool, envs: int, threads: int, inputs):
    env_cfg = dataclasses.replace(cfg.env, sleep=sleep)
    return make_tabletop_env(env_cfg, envs, cfg.substeps, threads, cfg.seed, inputs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--blocks", type=int, default=6, help="timed blocks per arm")
    p.add_argument("--block", type=int, default=64, help="env steps per block")
    p.add_argument("--warmup", type=int, default=32, help="untimed steps per arm first")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--sigma", type=float, default=0.5)
    p.add_argument("--params", type=Path, default=REPO / "params.yaml")
    p.add_argument("--overrides", type=Path, default=REPO / "params-cpu.yaml")
    p.add_argument("--prior", type=Path, default=REPO / "models" / "pulse_x_cpu")
    args = p.parse_args()
    os.chdir(REPO)
    section = load_params(args.params)["train_oracle"]
    if args.overrides:
        section = merge(section, load_params(args.overrides).get("train_oracle", {}))
    cfg = from_dict(TrainOracleConfig, section, "train_oracle")
    prior = args.prior if (args.prior / "pulse.pt").is_file() else REPO / "models" / "pulse_x"
    inputs = dataclasses.replace(TabletopPaths.mini(), prior=prior)
    torch.set_num_threads(1)
    load_before = os.getloadavg()[0]
    arms = {name: make_env(cfg, sleep, args.envs, args.threads, inputs)
            for name, sleep in (("baseline", False), ("sleep", True))}
    gens = {name: torch.Generator().manual_seed(cfg.seed) for name in arms}
    best = {name: 0.0 for name in arms}
    contacts = {name: [] for name in arms}
    asleep = []
    ncon = {name: env.sim._batch.bind("ncon") for name, env in arms.items()}
    obj_trees = slice(1, None)  # tree 0: the humanoid (never asleep)

    def run(name: str, steps: int, timed: bool) -> None:
        env = arms[name]
        start = time.perf_counter()
        for _ in range(steps):
            action = args.sigma * torch.randn(env.num_envs, env.act_dim, generator=gens[name])
            env.step(action)
            if timed:
                contacts[name].append(float(np.mean(ncon[name])))
                if name == "sleep":
                    asleep.append(float(env.sim.asleep()[:, obj_trees].mean()))
        if timed:
            best[name] = max(best[name], steps * env.num_envs / (time.perf_counter() - start))

    for name, env in arms.items():
        env.reset()
        run(name, args.warmup, timed=False)
    for _ in range(args.blocks):
        for name in arms:
            run(name, args.block, timed=True)
    for env in arms.values():
        env.close()
    out = {"envs": args.envs, "threads": args.threads, "prior": str(prior.relative_to(REPO)),
           "objects": len(arms["sleep"].scene.grasps.objects),
           "steps_per_s": {k: round(v, 1) for k, v in best.items()},
           "ratio": round(best["sleep"] / best["baseline"], 3),
           "contacts_per_env": {k: round(float(np.mean(v)), 1) for k, v in contacts.items()},
           "asleep_share": round(float(np.mean(asleep)), 3),
           "load_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)]}
    for k in ("baseline", "sleep"):
        print(f"{k:>8}: {out['steps_per_s'][k]:8.1f} env-steps/s, "
              f"{out['contacts_per_env'][k]:5.1f} contacts per env")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
