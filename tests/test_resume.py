"""A training stage's checkpoint folder under changed params (``pdc.train.resume``): the same
params continue the run at its top; other params or inputs keep that run in ``runs/<key>/`` and
start fresh, or continue a run of theirs kept there; under two ranks rank 0 moves the folders
once and both ranks then read the same run."""

from __future__ import annotations

import dataclasses
import json
import os
import socket

import torch.multiprocessing as mp

from pdc.config import from_dict
from pdc.rl.checkpoint import latest_checkpoint, list_checkpoints, save_checkpoint
from pdc.train.imitator import TrainImitatorConfig
from pdc.train.resume import RUNS, check_resumable, recorded_run, run_key

SECTION = "train_imitator"
INPUTS = {"motions": "a" * 64}


def _cfg(**over) -> TrainImitatorConfig:
    return from_dict(TrainImitatorConfig, {"num_envs": 2, **over})


def _write_run(folder, cfg, inputs=INPUTS, iteration=1, history="iteration\n1\n"):
    """A run's files as the runner leaves them: a checkpoint of ``cfg``, history, TensorBoard."""
    save_checkpoint(folder, iteration, {"config": {SECTION: dataclasses.asdict(cfg),
                                                   "input_sha256": dict(inputs)}}, 3)
    (folder / "history.csv").write_text(history)
    (folder / "tensorboard").mkdir(exist_ok=True)
    (folder / "untrained_metrics.json").write_text("{}")


def _top(folder) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_the_same_params_continue_the_run_in_place(tmp_path):
    """Breaks if a resume under the same params, or with only the run's length changed, moves
    or drops the checkpoints."""
    cfg = _cfg()
    _write_run(tmp_path, cfg)
    check_resumable(tmp_path, cfg, SECTION, INPUTS)
    longer = _cfg(runner={"iterations": 999, "save_every": 7}, num_threads=3)
    check_resumable(tmp_path, longer, SECTION, INPUTS)
    assert latest_checkpoint(tmp_path).name == "ckpt_000001.pt"
    assert (tmp_path / "history.csv").read_text() == "iteration\n1\n"
    assert not (tmp_path / RUNS).exists()
    assert json.loads((tmp_path / "run.json").read_text())[SECTION]["runner"]["iterations"] == 999


def test_a_param_added_since_counts_at_its_default(tmp_path):
    """A checkpoint written before a param existed continues when the param has its default,
    and is kept aside when it does not."""
    cfg = _cfg()
    old = dataclasses.asdict(cfg)
    del old["env"]["reset_pose_noise"]  # as written by an older version of the code
    save_checkpoint(tmp_path, 1, {"config": {SECTION: old}}, 2)
    check_resumable(tmp_path, cfg, SECTION, INPUTS)
    assert latest_checkpoint(tmp_path) is not None
    check_resumable(tmp_path, _cfg(env={"reset_pose_noise": 0.1}), SECTION, INPUTS)
    assert latest_checkpoint(tmp_path) is None
    kept = list((tmp_path / RUNS).iterdir())
    assert len(kept) == 1 and latest_checkpoint(kept[0]) is not None


def test_other_params_start_fresh_and_the_old_run_is_found_again(tmp_path):
    """``dvc exp run -S train_imitator.ppo.action_sigma=0.7`` then back: the experiment starts
    from nothing, the baseline's run waits in runs/<its key>/ and continues where it stopped
    when its params come back (the experiment's run kept in turn). Breaks if an experiment
    extends, refuses or deletes another params' run."""
    base, exp = _cfg(), _cfg(ppo={"action_sigma": 0.7})
    _write_run(tmp_path, base, iteration=4, history="iteration\n1\n2\n3\n4\n")
    check_resumable(tmp_path, exp, SECTION, INPUTS)
    assert _top(tmp_path) == {RUNS, "run.json"}  # a fresh start: no checkpoint, no history
    key = run_key(dataclasses.asdict(base), TrainImitatorConfig, INPUTS)[:12]
    assert [it for it, _ in list_checkpoints(tmp_path / RUNS / key)] == [4]
    assert (tmp_path / RUNS / key / "untrained_metrics.json").is_file()

    _write_run(tmp_path, exp, iteration=2)  # the experiment trains ...
    check_resumable(tmp_path, base, SECTION, INPUTS)  # ... and the baseline's params return
    assert [it for it, _ in list_checkpoints(tmp_path)] == [4]
    assert (tmp_path / "history.csv").read_text() == "iteration\n1\n2\n3\n4\n"
    assert recorded_run(tmp_path, SECTION)[0]["ppo"]["action_sigma"] == base.ppo.action_sigma
    kept = [p.name for p in (tmp_path / RUNS).iterdir()]
    assert kept == [run_key(dataclasses.asdict(exp), TrainImitatorConfig, INPUTS)[:12]]


def test_other_inputs_start_fresh(tmp_path):
    """A regenerated motion library (another fingerprint) does not continue the old run."""
    cfg = _cfg()
    _write_run(tmp_path, cfg)
    check_resumable(tmp_path, cfg, SECTION, {"motions": "b" * 64})
    assert latest_checkpoint(tmp_path) is None and len(list((tmp_path / RUNS).iterdir())) == 1


def test_a_run_without_checkpoints_is_known_by_its_run_json(tmp_path):
    """A run stopped before its first checkpoint leaves its untrained figures; other params
    must not reuse them (run.json says whose they are)."""
    check_resumable(tmp_path, _cfg(), SECTION, INPUTS)
    (tmp_path / "untrained_metrics.json").write_text("{}")
    check_resumable(tmp_path, _cfg(seed=5), SECTION, INPUTS)
    assert not (tmp_path / "untrained_metrics.json").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rank(rank: int, port: int, folder: str, out: str) -> None:
    import torch.distributed as dist
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    dist.init_process_group("gloo", rank=rank, world_size=2)
    try:
        from pathlib import Path
        cfg = _cfg(ppo={"action_sigma": 0.7})
        check_resumable(Path(folder), cfg, SECTION, INPUTS)
        found = latest_checkpoint(Path(folder))
        Path(out, f"rank{rank}.json").write_text(json.dumps(
            {"checkpoint": found.name if found else None,
             "kept": sorted(p.name for p in (Path(folder) / RUNS).iterdir())}))
    finally:
        dist.destroy_process_group()


def test_two_ranks_see_one_settled_folder(tmp_path):
    """Under torch.distributed rank 0 keeps the old run aside once and the other rank waits
    for it: both start fresh, one folder kept. Breaks if a rank reads the folder before it is
    settled (it would resume the old run) or both move it."""
    folder, out = tmp_path / "ckpt", tmp_path / "out"
    folder.mkdir()
    out.mkdir()
    _write_run(folder, _cfg(), iteration=3)
    mp.start_processes(_rank, args=(_free_port(), str(folder), str(out)), nprocs=2,
                       start_method="spawn")
    seen = [json.loads((out / f"rank{r}.json").read_text()) for r in (0, 1)]
    assert seen[0] == seen[1] and seen[0]["checkpoint"] is None and len(seen[0]["kept"]) == 1
