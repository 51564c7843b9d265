"""Data-parallel training over torch.distributed (gloo, CPU): two ranks keep identical weights,
match one process holding both ranks' envs, and a two-process stage launches itself, logs and
checkpoints once, and resumes on every rank after a real kill (docs/distributed.md)."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import torch
import yaml

from conftest import REPO, start_stage
from pdc.rl import checkpoint as ckpt
from pdc.rl import distributed

# |parameter(2 ranks x 4 envs) - parameter(1 process x 8 envs)| after the worker's updates
# (PPO: 2 iterations x 2 epochs, one minibatch; DAgger: the same): measured 3.2e-7 (PPO) and
# 2.0e-7 (DAgger) in float32; without the gradient all-reduce the gap is 9.5e-4 and 4.0e-3.
PARAM_TOL = 1e-5
STATS_TOL = 1e-12  # normaliser statistics are float64


def _torchrun(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node=2",
           *args]
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_two_ranks_stay_identical_and_match_one_process(tmp_path):
    done = _torchrun(str(REPO / "tests" / "distributed_worker.py"), str(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    single = subprocess.run([sys.executable, str(REPO / "tests" / "distributed_worker.py"),
                             str(tmp_path)], capture_output=True, text=True, timeout=120,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    assert single.returncode == 0, single.stdout + single.stderr
    r0, r1, one = (torch.load(tmp_path / f"{n}.pt", weights_only=True)
                   for n in ("rank0", "rank1", "single"))
    assert r0["lr"] == r1["lr"] == one["lr"]
    for part in ("policy", "student"):
        for key, value in r0[part].items():
            assert torch.equal(value, r1[part][key]), f"{part}.{key} differs between ranks"
            tol = STATS_TOL if value.dtype == torch.float64 else PARAM_TOL
            gap = float((value.double() - one[part][key].double()).abs().max())
            assert gap <= tol, f"{part}.{key}: 2 ranks vs 1 process differ by {gap:.3g}"


def _section(iterations: int) -> dict:
    return {"seed": 0, "num_envs": 4, "num_threads": 1, "nproc": 2, "dist_backend": "gloo",
            "init_mean_pose": False,
            "model": {"actor_hidden": [64], "critic_hidden": [64]},
            "ppo": {"horizon": 8, "lr": 1e-4, "desired_kl": 0.01, "epochs": 2,
                    "minibatches": 2, "action_sigma": 0.1},
            "runner": {"iterations": iterations, "save_every": 1, "keep_checkpoints": 2,
                       "progress": False}}


def _run_stage(root: Path, motions: Path):
    return start_stage("train_imitator.py", root, params=root / "params.yaml", motions=motions,
                       checkpoints=root / "ckpt", out=root / "model",
                       metrics=root / "metrics.json", plots=root / "train.csv")


def _kill_tree_after(proc, path: Path, timeout: float = 120) -> None:
    """SIGKILL the stage (torchrun, its pid) and its workers once ``path`` exists."""
    deadline = time.time() + timeout
    while time.time() < deadline and not path.exists():
        time.sleep(0.05)
        assert proc.poll() is None, proc.stdout.read()
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    for w in workers:
        try:
            w.send_signal(signal.SIGKILL)
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(workers, timeout=30)


def test_two_process_stage_logs_once_and_every_rank_resumes_after_a_kill(mini_library, tmp_path):
    iterations, samples_per_it = 6, 2 * 4 * 8  # 2 ranks x 4 envs x horizon 8
    (tmp_path / "params.yaml").write_text(
        yaml.safe_dump({"train_imitator": _section(iterations)}))
    folder = tmp_path / "ckpt"
    proc = _run_stage(tmp_path, mini_library)  # nproc 2: the stage starts torchrun itself
    _kill_tree_after(proc, folder / "ckpt_000002.pt")
    left = max(it for it, _ in ckpt.list_checkpoints(folder))
    assert 2 <= left < iterations and not (tmp_path / "metrics.json").exists()
    # rank 1's own part lies beside rank 0's checkpoint: another env state, its own RNGs
    main = ckpt.load_checkpoint(ckpt.checkpoint_path(folder, left))
    own = ckpt.load_checkpoint(ckpt.rank_checkpoint_path(folder, left, 1))
    assert main["world_size"] == 2 and "model" not in own["ppo"]
    assert not torch.equal(main["ppo"]["generator"], own["ppo"]["generator"])
    assert not torch.equal(main["obs"], own["obs"])

    proc = _run_stage(tmp_path, mini_library)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert out.count(f"resumed from {folder / f'ckpt_{left:06d}.pt'}") == 2  # both ranks
    metrics = json.loads((tmp_path / "metrics_details.json").read_text())  # every figure
    assert metrics["iterations"] == iterations
    assert metrics["samples"] == iterations * samples_per_it
    rows = list(csv.DictReader((folder / "history.csv").open()))
    assert [int(r["iteration"]) for r in rows] == list(range(1, iterations + 1))
    assert [int(r["samples"]) for r in rows] == [samples_per_it * (i + 1) for i in range(iterations)]
    assert len(list((folder / "tensorboard").iterdir())) >= 1
    kept = sorted(p.name for p in folder.glob("ckpt_*"))
    assert kept == [f"ckpt_{i:06d}{s}.pt" for i in (iterations - 1, iterations)
                    for s in ("", ".rank1")]


def test_one_process_does_nothing_distributed(monkeypatch):
    for var in ("LOCAL_RANK", "WORLD_SIZE"):
        monkeypatch.delenv(var, raising=False)
    with distributed.process_group("auto"):
        assert not distributed.active() and distributed.world_size() == 1
        assert distributed.rank_seed(7) == 7 and distributed.is_main()
        g = [torch.ones(2, requires_grad=True)]
        g[0].grad = torch.full((2,), 3.0)
        distributed.all_reduce_grads(g)
        assert g[0].grad.tolist() == [3.0, 3.0]
        assert distributed.mean_scalar(0.25) == 0.25


def test_relaunch_execs_torchrun_only_when_asked(monkeypatch):
    calls = []
    monkeypatch.setattr(os, "execv", lambda exe, cmd: calls.append(cmd))
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)  # restored after the test
    for var in ("LOCAL_RANK", "WORLD_SIZE", "PDC_TORCHRUN_ARGS"):
        monkeypatch.delenv(var, raising=False)
    distributed.maybe_relaunch(1, "stages/train_imitator.py", ["--params", "p.yaml"])
    assert calls == []
    distributed.maybe_relaunch(2, "stages/train_imitator.py", ["--params", "p.yaml"])
    assert calls == [[sys.executable, "-m", "torch.distributed.run", "--standalone",
                      "--nproc-per-node=2", "stages/train_imitator.py", "--params", "p.yaml"]]
    # several machines: the same command on each, torchrun's rendezvous from the environment
    monkeypatch.setenv("PDC_TORCHRUN_ARGS", "--nnodes=2 --node-rank=1 --master-addr=head")
    distributed.maybe_relaunch(8, "s.py", [])
    assert calls[-1][3:] == ["--nnodes=2", "--node-rank=1", "--master-addr=head",
                             "--nproc-per-node=8", "s.py"]
    monkeypatch.setenv("LOCAL_RANK", "0")
    monkeypatch.setenv("WORLD_SIZE", "2")
    distributed.maybe_relaunch(2, "stages/train_imitator.py", [])  # a torchrun worker already
    assert len(calls) == 2
    with pytest.raises(ValueError, match="dist_backend"):
        distributed.resolve_backend("mpi")


def test_two_process_distillation_resumes_on_every_rank_after_a_kill(mini_library, tmp_path):
    """distill_prior with nproc 2 (about 35 s on 2 busy cores): DAgger on both ranks, killed
    (SIGKILL, every process) mid-run, then resumed on both ranks from the newest checkpoint,
    one history with no iteration lost or repeated."""
    import dataclasses

    from pdc.config import from_dict
    from pdc.data.motionlib import MotionLibrary
    from pdc.train.imitator import TrainImitatorConfig, make_env, make_policy, save_model

    teacher = tmp_path / "phc_x"
    cfg = from_dict(TrainImitatorConfig, {"num_envs": 2, "num_threads": 1,
                                          "model": {"actor_hidden": [64], "critic_hidden": [16]}})
    env = make_env(cfg, MotionLibrary.load(mini_library))
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    save_model(teacher, policy, {"train_imitator": dataclasses.asdict(cfg),
                                 "obs_dim": env.obs_dim, "act_dim": env.act_dim,
                                 "motions": str(mini_library), "revision": "test"},
               {"success_rate": 0.0, "mpjpe_mm": 0.0, "samples": 0})
    env.sim.close()

    iterations, folder = 5, tmp_path / "ckpt"
    section = {"seed": 0, "num_envs": 4, "num_threads": 1, "torch_threads": 1, "nproc": 2,
               "dist_backend": "gloo",
               "model": {"latent_dim": 8, "encoder_hidden": [32], "decoder_hidden": [32],
                         "prior_hidden": [16]},
               "dagger": {"iterations": iterations, "horizon": 8, "epochs": 1,
                          "minibatches": 2, "save_every": 1, "keep_checkpoints": 10,
                          "progress": False},
               "standing": {"num_steps": 10}}
    (tmp_path / "params.yaml").write_text(yaml.safe_dump({"distill_prior": section}))

    def start():
        return start_stage("distill_prior.py", tmp_path, params=tmp_path / "params.yaml",
                           teacher=teacher, motions=mini_library, checkpoints=folder,
                           out=tmp_path / "model", metrics=tmp_path / "metrics.json",
                           plots=tmp_path / "train.csv")

    _kill_tree_after(start(), folder / "ckpt_000002.pt")
    left = max(it for it, _ in ckpt.list_checkpoints(folder))
    assert 2 <= left < iterations and not (tmp_path / "metrics.json").exists()
    assert ckpt.rank_checkpoint_path(folder, left, 1).is_file()  # rank 1's part beside it
    proc = start()
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert out.count(f"resumed from {folder / f'ckpt_{left:06d}.pt'}") == 2  # both ranks
    metrics = json.loads((tmp_path / "metrics_details.json").read_text())  # every figure
    assert metrics["iterations"] == iterations
    assert metrics["samples"] == iterations * 2 * 4 * 8  # 2 ranks x 4 envs x horizon 8
    rows = list(csv.DictReader((folder / "history.csv").open()))
    assert [int(r["iteration"]) for r in rows] == list(range(1, iterations + 1))
