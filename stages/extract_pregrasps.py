"""Stage `extract_pregrasps`: GRAB objects -> simulation assets (CoACD hulls, MJCF, BPS codes),
and GRAB sequences -> pre-grasps (hand pose before contact, in the object's frame).

    python stages/extract_pregrasps.py [--grab DIR] [--objects-out DIR] [--pregrasps-out DIR]
        [--cache DIR] [--metrics F] [--params params.yaml]

`--pregrasps-out` holds `pregrasps.npz` and `stats.json` (every count, the dropped sequences);
`--metrics` gets the headline numbers of `stats.json` (DVC metrics, `pdc.eval.headline`).
"""

from __future__ import annotations

import argparse
import logging
import sys

from pdc.config import load_section
from pdc.data.pregrasp_build import ExtractPregraspsConfig, PregraspError, extract_pregrasps
from pdc.eval.headline import pregrasps_headline, write_rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grab", default="data/raw/mini/grab",
                        help="GRAB data set root (sequences under it, object meshes at the "
                             "paths the sequences name, relative to it)")
    parser.add_argument("--objects-out", default="data/processed/objects",
                        help="output folder of the object assets")
    parser.add_argument("--pregrasps-out", default="data/processed/pregrasps",
                        help="output folder for pregrasps.npz and stats.json")
    parser.add_argument("--cache", default="data/cache/coacd",
                        help="CoACD decompositions by mesh hash, kept across runs ('' for none)")
    parser.add_argument("--metrics", default="metrics/extract_pregrasps.json",
                        help="the headline metrics (DVC metrics; pdc.eval.headline)")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(ExtractPregraspsConfig, "extract_pregrasps", args.params)
    try:
        stats = extract_pregrasps(args.grab, args.objects_out, args.pregrasps_out,
                                  args.cache or None, cfg)
    except PregraspError as exc:
        print(f"extract_pregrasps: {exc}", file=sys.stderr)
        return 1
    write_rows(args.metrics, pregrasps_headline(stats))
    run = stats["run"]
    hits = sum(r["cache_hit"] for r in run["objects"].values())
    use = stats["hand_use"]["all"]
    print(f"extract_pregrasps: {stats['sequences']} pre-grasps ({use['right']} right, "
          f"{use['left']} left, {use['both']} both) from {stats['sequences_read']} sequences; "
          f"{stats['objects']} objects ({hits} from the cache) in {run['seconds']:.1f} s; "
          f"dropped {stats['dropped']}")
    for name, reason in stats["object_fallbacks"].items():
        print(f"  convex hull fallback: {name}: {reason}")
    for name, reason in stats["objects_failed"].items():
        print(f"  object failed: {name}: {reason}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
