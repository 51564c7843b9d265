"""The train_imitator stage: training mechanics, the curve, and resuming after a real kill (the
mini run's learning is checked on its results: tests/test_pipeline_learning.py)."""

import csv
import json
import shutil
from pathlib import Path

import pytest
import yaml

from conftest import kill_after_checkpoint, start_stage
from pdc.config import from_dict
from pdc.tools.imitator_curve import evaluate_checkpoints, plot
from pdc.train.imitator import (ImitatorPaths, TrainImitatorConfig, load_imitator,
                                train_imitator)



def _section(iterations: int, save_every: int, **over) -> dict:
    section = {
        "seed": 0, "num_envs": 8, "num_threads": 1,
        "init_mean_pose": False,  # from the T-pose: learning shows within a minute
        "model": {"actor_hidden": [128, 128], "critic_hidden": [128, 128]},
        "ppo": {"horizon": 16, "lr": 1e-4, "desired_kl": 0.01, "epochs": 4, "minibatches": 2,
                "action_sigma": 0.1},
        "runner": {"iterations": iterations, "save_every": save_every, "keep_checkpoints": 2,
                   "progress": False},
    }
    section.update(over)
    return section


def _long_run_repo(mini_library: Path, tmp_path: Path, overrides: dict):
    """A repository root holding the mini motions, a ``params.yaml`` of 2 imitator iterations
    and a ``params-cpu.yaml`` of ``overrides``: (root, params, overrides, the output folders
    for ``cpu_run.run``)."""
    root = tmp_path / "repo"
    (root / "data/processed/motions").mkdir(parents=True)
    shutil.copy(mini_library, root / "data/processed/motions/motions.npz")
    params, over = tmp_path / "params.yaml", tmp_path / "params-cpu.yaml"
    params.write_text(yaml.safe_dump({"train_imitator": _section(iterations=2, save_every=1)}))
    over.write_text(yaml.safe_dump(overrides))
    return root, params, over, dict(results_dir=root / "docs/results",
                                    img_dir=root / "docs/img", root=root)


def _paths(root: Path, motions: Path) -> ImitatorPaths:
    return ImitatorPaths(motions=motions, checkpoints=root / "ckpt", model_dir=root / "model",
                         metrics=root / "metrics.json", plots=root / "train.csv")


def test_training_mechanics_resume_curve_and_other_params(mini_library, tmp_path):
    cfg = from_dict(TrainImitatorConfig, _section(iterations=40, save_every=20))
    m = train_imitator(cfg, _paths(tmp_path, mini_library))
    assert m["samples"] == 40 * 16 * 8
    policy, resolved = load_imitator(tmp_path / "model")
    assert resolved["act_dim"] == 153 and (tmp_path / "model" / "revision.txt").exists()
    rows = list(csv.DictReader((tmp_path / "train.csv").open()))
    assert len(rows) == 40 and float(rows[-1]["samples"]) == m["samples"]
    # a finished run asked for more iterations continues from its last checkpoint
    cfg = from_dict(TrainImitatorConfig, _section(iterations=41, save_every=20))
    assert train_imitator(cfg, _paths(tmp_path, mini_library))["samples"] == 41 * 16 * 8
    # the curve tool evaluates each kept checkpoint and plots success and errors by samples
    rows = evaluate_checkpoints(tmp_path / "ckpt", mini_library)
    assert [r["samples"] for r in rows] == [40 * 16 * 8, 41 * 16 * 8]
    plot(rows, tmp_path / "curve.png", "test")
    assert (tmp_path / "curve.png").stat().st_size > 1000
    # another sigma (or network, or any param but the run's length) starts fresh, the old run
    # kept in runs/ (dvc exp run -S ...); the old params find it again and continue it
    other = _section(iterations=1, save_every=20)
    other["ppo"] = {**other["ppo"], "action_sigma": 0.2}
    assert train_imitator(from_dict(TrainImitatorConfig, other),
                          _paths(tmp_path, mini_library))["samples"] == 1 * 16 * 8
    kept = list((tmp_path / "ckpt" / "runs").iterdir())
    assert len(kept) == 1 and (kept[0] / "ckpt_000041.pt").is_file()
    assert train_imitator(cfg, _paths(tmp_path, mini_library))["samples"] == 41 * 16 * 8
    assert (tmp_path / "ckpt" / "ckpt_000041.pt").is_file()
    # and so does another motion library (a regenerated mini data set): same params, a changed
    # file, the checkpoint's input fingerprint differs
    changed = tmp_path / "motions_changed.npz"
    changed.write_bytes(mini_library.read_bytes() + b"\0")
    same = _section(iterations=1, save_every=20)
    assert train_imitator(from_dict(TrainImitatorConfig, same),
                          _paths(tmp_path, changed))["samples"] == 1 * 16 * 8
    assert len(list((tmp_path / "ckpt" / "runs").iterdir())) == 2


def _run_stage(params: Path, root: Path, motions: Path):
    return start_stage("train_imitator.py", root, params=params, motions=motions,
                       checkpoints=root / "ckpt", out=root / "model",
                       metrics=root / "metrics.json", plots=root / "train.csv")


