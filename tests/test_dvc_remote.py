"""Sharing outputs through a DVC remote (README, "Sharing cached artifacts (DVC remote)").

A round trip on the first two stages of the pipeline: clone the repository's committed HEAD,
run ``mini_data`` and ``retarget`` there, add a local-directory remote and push; clone that
clone (the same commit), pull, and check that ``dvc status`` is clean and that ``dvc repro``
runs no stage and touches no output. About 15 s on 2 free cores (the two stages run once).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("mini_data", "retarget")
OUTPUTS = ("data/raw/mini/amass", "data/raw/mini/grab", "data/processed/motions/motions.npz")
GIT_USER = ["-c", "user.name=pdc-test", "-c", "user.email=pdc-test@localhost",
            "-c", "commit.gpgsign=false"]


def _requirements() -> str | None:
    """Why the round trip cannot run here, or None."""
    if shutil.which("git") is None:
        return "git is not installed"
    if importlib.util.find_spec("dvc") is None:
        return "dvc is not installed in this Python (pip install -e .)"
    probe = subprocess.run(["git", "rev-parse", "--verify", "HEAD"], cwd=ROOT,
                           capture_output=True, text=True)
    if probe.returncode != 0:
        return f"git cannot read a commit in {ROOT}: {probe.stderr.strip()[:200]}"
    return None


def _env(tmp: Path, clone: Path) -> dict:
    env = dict(os.environ)
    env.update({
        # stage commands call `python`: this interpreter, importing the clone's own code
        "PATH": os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")]),
        "PYTHONPATH": str(clone),
        # no __pycache__ inside the clone: DVC would count it in the pdc/ folder dependencies
        "PYTHONDONTWRITEBYTECODE": "1",
        # DVC's per-user and per-machine state and config kept out of the way
        "DVC_NO_ANALYTICS": "1",
        "DVC_SITE_CACHE_DIR": str(tmp / "dvc-site"),
        "DVC_GLOBAL_CONFIG_DIR": str(tmp / "dvc-global"),
        "DVC_SYSTEM_CONFIG_DIR": str(tmp / "dvc-system"),
    })
    env.pop("DVC_CACHE_DIR", None)
    return env


def _run(cmd: list[str], cwd: Path, env: dict) -> str:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{' '.join(cmd)} (in {cwd}) failed:\n{out}"
    return out


def _dvc(*args: str, cwd: Path, env: dict) -> str:
    return _run([sys.executable, "-m", "dvc", *args], cwd, env)


def _git(*args: str, cwd: Path, env: dict) -> str:
    return _run(["git", *GIT_USER, *args], cwd, env)


def _files(clone: Path) -> dict[str, tuple[str, int]]:
    """Every output file of the two stages: path -> (md5, mtime in ns)."""
    out = {}
    for rel in OUTPUTS:
        path = clone / rel
        for f in sorted([path] if path.is_file() else path.rglob("*")):
            if f.is_file():
                out[str(f.relative_to(clone))] = (hashlib.md5(f.read_bytes()).hexdigest(),
                                                  f.stat().st_mtime_ns)
    return out


@pytest.mark.skipif(_requirements() is not None, reason=str(_requirements()))
def test_push_then_pull_into_a_fresh_clone_reruns_nothing(tmp_path):
    remote, first, second = tmp_path / "remote", tmp_path / "first", tmp_path / "second"

    # -- one clone: run the stages, add the remote, push ------------------------------------
    env = _env(tmp_path, first)
    _run(["git", "clone", "-q", str(ROOT), str(first)], tmp_path, env)
    from pdc.tools.dvc_setup import ensure_dvc
    ensure_dvc(first)  # what `make run` does first (a no-op where .dvc/ is committed)
    _dvc("repro", STAGES[-1], cwd=first, env=env)
    made = _files(first)
    assert made and "data/processed/motions/motions.npz" in made
    _dvc("remote", "add", "-d", "shared", str(remote), cwd=first, env=env)
    pushed = _dvc("push", "--with-deps", STAGES[-1], cwd=first, env=env)
    assert any(remote.rglob("*")), f"dvc push sent nothing:\n{pushed}"
    # the remote's config and the lock of what was run, committed: the lock names the outputs
    _git("add", "-A", cwd=first, env=env)
    if _run(["git", "status", "--porcelain"], first, env).strip():
        _git("commit", "-q", "-m", "outputs of mini_data and retarget, DVC remote", cwd=first,
             env=env)

    # -- a fresh clone of that commit: pull, then nothing to do ------------------------------
    env = _env(tmp_path, second)
    _run(["git", "clone", "-q", str(first), str(second)], tmp_path, env)
    assert _run(["git", "rev-parse", "HEAD"], second, env) == \
        _run(["git", "rev-parse", "HEAD"], first, env)
    assert not (second / "data/processed/motions/motions.npz").exists()
    _dvc("pull", "--with-deps", STAGES[-1], cwd=second, env=env)
    pulled = _files(second)
    assert {k: v[0] for k, v in pulled.items()} == {k: v[0] for k, v in made.items()}

    status = _dvc("status", "--json", *STAGES, cwd=second, env=env)
    assert json.loads(status.strip() or "{}") == {}, f"dvc status not clean:\n{status}"

    repro = _dvc("repro", STAGES[-1], cwd=second, env=env)
    assert "Running stage" not in repro, f"dvc repro re-ran a stage:\n{repro}"
    for stage in STAGES:
        assert f"Stage '{stage}' didn't change" in repro, repro
    assert _files(second) == pulled, "dvc repro touched an output"
    assert not _run(["git", "status", "--porcelain"], second, env).strip(), \
        "dvc repro changed a tracked file (dvc.lock or a metric)"


TINY_IMITATOR = ["train_imitator.num_envs=4", "train_imitator.num_threads=1",
                 "train_imitator.torch_threads=1", "train_imitator.runner.iterations=2",
                 "train_imitator.runner.save_every=1", "train_imitator.runner.keep_checkpoints=2",
                 "train_imitator.ppo.horizon=8", "train_imitator.model.actor_hidden=[32]",
                 "train_imitator.model.critic_hidden=[32]", "mini_data.duration_scale=0.5"]


@pytest.mark.skipif(_requirements() is not None, reason=str(_requirements()))
def test_an_experiment_with_a_changed_param_runs_and_keeps_the_baseline_run(tmp_path):
    """``dvc exp run -S train_imitator.ppo.action_sigma=0.7`` on a committed baseline (a tiny
    imitator): it runs to its end with no environment variable, params.yaml differs from the
    baseline's by that one line, the baseline's checkpoints wait in checkpoints/phc_x/runs/,
    and the baseline's params back find them: the stage continues that run (nothing left to
    train) and writes the baseline's headline again. About a minute on 2 free cores."""
    from dvc.utils.hydra import apply_overrides

    from pdc.rl.checkpoint import list_checkpoints
    from pdc.tools.dvc_setup import ensure_dvc

    clone = tmp_path / "clone"
    env = _env(tmp_path, clone)
    env.pop("PDC_ON_CHANGED_PARAMS", None)
    _run(["git", "clone", "-q", str(ROOT), str(clone)], tmp_path, env)
    ensure_dvc(clone)
    apply_overrides(str(clone / "params.yaml"), TINY_IMITATOR)  # as dvc exp run -S writes
    _dvc("repro", "train_imitator", cwd=clone, env=env)
    _git("add", "-A", cwd=clone, env=env)
    _git("commit", "-q", "-m", "a tiny imitator", cwd=clone, env=env)
    baseline = (clone / "metrics/phc_x.json").read_text()
    folder = clone / "checkpoints/phc_x"
    assert [it for it, _ in list_checkpoints(folder)] == [1, 2]

    out = _dvc("exp", "run", "train_imitator", "-S", "train_imitator.ppo.action_sigma=0.7",
               cwd=clone, env=env)
    assert "Running stage 'train_imitator'" in out, out
    diff = _run(["git", "diff", "-U0", "params.yaml"], clone, env).splitlines()
    changed = [line for line in diff if line[:1] in "+-" and line[:3] not in ("+++", "---")]
    assert len(changed) == 2 and "action_sigma: 0.7" in changed[1], diff
    assert [it for it, _ in list_checkpoints(folder)] == [1, 2]  # the experiment's own run
    kept = list((folder / "runs").iterdir())
    assert len(kept) == 1 and [it for it, _ in list_checkpoints(kept[0])] == [1, 2]
    assert "0.7" in _dvc("exp", "show", "--no-pager", "--csv", cwd=clone, env=env)

    _git("checkout", "params.yaml", cwd=clone, env=env)  # the baseline's params back
    out = _dvc("repro", "train_imitator", cwd=clone, env=env)
    assert f"resumed from {Path('checkpoints/phc_x/ckpt_000002.pt')}" in out, out
    assert (clone / "metrics/phc_x.json").read_text() == baseline
    assert [p.name for p in (folder / "runs").iterdir()] != [kept[0].name]  # the 0.7 run kept
