"""Stage `distill_prior`: PULSE-X, the latent motion prior distilled from PHC-X by online DAgger.

    python stages/distill_prior.py [--teacher DIR --motions F --checkpoints DIR --out DIR
                                    --metrics F --details F --plots F --params params.yaml]

Resumable: run it again after an interruption and it continues from the newest checkpoint in
--checkpoints (delete that folder to start over); under other params or another teacher it
starts fresh, the old run kept in --checkpoints/runs/ (docs/artifacts.md).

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
from pdc.train.imitator import CheckpointMismatch
from pdc.train.prior import DistillPriorConfig, PriorPaths, distill_prior


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--teacher", default="models/phc_x", help="PHC-X model folder")
    parser.add_argument("--motions", default="data/processed/motions/motions.npz")
    parser.add_argument("--checkpoints", default="checkpoints/pulse_x",
                        help="checkpoints, TensorBoard events and history (kept across runs)")
    parser.add_argument("--out", default="models/pulse_x", help="model folder")
    parser.add_argument("--metrics", default="metrics/pulse_x.json",
                        help="the headline metrics (DVC metrics; pdc.eval.headline)")
    parser.add_argument("--details", help="every figure of the evaluation (default: beside "
                        "--metrics, <name>_details.json)")
    parser.add_argument("--plots", default="metrics/pulse_x_train.csv")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(DistillPriorConfig, "distill_prior", args.params)
    maybe_relaunch(cfg.nproc, __file__, argv)  # nproc > 1: torchrun, then here again
    paths = PriorPaths(teacher=Path(args.teacher), motions=Path(args.motions),
                       checkpoints=Path(args.checkpoints), model_dir=Path(args.out),
                       metrics=Path(args.metrics), plots=Path(args.plots),
                       details=Path(args.details) if args.details else None)
    try:
        m = distill_prior(cfg, paths)
    except (FileNotFoundError, CheckpointMismatch) as exc:
        print(f"distill_prior: {exc}", file=sys.stderr)
        return 1
    if m is None:  # a rank other than 0: rank 0 reports
        return 0
    t, st = m["teacher"], m["standing"]
    print(f"distill_prior: {m['samples']} samples; success {m['success_rate']:.3f} "
          f"(teacher {t['success_rate']:.3f}), E_mpjpe {m['mpjpe_mm']:.1f} mm "
          f"(teacher {t['mpjpe_mm']:.1f}); steps standing: prior latents "
          f"{st['prior']['mean_steps']:.1f}, uniform random actions "
          f"{st['random_uniform']['mean_steps']:.1f}, N(0, {st['random_sigma']}) "
          f"{st['random_normal']['mean_steps']:.1f} (of {st['num_steps']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
