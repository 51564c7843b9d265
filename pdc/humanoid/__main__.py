"""Write the humanoid MJCF: ``python -m pdc.humanoid --out humanoid.xml [--smplx-model PATH]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pdc.humanoid.builder import HumanoidConfig, build_spec
from pdc.humanoid.skeleton import Skeleton


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", required=True, help="path of the MJCF file to write")
    parser.add_argument("--smplx-model", default="",
                        help="your SMPLX_NEUTRAL.npz, for exact mean-shape bone offsets")
    parser.add_argument("--image-size", type=int, nargs=2, default=(128, 128),
                        metavar=("W", "H"), help="head camera resolution")
    parser.add_argument("--fixed-root", action="store_true", help="weld the pelvis in place")
    args = parser.parse_args(argv)
    try:
        skeleton = Skeleton.from_smplx(args.smplx_model) if args.smplx_model else None
    except ValueError as exc:
        print(f"pdc.humanoid: {exc}", file=sys.stderr)
        return 1
    cfg = HumanoidConfig(image_size=tuple(args.image_size), fixed_root=args.fixed_root)
    spec = build_spec(cfg, skeleton)
    spec.compile()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(spec.to_xml())
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
