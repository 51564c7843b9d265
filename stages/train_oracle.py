"""Stage `train_oracle`: the tabletop task from privileged state (the paper's Omnigrasp-style
baseline), an MLP policy in the PULSE-X latent space, trained with PPO.

    python stages/train_oracle.py [--scene DIR --objects DIR --pregrasps F --motions F
                                   --prior DIR --checkpoints DIR --out DIR --metrics F
                                   --details F --plots F --demos F --params params.yaml]

Resumable: run it again after an interruption and it continues from the newest checkpoint in
--checkpoints (delete that folder to start over).

With ``nproc: N`` > 1 in its params section the stage starts itself again under
``torchrun --standalone --nproc-per-node=N`` (docs/distributed.md); under a torchrun started by
hand (several machines) it just runs.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from pdc.config import load_section
from pdc.rl.distributed import maybe_relaunch
from pdc.train.oracle import (OutputPaths, TabletopPaths, TrainOracleConfig, add_input_flags,
                              train_oracle)
from pdc.train.resume import CheckpointMismatch


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input_flags(parser)
    parser.add_argument("--checkpoints", default="checkpoints/tabletop_state",
                        help="checkpoints, TensorBoard events and history (kept across runs)")
    parser.add_argument("--out", default="models/tabletop_state", help="model folder")
    parser.add_argument("--metrics", default="metrics/tabletop_state.json",
                        help="the headline metrics (DVC metrics; pdc.eval.headline)")
    parser.add_argument("--details", help="every figure of the evaluation (default: beside "
                        "--metrics, <name>_details.json)")
    parser.add_argument("--plots", default="metrics/tabletop_state_train.csv")
    parser.add_argument("--demos", default="data/processed/demos/demos.npz",
                        help="plan_demos' demonstrations (read where train_oracle.demos uses them)")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(TrainOracleConfig, "train_oracle", args.params)
    maybe_relaunch(cfg.nproc, __file__, argv)  # nproc > 1: torchrun, then here again
    inputs = TabletopPaths.from_args(args)
    out = OutputPaths(checkpoints=Path(args.checkpoints), model_dir=Path(args.out),
                      metrics=Path(args.metrics), plots=Path(args.plots),
                      details=Path(args.details) if args.details else None)
    try:
        m = train_oracle(cfg, inputs, out, Path(args.demos))
    except (FileNotFoundError, ValueError, CheckpointMismatch) as exc:
        print(f"train_oracle: {exc}", file=sys.stderr)
        return 1
    if m is None:  # a rank other than 0: rank 0 reports
        return 0
    u = m["untrained"]
    print(f"train_oracle: {m['samples']} samples; success {m['success_rate']:.3f} "
          f"(untrained {u['success_rate']:.3f}), pre-grasp distance at contact start "
          f"{m['pregrasp_distance_m']:.3f} m (untrained {u['pregrasp_distance_m']:.3f}), "
          f"closest {m['min_pregrasp_distance_m']:.3f} m (untrained "
          f"{u['min_pregrasp_distance_m']:.3f}), E_pos {m['epos_mm']:.0f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
