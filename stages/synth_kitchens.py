"""Stage `synth_kitchens`: procedural kitchens (six scene_synthesizer layouts) as fast-rendering
MuJoCo scenes with USD exports, humanoid spawn points, countertop placements and drawers; and
the tabletop scene.

    python stages/synth_kitchens.py [--out data/processed/kitchens]
        [--metrics metrics/synth_kitchens.json] [--params params.yaml]

`--out` also holds `stats.json` (every count, the timings, retries, the config); `--metrics`
gets its headline numbers (DVC metrics, `pdc.eval.headline`), outside the output folder (DVC
metrics may not lie inside an `outs` folder).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from pdc.config import load_section
from pdc.eval.headline import kitchens_headline, write_rows
from pdc.scenes.build import synth_kitchens
from pdc.scenes.config import SynthKitchensConfig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="data/processed/kitchens")
    parser.add_argument("--metrics", default="metrics/synth_kitchens.json",
                        help="the headline metrics (DVC metrics; pdc.eval.headline)")
    parser.add_argument("--params", default="params.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = load_section(SynthKitchensConfig, "synth_kitchens", args.params)
    stats = synth_kitchens(cfg, Path(args.out))
    write_rows(args.metrics, kitchens_headline(stats))
    print(f"synth_kitchens: {stats['scenes']} scenes ({stats['train']} train, "
          f"{stats['test']} test), {stats['seconds_per_scene']} s per scene, "
          f"{stats['seconds_total']} s total, {len(stats['retries'])} retries, "
          f"{len(stats['failed_configurations'])} failed configurations")
    return 0 if not stats["failed_configurations"] else 1


if __name__ == "__main__":
    sys.exit(main())
