"""Shared fixtures. Real AMASS samples live in ../shared/fixtures (never in the repo); tests that
need them skip when that folder is absent, except under CI (``CI=true``), where a missing
fixture fails the test instead of skipping it silently."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def resolve_dvc_template(value: str, params: dict) -> str:
    """A dvc.yaml path with its ${section.key} templates filled from the params."""
    def lookup(m):
        node = params
        for part in m.group(1).split("."):
            node = node[part]
        return str(node)
    return re.sub(r"\$\{([\w.]+)\}", lookup, value)


FIXTURES = REPO.parent / "shared" / "fixtures"


@pytest.fixture(scope="session")
def amass_fixtures() -> Path:
    path = FIXTURES / "amass"
    if not (path / "ACCAD_C3_Run_stageii_smplx.npz").is_file():
        why = f"the real AMASS samples are missing ({path} has no ACCAD_C3_Run_stageii_smplx.npz)"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{why}: under CI=true the tests that read them must run, not skip; "
                        "put ../shared/fixtures/amass beside the checkout", pytrace=False)
        pytest.skip(why)
    return path


@pytest.fixture(scope="session")
def mini_library(tmp_path_factory) -> Path:
    """A motion library retargeted from the generated mini data set (short clips), on disk."""
    from pdc.data.build_library import build_motion_library
    from pdc.data.mini import MiniDataConfig, generate_mini
    from pdc.data.retarget import RetargetConfig

    root = tmp_path_factory.mktemp("mini")
    generate_mini(root / "raw", MiniDataConfig(duration_scale=0.5))
    build_motion_library(root / "raw" / "amass", root / "raw" / "grab", root / "motions",
                         RetargetConfig(), progress=False)
    return root / "motions" / "motions.npz"


def start_stage(script: str, cwd: Path, **flags) -> "subprocess.Popen":
    """Run ``stages/<script>`` in a subprocess with ``--flag value`` arguments (underscores in
    names become dashes); output captured as text."""
    import os
    import subprocess
    import sys

    cmd = [sys.executable, str(REPO / "stages" / script)]
    for name, value in flags.items():
        cmd += [f"--{name.replace('_', '-')}", str(value)]
    return subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env={**os.environ, "PYTHONPATH": str(REPO)})


def kill_after_checkpoint(proc, folder: Path, iteration: int = 3, timeout: float = 120) -> int:
    """SIGKILL ``proc`` once checkpoint ``iteration`` exists in ``folder`` (a real kill,
    mid-training); return the newest checkpoint's iteration left behind."""
    import signal
    import time

    deadline = time.time() + timeout
    while time.time() < deadline and not (folder / f"ckpt_{iteration:06d}.pt").exists():
        time.sleep(0.05)
        assert proc.poll() is None, proc.stdout.read()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return max(int(p.stem.split("_")[1]) for p in folder.glob("ckpt_*.pt"))


# The files that take longest run first, so the two xdist workers (``make test``: ``-n 2 --dist
# loadfile``) finish together instead of one of them running a long file alone at the end.
LONG_FILES = ("test_train_imitator.py", "test_kitchen_task.py", "test_distributed.py",
              "test_kitchens.py", "test_train_tabletop.py", "test_distill_prior.py",
              "test_tabletop.py", "test_evaluate.py", "test_plan.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONG_FILES)))  # stable
