"""Stage `train_kitchen`: search, transport and drawers in the kitchens, warm-started from the
visual tabletop policy ``models/tabletop_<warm_start>/`` (docs/kitchen.md).

    python stages/train_kitchen.py [--kitchens DIR --objects DIR --pregrasps F --motions F
                                    --prior DIR --tabletop DIR --checkpoints DIR --out DIR
                                    --metrics F --details F --plots F --params params.yaml]

Resumable: run it again after an interruption and it continues from the newest checkpoint in
--checkpoints (delete that folder to start over; another warm start, like other params, starts
fresh with the old run kept in --checkpoints/runs/).
With ``nproc: N`` > 1 in its params section the stage starts itself again under torchrun
(docs/distributed.md).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from pdc.config import load_section
from pdc.rl.distributed import maybe_relaunch
from pdc.train.kitchen import KitchenPaths, TrainKitchenConfig, train_kitchen
from pdc.train.oracle import OutputPaths, TabletopPaths
from pdc.train.resume import CheckpointMismatch


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    d = TabletopPaths.mini()
    parser.add_argument("--kitchens", default="data/processed/kitchens")
    parser.add_argument("--objects", default=str(d.objects))
    parser.add_argument("--pregrasps", default=str(d.pregrasps))
    parser.add_argument("--motions", default=str(d.motions))
    parser.add_argument("--prior", default=str(d.prior), help="the PULSE-X model folder")
    parser.add_argument("--tabletop", help="the warm start's model folder (default "
                        "models/tabletop_<warm_start>)")
    parser.add_argument("--checkpoints", default="checkpoints/kitchen",
                        help="checkpoints, TensorBoard events and history (kept across runs)")
    parser.add_argument("--out", default="models/kitchen", help="model folder")
    parser.add_argument("--metrics", default="metrics/kitchen.json",
                        help="the headline metrics' base path: one row file per split, "
                        "<name>_<scenes>_<objects>.json (DVC metrics; pdc.eval.headline)")
    parser.add_argument("--details", help="every figure of the evaluation (default: beside "
                        "--metrics, <name>_details.json)")
    parser.add_argument("--plots", default="metrics/kitchen_train.csv")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(TrainKitchenConfig, "train_kitchen", args.params)
    maybe_relaunch(cfg.nproc, __file__, argv)  # nproc > 1: torchrun, then here again
    inputs = KitchenPaths(kitchens=Path(args.kitchens), objects=Path(args.objects),
                          pregrasps=Path(args.pregrasps), motions=Path(args.motions),
                          prior=Path(args.prior),
                          tabletop=Path(args.tabletop or f"models/tabletop_{cfg.warm_start}"))
    out = OutputPaths(checkpoints=Path(args.checkpoints), model_dir=Path(args.out),
                      metrics=Path(args.metrics), plots=Path(args.plots),
                      details=Path(args.details) if args.details else None)
    try:
        m = train_kitchen(cfg, inputs, out)
    except (FileNotFoundError, ValueError, CheckpointMismatch) as exc:
        print(f"train_kitchen: {exc}", file=sys.stderr)
        return 1
    if m is None:  # a rank other than 0: rank 0 reports
        return 0
    for scenes in ("train_scenes", "test_scenes"):
        for objects in ("train_objects", "test_objects"):
            r = m[scenes][objects]
            if "skipped" in r:
                print(f"train_kitchen: {scenes} x {objects}: skipped ({r['skipped']})")
                continue
            print(f"train_kitchen: {scenes} x {objects}: Succ_search {r['succ_search']:.3f}, "
                  f"Succ_grasp {r['succ_grasp']:.3f}, Succ_traj {r['succ_traj']:.3f}, E_pos "
                  f"{r['e_pos_mm']:.0f} mm; drawers Succ_search {r['drawer_succ_search']:.3f}, "
                  f"Succ_drawer {r['succ_drawer']:.3f} ({r['episodes']} segments)")
    print(f"train_kitchen: {m['samples']} samples, {m['modality']} {m['image_size']} px")
    return 0


if __name__ == "__main__":
    sys.exit(main())
