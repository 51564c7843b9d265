"""Prepare DVC before ``dvc repro`` (``make run`` calls this): initialise it where a checkout has
no ``.dvc/``, keep it offline (no analytics, no update checks), and check that the input data set
that ``params.yaml`` selects is present, with one clear message where it is not."""

from __future__ import annotations

import configparser
import subprocess
import sys
from pathlib import Path

from pdc.config import load_params

MINI = Path("data/raw/mini")
WHERE = {
    "amass": "AMASS: register at https://amass.is.tue.mpg.de, download the body data "
             "('SMPL-X G' or 'SMPL+H G') and unpack every subset under {path}/",
    "grab": "GRAB: register at https://grab.is.tue.mpg.de, download the sequences and "
            "tools/object_meshes, and unpack them so that {path}/s1/*.npz and "
            "{path}/tools/object_meshes/contact_meshes/*.ply exist",
}


def ensure_dvc(root: Path) -> None:
    if not (root / ".dvc").is_dir():
        subprocess.run([sys.executable, "-m", "dvc", "init", "-q"], cwd=root, check=True)
    config = configparser.ConfigParser()
    config.read(root / ".dvc" / "config")
    for key in ("analytics", "check_update"):
        if config.get("core", key, fallback="true").strip().lower() != "false":
            subprocess.run([sys.executable, "-m", "dvc", "config", f"core.{key}", "false"],
                           cwd=root, check=True)


def missing_inputs(params: dict) -> list[str]:
    """Messages for each selected real data set that is absent (the mini set is generated)."""
    out = []
    for key, path in (params.get("data") or {}).items():
        path = Path(path)
        if MINI in path.parents or path == MINI or key not in WHERE:
            continue
        if not path.is_dir() or not any(path.rglob("*.npz")):
            out.append(f"params.yaml data.{key} = {path}, which holds no .npz files. "
                       + WHERE[key].format(path=path))
    return out


def main() -> int:
    root = Path.cwd()
    ensure_dvc(root)
    problems = missing_inputs(load_params(root / "params.yaml"))
    for msg in problems:
        print(f"error: {msg}", file=sys.stderr)
    if problems:
        print("error: or set data.amass / data.grab back to data/raw/mini/... for the mini "
              "dataset (see README, 'Real data')", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