def test_killed_training_resumes_from_its_last_checkpoint(mini_library, tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"train_imitator": _section(iterations=8, save_every=1)}))
    proc = _run_stage(params, tmp_path, mini_library)
    ckpt = tmp_path / "ckpt"
    done = kill_after_checkpoint(proc, ckpt)  # a real kill, mid-training
    assert not (tmp_path / "metrics.json").exists()
    assert 3 <= done < 8
    proc = _run_stage(params, tmp_path, mini_library)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert f"resumed from {ckpt / f'ckpt_{done:06d}.pt'}" in out
    metrics = json.loads((tmp_path / "metrics_details.json").read_text())
    assert metrics["iterations"] == 8 and metrics["samples"] == 8 * 16 * 8
    history = [int(r["iteration"]) for r in csv.DictReader((ckpt / "history.csv").open())]
    assert history == list(range(1, 9))  # no iteration lost or repeated


def test_cpu_run_trains_in_its_own_folders_and_writes_result_and_curve(mini_library, tmp_path):
    """``python -m pdc.tools.cpu_run train_imitator`` at a tiny size: the long run's overrides
    merged over the section, its own checkpoint and model folders, every kept checkpoint in
    the curve, the result file with samples, hours, cores, command and revision; run again it
    resumes (no new samples) and rewrites the same figures."""
    from pdc.tools.cpu_run import best_row, meets, merge, run
    target = {"success_rate": (">=", 0.95), "mpjpe_mm": ("<=", 40.0)}
    rows = [{"iteration": 1, "samples": 8, "minutes": 1.0, "d": 0.3},
            {"iteration": 2, "samples": 16, "minutes": 2.0, "d": 0.1},
            {"iteration": 3, "samples": 24, "minutes": 3.0, "d": float("nan")},
            {"iteration": 4, "samples": 32, "minutes": 4.0, "d": 0.2}]
    assert best_row(rows, {"d": ("<=", 0.1)}) == {"iteration": 2, "samples": 16,
                                                  "minutes": 2.0, "d": 0.1}
    assert best_row(rows, {"d": (">=", 0.1)})["iteration"] == 1
    assert best_row(rows, {"e": ("<=", 0.1)}) is None and best_row(rows, {}) is None
    assert meets({"success_rate": 0.95, "mpjpe_mm": 40.0}, target)
    assert not meets({"success_rate": 1.0, "mpjpe_mm": 41.0}, target)
    assert merge({"a": {"b": 1, "c": 2}, "d": 3}, {"a": {"c": 5}}) == {"a": {"b": 1, "c": 5},
                                                                       "d": 3}
    root, params, overrides, out = _long_run_repo(mini_library, tmp_path, {
        "train_imitator": {"runner": {"iterations": 4, "save_every": 2, "keep_checkpoints": 5}}})
    r = run("train_imitator", params, overrides, **out)
    assert (root / "checkpoints/phc_x_cpu/ckpt_000004.pt").exists()
    assert (root / "models/phc_x_cpu/policy.pt").exists()
    assert [c["samples"] for c in r["curve"]] == [2 * 16 * 8, 4 * 16 * 8]
    assert r["samples"] == 4 * 16 * 8 and r["hours"] > 0 and r["seconds"] > 0 and r["cores"] >= 1
    assert r["command"] == "python -m pdc.tools.cpu_run train_imitator"
    assert r["overrides"]["runner"]["iterations"] == 4 and r["revision"]
    assert r["target"] == {"success_rate": ">= 0.95", "mpjpe_mm": "<= 40"}
    reached = [c for c in r["curve"] if meets(c, target)]
    assert r["target_reached_at"] == (None if not reached else
                                      {k: reached[0][k] for k in ("iteration", "samples",
                                                                  "minutes")})
    assert r["best"]["success_rate"] == max(c["success_rate"] for c in r["curve"])
    saved = json.loads((root / "docs/results/phc_x_cpu.json").read_text())
    assert saved["metrics"]["success_rate"] == r["metrics"]["success_rate"]
    assert 0 < r["curve"][0]["minutes"] <= r["curve"][1]["minutes"]
    assert (root / "docs/img/phc_x_cpu_run.png").stat().st_size > 5000
    again = run("train_imitator", params, overrides, **out)
    assert again["samples"] == r["samples"] and again["hours"] == r["hours"]
    assert again["metrics"] == r["metrics"]


def test_cpu_run_train_only_trains_and_writes_no_result_until_run_again(mini_library, tmp_path):
    """``--train-only``: the model folder (a teacher for the next run in the chain) and no
    result file or curve; run again without it, it trains nothing more and writes both."""
    from pdc.tools.cpu_run import main, run
    root, params, overrides, out = _long_run_repo(mini_library, tmp_path, {})
    r = run("train_imitator", params, overrides, train_only=True, **out)
    assert r["train_only"] and r["samples"] == 2 * 16 * 8 and "success_rate" in r["metrics"]
    assert (root / "models/phc_x_cpu/policy.pt").exists()
    assert not (root / "docs/results").exists() and not (root / "docs/img").exists()
    full = run("train_imitator", params, overrides, **out)
    assert full["samples"] == r["samples"] and full["metrics"] == r["metrics"]
    assert (root / "docs/results/phc_x_cpu.json").exists()
    with pytest.raises(SystemExit):
        main(["train_imitator", "--train-only", "--tag", "bad tag"])


