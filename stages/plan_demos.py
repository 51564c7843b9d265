"""Stage `plan_demos`: whole tabletop episodes planned in the simulator (receding-horizon
sampling through the frozen prior, the oracle's action space) on the training objects: the
demonstrations `train_oracle` learns from (docs/plan.md).

    python stages/plan_demos.py [--scene DIR --objects DIR --pregrasps F --motions F
                                 --prior DIR --work DIR --out DIR --metrics F --params F]

Resumable: finished demonstrations are kept in --work (per params-and-inputs fingerprint), so
a run again after an interruption plans only the rest.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

import torch

from pdc.config import load_params
from pdc.eval.headline import demos_headline, write_metrics
from pdc.plan.demos import load_configs, plan_demos, summarize_demos, write_dataset
from pdc.train.oracle import (TabletopPaths, add_input_flags, make_tabletop_env,
                              tabletop_fingerprints)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input_flags(parser)
    parser.add_argument("--work", default="data/cache/demos",
                        help="finished demonstrations, one file each (kept across runs)")
    parser.add_argument("--out", default="data/processed/demos", help="demos.npz, stats.json")
    parser.add_argument("--metrics", default="metrics/plan_demos.json",
                        help="the headline metrics (DVC metrics; pdc.eval.headline)")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    torch.set_num_threads(1)
    try:
        cfg, env_cfg = load_configs(load_params(args.params))
        inputs = TabletopPaths.from_args(args)
        demos = plan_demos(cfg, env_cfg, inputs, make_tabletop_env,
                           tabletop_fingerprints(inputs), Path(args.work),
                           lambda m: print(f"plan_demos: {m}", flush=True))
    except (FileNotFoundError, ValueError) as exc:
        print(f"plan_demos: {exc}", file=sys.stderr)
        return 1
    summary = summarize_demos(demos)
    write_dataset(Path(args.out), demos)
    details = {**summary, "config": {"plan_demos": dataclasses.asdict(cfg),
                                     "env": dataclasses.asdict(env_cfg)}}
    write_metrics(args.metrics, details, demos_headline(summary), Path(args.out) / "stats.json")
    print(f"plan_demos: {summary['demos']} demonstrations, lift {summary['lift_rate']:.2f}, "
          f"success {summary['success_rate']:.2f}, {summary['seconds_per_demo']:.1f} s and "
          f"{summary['env_steps_per_demo']:.0f} env-steps each")
    return 0


if __name__ == "__main__":
    sys.exit(main())
