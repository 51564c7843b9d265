"""Stage `train_tabletop`: the tabletop task from pixels (the paper's main result): a
CNN(-Siamese)-GRU-MLP policy in the PULSE-X latent space, trained with recurrent PPO. The
modality (rgb, rgbd, stereo) is the param ``train_tabletop.model.modality``.

    python stages/train_tabletop.py [--scene DIR --objects DIR --pregrasps F --motions F
                                     --prior DIR --checkpoints DIR --out DIR --metrics F
                                     --details F --plots F --params params.yaml]

Defaults write models/tabletop_<modality>/, metrics/tabletop_<modality>.json (the
headline) and metrics/tabletop_<modality>_details.json. Resumable:
run it again after an interruption and it continues from the newest checkpoint in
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
from pdc.train.oracle import OutputPaths, TabletopPaths, add_input_flags
from pdc.train.resume import CheckpointMismatch
from pdc.train.tabletop import TrainTabletopConfig, train_tabletop


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_input_flags(parser)
    parser.add_argument("--checkpoints", help="checkpoints, TensorBoard events and history "
                        "(kept across runs; default checkpoints/tabletop_<modality>)")
    parser.add_argument("--out", help="model folder (default models/tabletop_<modality>)")
    parser.add_argument("--metrics", help="the headline metrics (DVC metrics; "
                        "pdc.eval.headline); default metrics/tabletop_<modality>.json")
    parser.add_argument("--details", help="every figure of the evaluation (default: beside "
                        "--metrics, <name>_details.json)")
    parser.add_argument("--plots", help="default metrics/tabletop_<modality>_train.csv")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(TrainTabletopConfig, "train_tabletop", args.params)
    maybe_relaunch(cfg.nproc, __file__, argv)  # nproc > 1: torchrun, then here again
    name = f"tabletop_{cfg.model.modality}"
    out = OutputPaths(checkpoints=Path(args.checkpoints or f"checkpoints/{name}"),
                      model_dir=Path(args.out or f"models/{name}"),
                      metrics=Path(args.metrics or f"metrics/{name}.json"),
                      plots=Path(args.plots or f"metrics/{name}_train.csv"),
                      details=Path(args.details) if args.details else None)
    try:
        m = train_tabletop(cfg, TabletopPaths.from_args(args), out)
    except (FileNotFoundError, ValueError, CheckpointMismatch) as exc:
        print(f"train_tabletop: {exc}", file=sys.stderr)
        return 1
    if m is None:  # a rank other than 0: rank 0 reports
        return 0
    u = m["untrained"]
    print(f"train_tabletop ({m['modality']} {m['image_size']} px): {m['samples']} samples; "
          f"success {m['success_rate']:.3f} (untrained {u['success_rate']:.3f}), pre-grasp "
          f"distance at contact start {m['pregrasp_distance_m']:.3f} m (untrained "
          f"{u['pregrasp_distance_m']:.3f}), closest {m['min_pregrasp_distance_m']:.3f} m "
          f"(untrained {u['min_pregrasp_distance_m']:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
