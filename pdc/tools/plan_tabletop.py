"""What the planner does on the tabletop task: per training object, the lift and success
rates over its starts, and what one demonstration costs (docs/plan.md).

    python -m pdc.tools.plan_tabletop [--params params.yaml] [--per-object 2] \\
        [--prior models/pulse_x] [--samples 32] [--horizon 16] [--iterations 1] \\
        [--sigma 0.8] [--replan-every 4] [--seed 0] [--split train]

The task is ``train_oracle.env`` of ``--params`` and the planner ``plan_demos.planner``, the
flags replacing single values. Nothing is kept: the demonstrations are planned afresh (the
``plan_demos`` stage keeps its own). Printed: one line per demonstration, a table per object,
and one JSON line last (the summary of ``pdc.plan.demos.summarize_demos``, with the settings).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

import torch

from pdc.config import load_params
from pdc.envs.tabletop import TabletopConfig
from pdc.plan.demos import PlanDemosConfig, load_configs, plan_demos, summarize_demos
from pdc.train.oracle import TabletopPaths, add_input_flags, make_tabletop_env

PLANNER_FLAGS = ("samples", "horizon", "iterations", "sigma", "replan_every", "knots",
                 "elites")


def configs(args) -> tuple[PlanDemosConfig, TabletopConfig]:
    cfg, env = load_configs(load_params(args.params))
    planner = {k: getattr(args, k) for k in PLANNER_FLAGS if getattr(args, k) is not None}
    cfg = dataclasses.replace(cfg, planner=dataclasses.replace(cfg.planner, **planner))
    for key in ("per_object", "seed"):
        if getattr(args, key) is not None:
            cfg = dataclasses.replace(cfg, **{key: getattr(args, key)})
    if args.split:
        env = dataclasses.replace(env, split=args.split)
    return cfg, env


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input_flags(p)
    p.add_argument("--params", default="params.yaml")
    p.add_argument("--per-object", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--split", help="train (the default: the task's) or test")
    for k in PLANNER_FLAGS:
        p.add_argument("--" + k.replace("_", "-"), type=float if k == "sigma" else int)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    cfg, env_cfg = configs(args)
    inputs = TabletopPaths.from_args(args)
    with tempfile.TemporaryDirectory() as work:
        demos = plan_demos(cfg, env_cfg, inputs, make_tabletop_env, {}, Path(work), print)
    s = summarize_demos(demos)
    print(f"{'object':<18} {'demos':>5} {'lift':>6} {'success':>8} {'pre-grasp m':>12}")
    for name, r in s["per_object"].items():
        print(f"{name:<18} {r['demos']:>5} {r['lift_rate']:>6.2f} {r['success_rate']:>8.2f} "
              f"{r['pregrasp_distance_m']:>12.3f}")
    print(f"{'all':<18} {s['demos']:>5} {s['lift_rate']:>6.2f} {s['success_rate']:>8.2f} "
          f"{s['pregrasp_distance_m']:>12.3f}")
    print(f"per demonstration: {s['env_steps_per_demo']:.0f} env-steps, "
          f"{s['seconds_per_demo']:.1f} s")
    print(json.dumps({"planner": dataclasses.asdict(cfg.planner), "per_object": cfg.per_object,
                      "split": env_cfg.split, "prior": str(inputs.prior), **s}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
