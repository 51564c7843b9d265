"""A trained state oracle evaluated over several seeds: how far one median moves from one set of
episodes to the next (docs/experiments/evaluation-seed-spread.md).

    python -m pdc.tools.oracle_eval models/tabletop_state_cpu [--seeds 1 2 3] [--envs 64]
        [--rounds 2] [--split train] [--sleep] [--threads 2]

The model folder's own config and inputs (``config.json``) build its env at ``--envs`` envs;
for each seed the stage's evaluation runs (``pdc.eval.tabletop.evaluate_tabletop``:
deterministic actions, ``--rounds`` episodes per env, each env's first finished episode of a
round kept). The draws come from the seed in env order, so another env count is another set
of episodes. Printed per seed, and as one JSON line last: the episodes, the median pre-grasp
distance at contact start with its bootstrap 95 % interval (2,000 resamples, fixed generator),
the mean, pick-up and success rates; then the same over every episode of every seed
(``pooled``). ``--sleep`` evaluates with ``env.sleep`` on (docs/sim.md, "Sleeping").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

from pdc.config import from_dict
from pdc.eval.tabletop import evaluate_tabletop, summarize
from pdc.train.oracle import (TabletopPaths, TrainOracleConfig, deterministic, load_oracle,
                              make_tabletop_env)

RESAMPLES = 2000


def median_interval(d: np.ndarray, resamples: int = RESAMPLES) -> list[float]:
    """The bootstrap 95 % interval of the median of ``d`` (a fixed generator)."""
    rng = np.random.default_rng(0)
    meds = np.median(rng.choice(d, size=(resamples, d.size)), axis=1)
    return [float(x) for x in np.percentile(meds, [2.5, 97.5])]


def figures(episodes: list[dict]) -> dict:
    """The stage's summary (``summarize``) of evaluation records, cut to the median (with its
    interval), the mean, and the pick-up and success rates."""
    d = np.array([e["pregrasp_distance_m"] for e in episodes], dtype=np.float64)
    d = d[np.isfinite(d)]
    if not d.size:
        raise ValueError("no episode reached contact start")
    s = summarize(episodes)
    return {"episodes": s["episodes"], "median_m": s["pregrasp_distance_median_m"],
            "median_95_m": median_interval(d), "mean_m": s["pregrasp_distance_m"],
            "pick_rate": s["pick_rate"], "success_rate": s["success_rate"]}


def evaluate_seeds(folder: Path, seeds: list[int], envs: int, rounds: int, split: str = "train",
                   sleep: bool = False, threads: int = 2) -> dict:
    """The module docstring's figures for the oracle in model folder ``folder``."""
    policy, resolved = load_oracle(folder)
    cfg = from_dict(TrainOracleConfig, resolved["train_oracle"], f"{folder}/config.json")
    try:
        inputs = TabletopPaths.from_config(resolved)
    except ValueError as exc:
        raise SystemExit(f"{folder}/config.json: {exc}")
    env_cfg = dataclasses.replace(cfg.env, split=split, sleep=sleep)
    env = make_tabletop_env(env_cfg, envs, cfg.substeps, threads, cfg.seed, inputs)
    per_seed, every = {}, []
    try:
        for seed in seeds:
            kept = evaluate_tabletop(env, deterministic(policy), rounds, seed)["episodes"]
            per_seed[str(seed)] = figures(kept)
            every += kept
    finally:
        env.close()
        env.sim.close()
    return {"model": str(folder), "split": split, "envs": envs, "rounds": rounds,
            "sleep": sleep, "seeds": per_seed, "pooled": figures(every)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model", type=Path, help="a train_oracle model folder")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--split", default="train")
    p.add_argument("--sleep", action="store_true")
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args(argv)
    if args.envs < 1 or args.rounds < 1:
        p.error("--envs and --rounds must be at least 1")
    torch.set_num_threads(1)
    out = evaluate_seeds(args.model, args.seeds, args.envs, args.rounds, args.split,
                         args.sleep, args.threads)
    for name, f in [*out["seeds"].items(), ("pooled", out["pooled"])]:
        lo, hi = f["median_95_m"]
        print(f"{'seed ' + name if name != 'pooled' else 'pooled':>8}: {f['episodes']:4d} "
              f"episodes, median {f['median_m']:.3f} m (95 % {lo:.3f}-{hi:.3f}), mean "
              f"{f['mean_m']:.3f}, pick-up {f['pick_rate']:.3f}, success {f['success_rate']:.3f}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
