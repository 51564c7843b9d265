"""Stage `evaluate`: every trained policy (imitator, prior, tabletop oracle and visual
policies, and any other registered task) with deterministic actions on fixed seeds.

    python stages/evaluate.py [--models DIR --train-metrics DIR --metrics PATTERN
                               --details PATTERN --reports DIR --scene DIR --objects DIR
                               --pregrasps F --motions F --prior DIR --kitchens DIR
                               --params params.yaml]

Writes metrics/eval_<task>_details.json (--details, with {task}: every figure, what the
report reads), the headline rows beside metrics/eval_<task>.json (--metrics: one file per
model and split, DVC metrics, ``pdc.eval.headline``), reports/report.md (the paper's tables beside ours),
reports/videos/<model>.mp4 and reports/logs/<model>.mcap (docs/evaluation.md). Params: the
``evaluate`` section.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from pdc.config import load_section
from pdc.eval.registry import EvalContext, EvaluateConfig
from pdc.eval.stage import EvaluatePaths, evaluate_all
from pdc.train.oracle import TabletopPaths, add_input_flags


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", default="models", help="the trained model folders")
    parser.add_argument("--train-metrics", default="metrics",
                        help="the training stages' metrics and curves (compute used)")
    parser.add_argument("--metrics", default="metrics/eval_{task}.json",
                        help="each task's headline metrics ({task} is its name)")
    parser.add_argument("--details", help="each task's every figure, what the report reads "
                        "(default: beside --metrics, eval_{task}_details.json)")
    parser.add_argument("--reports", default="reports", help="report.md, videos/, logs/")
    add_input_flags(parser)
    parser.add_argument("--kitchens", default="data/processed/kitchens")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    if "{task}" not in args.metrics:
        parser.error("--metrics must contain {task}")
    if args.details is not None and "{task}" not in args.details:
        parser.error("--details must contain {task}")
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(EvaluateConfig, "evaluate", args.params)
    ctx = EvalContext(cfg=cfg, models=Path(args.models), train_metrics=Path(args.train_metrics),
                      inputs=TabletopPaths.from_args(args), kitchens=Path(args.kitchens))
    try:
        out = evaluate_all(ctx, EvaluatePaths(metrics=args.metrics, reports=Path(args.reports),
                                              details=args.details))
    except (FileNotFoundError, ValueError) as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        return 1
    for task, ev in out.items():
        if ev["status"] != "ok":
            print(f"evaluate {task}: not run ({ev['reason']})")
            continue
        for name, m in ev["models"].items():
            print(f"evaluate {task}/{name}: {_summary(m)} ({m['seconds']} s)")
    print(f"evaluate: wrote {Path(args.reports) / 'report.md'}")
    return 0


def _summary(m: dict) -> str:
    if "summary" in m:
        return f"success {m['summary']['success_rate']:.3f} over {m['summary']['clips']} clips"
    if "standing" in m:
        st = m["standing"]
        return (f"standing {st['prior']['mean_steps']:.1f} steps under prior latents vs "
                f"{st['random_uniform']['mean_steps']:.1f} random")
    splits = m.get("splits", {})
    if any(k.endswith("_scenes") for k in splits):  # the kitchen: {scenes: {objects: summary}}
        parts = [f"{sc.split('_')[0]} kitchens x {ob.split('_')[0]} objects Succ_traj "
                 f"{s['succ_traj']} Succ_drawer {s['succ_drawer']} ({s['episodes']})"
                 for sc, by in splits.items() for ob, s in by.items() if "skipped" not in s]
        return "; ".join(parts) if parts else "no split run"
    parts = [f"{split} {s.get('success_rate', s.get('succ_traj'))} ({s.get('episodes')})"
             for split, s in splits.items() if s.get("status", "ok") == "ok"]
    return "success " + ", ".join(parts) if parts else "no split run"


if __name__ == "__main__":
    sys.exit(main())
