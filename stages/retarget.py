"""Stage `retarget`: AMASS body motion (+ GRAB hand motion) -> the humanoid's motion library.

    python stages/retarget.py --amass DIR [--hands DIR] --out DIR [--metrics F]
        [--params params.yaml]

`--out` holds `motions.npz` and `stats.json` (every count, the dropped clips); `--metrics` gets
the headline numbers of `stats.json` (DVC metrics, `pdc.eval.headline`).
"""

from __future__ import annotations

import argparse
import logging
import sys

from pdc.config import load_section
from pdc.data.build_library import RetargetError, build_motion_library
from pdc.data.retarget import RetargetConfig
from pdc.eval.headline import motions_headline, write_rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--amass", default="data/raw/mini/amass",
                        help="folder of AMASS .npz files, searched recursively")
    parser.add_argument("--hands", default="data/raw/mini/grab",
                        help="folder of GRAB sequences to draw hand motion from ('' for none)")
    parser.add_argument("--out", default="data/processed/motions",
                        help="output folder for motions.npz and stats.json")
    parser.add_argument("--metrics", default="metrics/retarget.json",
                        help="the headline metrics (DVC metrics; pdc.eval.headline)")
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(RetargetConfig, "retarget", args.params)
    try:
        stats = build_motion_library(args.amass, args.hands or None, args.out, cfg,
                                     progress=not args.no_progress)
    except RetargetError as exc:
        print(f"retarget: {exc}", file=sys.stderr)
        return 1
    write_rows(args.metrics, motions_headline(stats))
    print(f"retarget: kept {stats['clips_kept']} of {stats['clips_read']} clips, "
          f"{stats['frames']} frames ({stats['hours'] * 60:.1f} min); dropped {stats['dropped']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
