"""Stage `mini_data`: generate the mini dataset (AMASS-like motions, GRAB-like grasps) in the
real file formats, deterministically from the seed in params.yaml.

    python stages/mini_data.py [--out data/raw/mini] [--params params.yaml]
"""

from __future__ import annotations

import argparse
import sys

from pdc.config import load_section
from pdc.data.mini import MiniDataConfig, generate_mini


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="data/raw/mini",
                        help="dataset root: amass/ and grab/ are written under it")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    cfg = load_section(MiniDataConfig, "mini_data", args.params)
    summary = generate_mini(args.out, cfg)
    print(f"mini_data: {summary['amass_files']} AMASS and {summary['grab_files']} GRAB files "
          f"({summary['bytes'] / 1e6:.1f} MB) in {summary['out']}, {summary['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
