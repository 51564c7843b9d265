"""Prepare DVC before ``dvc repro`` (``make run`` calls this): initialise it where a checkout has
no ``.dvc/``, keep it offline (no analytics, no update checks), and check that the input data set
that ``params.yaml`` selects is present, with one clear message where it is not.

    python -m pdc.tools.dvc_setup                   # the above
    python -m pdc.tools.dvc_setup --params-layout   # rewrite params.yaml as DVC writes it back

``dvc exp run -S a.b=1`` rewrites the whole params file through ruamel.yaml (a flow list such
as ``[256, 256]`` comes back one item a line, a flow map wider than 80 columns is wrapped):
``params.yaml`` is kept in that layout, so an experiment's diff of it is the changed line alone
(``written_back``; tests/test_params.py checks it)."""

from __future__ import annotations

import configparser
import shutil
import subprocess
import sys
import tempfile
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


def written_back(path: Path, override: str | None = None) -> str:
    """The text of params file ``path`` as ``dvc exp run -S`` writes it back: after
    ``override`` (``a.b=1``), or after setting its first scalar to its own value (nothing
    changed) when None."""
    from dvc.utils.hydra import apply_overrides
    if override is None:
        section, values = next(iter(load_params(path).items()))
        key, value = next((k, v) for k, v in values.items() if not isinstance(v, (dict, list)))
        override = f"{section}.{key}={value!r}" if isinstance(value, str) else \
            f"{section}.{key}={str(value).lower() if isinstance(value, bool) else value}"
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / Path(path).name
        shutil.copy(path, copy)
        apply_overrides(str(copy), [override])
        return copy.read_text()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--params-layout"]:
        path = Path("params.yaml")
        path.write_text(written_back(path))
        return 0
    if argv:
        print(__doc__, file=sys.stderr)
        return 2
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
