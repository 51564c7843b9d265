"""Every stage's deps in dvc.yaml cover the code it runs (``pdc.tools.stage_deps``): a library
file a stage imports, anywhere in its import graph, is among its deps, so changing it reruns
that stage, and a file it does not import is not, so changing it reruns nothing else."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
import yaml

from pdc.tools.stage_deps import check, closure, compress, rewrite

REPO = Path(__file__).resolve().parents[1]

# What the hand-kept lists of dvc.yaml at ac377c7 missed (each stage also missed the
# __init__.py of the packages on its path).
DRIFT = {
    "synth_kitchens": [*(f"pdc/sim/{m}.py" for m in ("base", "cpu", "factory", "frames",
                                                     "layout", "state", "warp")),
                       *(f"pdc/vision/{m}.py" for m in ("factory", "overlays", "render", "view",
                                                        "warp_render")),
                       "pdc/humanoid/skeleton.py", "pdc/humanoid/smplx_model.py",
                       "pdc/data/rotations.py", "pdc/envs/arrays.py", "pdc/io.py"],
    **{stage: ["pdc/envs/imitation.py", "pdc/envs/imitation_terms.py",
               "pdc/eval/imitation.py", "pdc/train/imitator.py", "pdc/data/npz.py"]
       for stage in ("train_oracle", "train_tabletop", "train_kitchen")},
    "distill_prior": ["pdc/data/npz.py"],
}


def test_every_stage_lists_exactly_the_library_code_it_runs():
    """Breaks when a stage (or a module it reaches) imports a pdc/ file its deps do not name,
    or stops importing one they still name: run ``python -m pdc.tools.stage_deps --write``."""
    text = (REPO / "dvc.yaml").read_text()
    assert check(REPO, text) == [], "python -m pdc.tools.stage_deps --write"
    assert rewrite(REPO, text) == text, "python -m pdc.tools.stage_deps --write"


def test_the_drift_of_the_hand_kept_lists_is_caught():
    """The check, run on the lists dvc.yaml held at ac377c7, names every file they missed."""
    old = subprocess.run(["git", "show", "ac377c7:dvc.yaml"], cwd=REPO, capture_output=True,
                         text=True)
    if old.returncode != 0:
        pytest.skip("ac377c7 is not in this clone's history")
    found = set(check(REPO, old.stdout))
    for stage, files in DRIFT.items():
        for f in [*files, "pdc/__init__.py"]:
            assert f"{stage}: missing {f}" in found
    fixed = rewrite(REPO, old.stdout)
    assert check(REPO, fixed) == []
    for name, stage in yaml.safe_load(fixed)["stages"].items():  # data and model deps kept
        before = yaml.safe_load(old.stdout)["stages"][name]["deps"]
        assert [d for d in stage["deps"] if not d.startswith("pdc")] == \
            [d for d in before if not d.startswith("pdc")]


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_the_closure_follows_every_kind_of_import(tmp_path):
    """Module-level and function-level imports, ``from pkg import submodule``, relative imports,
    the parent packages' __init__.py (and what they import), a data file a module names;
    not a module nothing imports. Breaks if any of these is dropped from the graph."""
    _write(tmp_path, {
        "stages/s.py": "from pdc.a import b\n\ndef main():\n    import pdc.c.d\n",
        "pdc/__init__.py": "",
        "pdc/a/__init__.py": "from pdc import top\n",
        "pdc/a/b.py": "from . import sib\nfrom .sub.deep import f\n",
        "pdc/a/sib.py": "TABLE = 'table.json'\n",
        "pdc/a/table.json": "{}",
        "pdc/a/unused.json": "{}",
        "pdc/a/sub/__init__.py": "",
        "pdc/a/sub/deep.py": "def f():\n    from ..other import g\n",
        "pdc/a/other.py": "",
        "pdc/top.py": "",
        "pdc/c/__init__.py": "",
        "pdc/c/d.py": "",
        "pdc/c/never.py": "",
    })
    got = {p.as_posix() for p in closure(tmp_path, Path("stages/s.py"))}
    assert got == {"pdc/__init__.py", "pdc/a/__init__.py", "pdc/a/b.py", "pdc/a/sib.py",
                   "pdc/a/table.json", "pdc/a/sub/__init__.py", "pdc/a/sub/deep.py",
                   "pdc/a/other.py", "pdc/top.py", "pdc/c/__init__.py", "pdc/c/d.py"}
    # a folder stands for its files only where the stage runs all of them
    assert compress(tmp_path, {Path(p) for p in got}) == [
        "pdc/__init__.py", "pdc/a/__init__.py", "pdc/a/b.py", "pdc/a/other.py", "pdc/a/sib.py",
        "pdc/a/sub", "pdc/a/table.json", "pdc/c/__init__.py", "pdc/c/d.py", "pdc/top.py"]


def test_check_names_a_dropped_or_extra_dep_and_write_fixes_both(tmp_path):
    """A dvc.yaml whose stage lists a file it does not run and lacks one it runs: --check names
    both; --write lists the closure, keeps the data deps and every other line."""
    _write(tmp_path, {"stages/s.py": "import pdc.x\n", "pdc/__init__.py": "",
                      "pdc/x.py": "", "pdc/y.py": ""})
    text = ("stages:\n  s:\n    cmd: python stages/s.py --out o  # the stage\n    deps:\n"
            "      - stages/s.py\n      - pdc/y.py\n      - data/in.npz\n    outs:\n      - o\n")
    assert check(tmp_path, text) == ["s: missing pdc/__init__.py", "s: missing pdc/x.py",
                                     "s: not run pdc/y.py"]
    fixed = rewrite(tmp_path, text)
    assert fixed == text.replace("      - pdc/y.py\n", "      - pdc/__init__.py\n"
                                 "      - pdc/x.py\n")
    assert check(tmp_path, fixed) == []