def test_cpu_run_from_a_checkpoint_starts_an_experiment_there_under_its_own_params(
        mini_library, tmp_path):
    """``--from CKPT`` (with ``--tag``): the experiment continues CKPT's weights and iteration
    count under its own params (a changed sigma, a fresh run for a plain resume); the long run's
    folder is untouched; without a tag, or from a file that is not a checkpoint, a clear
    error."""
    from pdc.rl.checkpoint import latest_checkpoint, load_checkpoint
    from pdc.tools.cpu_run import run
    root, params, overrides, out = _long_run_repo(mini_library, tmp_path, {})
    run("train_imitator", params, overrides, train_only=True, **out)
    source = latest_checkpoint(root / "checkpoints/phc_x_cpu")
    lever = tmp_path / "lever.yaml"
    lever.write_text(yaml.safe_dump({"train_imitator": {
        "runner": {"iterations": 3}, "ppo": {"action_sigma": 0.05}}}))
    r = run("train_imitator", params, lever, tag="lever", warm_from=source, train_only=True,
            **out)
    assert r["samples"] == 3 * 16 * 8  # CKPT's 2 iterations and one more
    folder = root / "checkpoints/phc_x_cpu_lever"
    rows = list(csv.DictReader((folder / "history.csv").open()))
    assert [int(row["iteration"]) for row in rows] == [3]
    saved = load_checkpoint(latest_checkpoint(folder))
    assert saved["iteration"] == 3
    assert saved["config"]["train_imitator"]["ppo"]["action_sigma"] == 0.05
    assert latest_checkpoint(root / "checkpoints/phc_x_cpu") == source  # left as it was
    # at another env count the envs' own state (8 bodies and episodes for 4 envs) cannot
    # load: the experiment keeps the weights and the iteration count, and starts fresh episodes
    fewer = tmp_path / "fewer.yaml"
    fewer.write_text(yaml.safe_dump({"train_imitator": {"num_envs": 4,
                                                        "runner": {"iterations": 3}}}))
    r = run("train_imitator", params, fewer, tag="fewer", warm_from=source, train_only=True,
            **out)
    assert r["samples"] == 2 * 16 * 8 + 16 * 4
    seeded = load_checkpoint(root / "checkpoints/phc_x_cpu_fewer" / source.name)
    assert seeded["env"] is None and seeded["obs"] is None
    assert seeded["config"]["train_imitator"]["num_envs"] == 4
    with pytest.raises(SystemExit, match="only for an experiment"):
        run("train_imitator", params, lever, warm_from=source, train_only=True, **out)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(SystemExit, match="junk.pt: not a readable checkpoint"):
        run("train_imitator", params, lever, tag="other", warm_from=tmp_path / "junk.pt",
            train_only=True, **out)


def test_input_fingerprints_follow_weights_and_data_not_reports(tmp_path):
    """A folder's fingerprint changes with its weights, data and scenes, not with the metrics
    or README an evaluation rewrites beside them; a checkpoint without fingerprints (older
    than them) is accepted."""
    from pdc.train.resume import changed_inputs, fingerprint, input_fingerprints
    prior = tmp_path / "prior"
    prior.mkdir()
    (prior / "pulse.pt").write_bytes(b"weights")
    (prior / "metrics.json").write_text("{}")
    before = fingerprint(prior)
    (prior / "metrics.json").write_text('{"success_rate": 1}')
    (prior / "README.md").write_text("re-evaluated")
    assert fingerprint(prior) == before
    (prior / "pulse.pt").write_bytes(b"retrained")
    assert fingerprint(prior) != before
    now = input_fingerprints({"prior": prior, "absent": tmp_path / "missing.npz"})
    assert set(now) == {"prior"}
    assert changed_inputs({"prior": before}, now) == ["input prior"]
    assert changed_inputs(None, now) == [] and changed_inputs({"prior": now["prior"]}, now) == []


def test_cpu_run_experiments_run_beside_the_long_run_never_over_it():
    """``--tag``: an experiment's folders and files are ``<name>_cpu_<tag>``; a tag that is not
    a plain name (a path, a space) is refused by name before anything is written."""
    from pdc.tools.cpu_run import RUNS, main, run_name
    assert run_name(RUNS["train_oracle"]) == "tabletop_state_cpu"
    assert run_name(RUNS["train_oracle"], "basis16") == "tabletop_state_cpu_basis16"
    for bad in ("../x", "a b", "-x"):
        with pytest.raises(SystemExit, match="--tag"):
            run_name(RUNS["train_imitator"], bad)
    with pytest.raises(SystemExit, match="--tag"):
        main(["train_oracle", "--tag", "../../docs"])
