"""The README's generated tables (``python -m pdc.tools.readme_tables``) are the committed files'
figures: the long CPU runs' table from ``docs/results/*.json`` and the fresh clone's from
``metrics/*.json``. Breaks caught: a figure edited by hand in README.md, a rerun stage or long
run whose files changed without ``--write``, a marker comment removed."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from pdc.tools import readme_tables as T

ROOT = Path(__file__).resolve().parents[1]


def test_the_readmes_tables_are_what_the_command_prints():
    bad = T.differences((ROOT / "README.md").read_text(encoding="utf-8"), T.blocks(ROOT))
    assert not bad, ("README.md's generated tables differ from the files: "
                     f"{bad}; run python -m pdc.tools.readme_tables --write")


def _copy(tmp_path: Path) -> Path:
    for rel in ("README.md", "docs/results", "docs/img", "metrics"):
        src, dst = ROOT / rel, tmp_path / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        (shutil.copytree if src.is_dir() else shutil.copy)(src, dst)
    return tmp_path


def test_a_changed_file_or_an_edited_readme_is_caught(tmp_path):
    root = _copy(tmp_path)
    assert T.main(["--root", str(root), "--write"]) == 0  # in line with the copied files
    assert T.main(["--root", str(root), "--check"]) == 0
    # a rerun stage: one headline figure changes
    path = next(p for p in sorted((root / "metrics").glob("*.json"))
                if not p.stem.endswith("_details") and json.loads(p.read_text()))
    row = json.loads(path.read_text())
    key = next(iter(row))
    row[key] = 12345.0
    path.write_text(json.dumps(row))
    bad = T.differences((root / "README.md").read_text(), T.blocks(root))
    assert bad == ["fresh-clone: README.md's copy differs from the files"], bad
    assert T.main(["--root", str(root), "--check"]) == 1
    # --write brings the README back in line, and puts the new figure in it
    assert T.main(["--root", str(root), "--write"]) == 0
    assert T.main(["--root", str(root), "--check"]) == 0
    assert "12,345" in (root / "README.md").read_text()
    # a long run's result changed
    result = root / "docs" / "results" / "phc_x_cpu.json"
    r = json.loads(result.read_text())
    r["metrics"]["success_rate"] = 0.5
    result.write_text(json.dumps(r))
    assert T.differences((root / "README.md").read_text(), T.blocks(root)) == [
        "cpu-results: README.md's copy differs from the files"]


def test_a_missing_block_is_named():
    assert T.differences("no markers here", {"fresh-clone": "x"}) == [
        f"fresh-clone: no block between '{T.marker('fresh-clone')}' and "
        "'<!-- end fresh-clone -->'"]
