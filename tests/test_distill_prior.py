"""The distill_prior stage: DAgger labels, learning, the standing check, resuming after a kill.

The teacher is an untrained PHC-X policy (small MLP) whose output layer is scaled up so its
actions depend on the observation: enough for the mechanics, not for imitation quality.
"""

import csv
import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from conftest import kill_after_checkpoint, start_stage
from pdc.config import from_dict
from pdc.data.motionlib import MotionLibrary
from pdc.envs.latent import LatentActions, split_imitation_obs
from pdc.eval.headline import prior_headline, rounded
from pdc.eval.imitation import evaluate_imitation
from pdc.rl.dagger import DaggerCollector, DaggerConfig
from pdc.train.imitator import TrainImitatorConfig, make_env, make_policy, save_model
from pdc.train.prior import (DistillPriorConfig, PriorPaths, build_trainer, distill_prior,
                             standing_starts, steps_until_fall)



@pytest.fixture(autouse=True, scope="module")
def one_torch_thread():
    """Tiny networks on a shared CPU: one intra-op thread is several times faster."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def teacher(mini_library, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("phc_x")
    cfg = from_dict(TrainImitatorConfig, {"num_envs": 2, "num_threads": 1,
                                          "model": {"actor_hidden": [64], "critic_hidden": [16]}})
    env = make_env(cfg, MotionLibrary.load(mini_library))
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    policy.set_action_bias(torch.from_numpy(env.mean_pose_action()).float())
    with torch.no_grad():
        policy.actor[-1].weight.mul_(10.0)
    resolved = {"train_imitator": dataclasses.asdict(cfg), "obs_dim": env.obs_dim,
                "act_dim": env.act_dim, "motions": str(mini_library), "revision": "test"}
    save_model(folder, policy, resolved, {"success_rate": 0.0, "mpjpe_mm": 0.0, "samples": 0})
    env.sim.close()
    return folder


def _section(iterations: int, save_every: int, **over) -> dict:
    section = {
        "seed": 0, "num_envs": 8, "num_threads": 1, "torch_threads": 1,
        "model": {"latent_dim": 8, "encoder_hidden": [64], "decoder_hidden": [64],
                  "prior_hidden": [32]},
        "dagger": {"iterations": iterations, "horizon": 16, "epochs": 2, "minibatches": 2,
                   "save_every": save_every, "keep_checkpoints": 2, "progress": False},
        "loss": {"kl_anneal_iterations": 4},
        "standing": {"num_steps": 30},
        "authority": {"rollouts": 4, "total_steps": 40, "basis": 3, "held": True},
    }
    section.update(over)
    return section


def _paths(root: Path, teacher: Path, motions: Path) -> PriorPaths:
    return PriorPaths(teacher=teacher, motions=motions, checkpoints=root / "ckpt",
                      model_dir=root / "model", metrics=root / "metrics.json",
                      plots=root / "train.csv")


def test_dagger_labels_are_the_teachers_actions(teacher, mini_library, tmp_path):
    trainer, _ = build_trainer(from_dict(DistillPriorConfig, _section(1, 1, num_envs=4)),
                               _paths(tmp_path, teacher, mini_library))
    env, collector = trainer.env, DaggerCollector(trainer.env)
    rollout, stats = collector.collect(6, trainer.student_act, trainer.teacher_act)
    assert rollout.obs.shape == (6, 4, 2116) and rollout.labels.shape == (6, 4, 153)
    with torch.no_grad():  # step by step, as collected: bit-equal
        labels = torch.stack([trainer.teacher.action_mean(obs) for obs in rollout.obs])
    assert torch.equal(rollout.labels, labels)
    # the student acted (sampled latents: its actions differ from the teacher's labels)
    np.testing.assert_allclose(env.targets, env.actions_to_targets(rollout.actions[-1].double()
                                                                   .numpy()))
    assert not torch.allclose(rollout.actions, rollout.labels)
    assert rollout.first[0].all() and stats["dagger/action_mse"] > 0
    env.sim.close()


def test_distillation_reduces_the_reconstruction_loss(teacher, mini_library, tmp_path):
    cfg = from_dict(DistillPriorConfig, _section(8, 100, init_mean_pose=False))
    trainer, _ = build_trainer(cfg, _paths(tmp_path, teacher, mini_library))
    # a fixed batch of the teacher's own states to measure on
    batch, _ = DaggerCollector(trainer.env).collect(8, trainer.teacher_act, trainer.teacher_act)

    def mse() -> float:
        with torch.no_grad():
            return float((trainer.model(*split_imitation_obs(batch.obs)) - batch.labels)
                         .square().mean())

    before = mse()
    trainer.learn(None, None)
    assert trainer.iteration == 8 and trainer.samples == 8 * 16 * 8
    assert mse() < 0.3 * before
    trainer.env.sim.close()


def test_annealed_dagger_lr_goes_linearly_and_is_logged(teacher, mini_library, tmp_path):
    """``dagger.lr_final`` > 0: the lr goes linearly from ``dagger.lr`` to it by the last
    iteration, set from the iteration before each update (a resume continues the schedule),
    and the history logs it; at 0 the lr stays and no column is written."""
    section = _section(4, 100)
    section["dagger"].update(lr=1e-3, lr_final=2e-4)
    trainer, _ = build_trainer(from_dict(DistillPriorConfig, section),
                               _paths(tmp_path / "anneal", teacher, mini_library))
    trainer.learn(None, tmp_path / "anneal" / "history.csv")
    trainer.env.sim.close()
    with open(tmp_path / "anneal" / "history.csv", newline="") as f:
        lrs = [float(r["loss/lr"]) for r in csv.DictReader(f)]
    np.testing.assert_allclose(lrs, [1e-3, 8e-4, 6e-4, 4e-4])
    fixed, _ = build_trainer(from_dict(DistillPriorConfig, _section(1, 100)),
                             _paths(tmp_path / "fixed", teacher, mini_library))
    fixed.learn(None, tmp_path / "fixed" / "history.csv")
    fixed.env.sim.close()
    with open(tmp_path / "fixed" / "history.csv", newline="") as f:
        assert "loss/lr" not in next(csv.DictReader(f))
    assert fixed.optimizer.param_groups[0]["lr"] == DaggerConfig().lr


def test_the_update_runs_on_dagger_update_threads_and_collection_on_the_rest(
        teacher, mini_library, tmp_path):
    """``dagger.update_threads``: the supervised update alone runs on that many torch
    intra-op threads (the simulator's threads idle meanwhile); collection keeps the process's
    count, restored after every update."""
    section = _section(2, 100)
    section["dagger"]["update_threads"] = 2
    trainer, _ = build_trainer(from_dict(DistillPriorConfig, section),
                               _paths(tmp_path, teacher, mini_library))
    seen = {"update": [], "collect": []}
    update, collect = trainer.update, trainer.collector.collect

    def counting_update(*args, **kwargs):
        seen["update"].append(torch.get_num_threads())
        return update(*args, **kwargs)

    def counting_collect(*args, **kwargs):
        seen["collect"].append(torch.get_num_threads())
        return collect(*args, **kwargs)

    trainer.update, trainer.collector.collect = counting_update, counting_collect
    trainer.learn(None, None)
    trainer.env.sim.close()
    assert seen == {"update": [2, 2], "collect": [1, 1]}
    assert torch.get_num_threads() == 1


def test_the_exported_student_is_the_weights_moving_average_and_resumes(
        teacher, mini_library, tmp_path):
    """``dagger.ema``: the stage exports ema <- d * ema + (1 - d) * weights, updated after every
    iteration; DAgger keeps acting with the live weights. A run killed and resumed halfway ends
    with the same average as one run straight through; off (0), the export is the weights."""
    def run(root: Path, iterations: int, ema: float = 0.5):
        section = _section(iterations, 2)
        section["dagger"]["ema"] = ema
        trainer, _ = build_trainer(from_dict(DistillPriorConfig, section),
                                   _paths(root, teacher, mini_library))
        trainer.learn(None, None)
        trainer.env.sim.close()
        return trainer

    straight = run(tmp_path / "straight", 4)
    run(tmp_path / "halves", 2)
    resumed = run(tmp_path / "halves", 4)
    assert resumed.resumed_from is not None and resumed.iteration == 4
    for a, b in zip(straight.exported().parameters(), resumed.exported().parameters()):
        assert torch.equal(a, b)
    averaged = straight.exported().state_dict()
    live = straight.model.state_dict()
    assert not all(torch.equal(averaged[k], live[k]) for k in live)  # an average, not a copy
    off = run(tmp_path / "off", 1, ema=0.0)
    assert off.exported() is off.model
    with pytest.raises(ValueError, match="dagger.ema"):
        run(tmp_path / "bad", 1, ema=1.0)


def test_resume_continues_the_run_and_keeps_another_models_aside(teacher, mini_library, tmp_path):
    def run(root: Path, iterations: int, **over):
        cfg = from_dict(DistillPriorConfig, _section(iterations, 2, **over))
        trainer, _ = build_trainer(cfg, _paths(root, teacher, mini_library))
        trainer.learn(None, root / "history.csv")
        trainer.env.sim.close()
        return trainer

    straight = run(tmp_path / "a", 4)
    run(tmp_path / "b", 2)
    resumed = run(tmp_path / "b", 4)
    assert resumed.resumed_from.name == "ckpt_000002.pt"
    # equal up to the simulator's solver warm start, which the env's state_dict does not hold
    # (a resumed simulation differs by ~1e-16 m): weights agree to float32 precision
    for k, v in straight.model.state_dict().items():
        torch.testing.assert_close(v, resumed.model.state_dict()[k], msg=k)
    rows = [list(csv.DictReader((tmp_path / r / "history.csv").open())) for r in ("a", "b")]
    assert [r["iteration"] for r in rows[1]] == ["1", "2", "3", "4"]
    for a, b in zip(*rows):
        for k in a:
            if not k.startswith("perf/"):
                assert float(a[k] or "nan") == pytest.approx(float(b[k] or "nan"), rel=1e-4,
                                                              nan_ok=True), k
    other = run(tmp_path / "b", 6, model={"latent_dim": 4})  # another model: a fresh run
    assert other.resumed_from is None and other.iteration == 6
    kept = list((tmp_path / "b" / "ckpt" / "runs").iterdir())  # the old model's run, kept
    assert len(kept) == 1 and (kept[0] / "ckpt_000004.pt").is_file()


def test_steps_until_fall_definition(teacher, mini_library, tmp_path):
    trainer, lib = build_trainer(from_dict(DistillPriorConfig, _section(1, 1, num_envs=3)),
                                 _paths(tmp_path, teacher, mini_library))
    env = trainer.env
    clips = standing_starts(lib, 1.3)
    assert len(clips) == lib.num_clips  # the mini clips all start standing
    hold = torch.from_numpy(env.mean_pose_action()).float()
    act = lambda p: hold.expand(len(p), -1)  # noqa: E731
    # a threshold above the head counts a fall after the first step, one below the floor never
    assert steps_until_fall(env, act, clips, 10, fall_head_height=10.0).tolist() == [1, 1, 1]
    assert steps_until_fall(env, act, clips, 10, fall_head_height=-1.0).tolist() == [10] * 3
    with pytest.raises(ValueError, match="no clip starts"):
        standing_starts(lib, 10.0)
    env.sim.close()


def test_stage_writes_model_metrics_and_standing_figures(teacher, mini_library, tmp_path,
                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs random actions' instabilities to ./MUJOCO_LOG.TXT
    cfg = from_dict(DistillPriorConfig, _section(3, 2))
    m = distill_prior(cfg, _paths(tmp_path, teacher, mini_library))
    assert m["iterations"] == 3 and m["samples"] == 3 * 16 * 8
    for key in ("success_rate", "mpjpe_mm", "g_mpjpe_mm", "vel_mm_per_frame"):
        assert np.isfinite(m[key]) and np.isfinite(m["teacher"][key])
    # the student and the teacher were evaluated apart: the student's summary is its own
    # per-clip file's, and its tracking differs from the teacher's
    model = tmp_path / "model"
    per_clip = json.loads((model / "eval_per_clip.json").read_text())
    assert len(per_clip) == m["clips"] == m["teacher"]["clips"]
    assert m["success_rate"] == pytest.approx(np.mean([r["success"] for r in per_clip]))
    assert m["mpjpe_mm"] == pytest.approx(np.mean([r["mpjpe_mm"] for r in per_clip]))
    assert m["mpjpe_mm"] != m["teacher"]["mpjpe_mm"]
    # the useful-action-space check: from standing starts, random latents from the prior stay
    # up, by a margin over random PD targets, which fall.
    # Measured (30-step horizon, 8 episodes): prior 30.0 steps, all up; uniform 10.6, none
    # up; N(0, 0.3) 16.9, 1 of 8 up; holding the mean pose 30.0
    st = m["standing"]
    assert (st["num_steps"], st["episodes"]) == (30, 8)
    prior, uniform, normal = (st[k] for k in ("prior", "random_uniform", "random_normal"))
    assert prior["mean_steps"] >= 2.0 * uniform["mean_steps"], st
    assert prior["mean_steps"] >= 1.5 * normal["mean_steps"], st
    assert prior["still_up_frac"] >= 0.75 and uniform["still_up_frac"] <= 0.25, st
    assert st["hold_mean_pose"]["still_up_frac"] == 1.0, st  # the reference stands throughout
    # the closed-loop authority: per latent scale both wrists' spread and the upright share,
    # in the headline too
    for key in ("s0.36", "s1"):
        a = m["authority"][key]
        assert set(a["wrist_spread_m"]) == {"L", "R"} and min(a["wrist_spread_m"].values()) > 0
        assert 0.0 <= a["upright_frac"] <= 1.0 and a["action_change_per_z"] > 0
    headline = json.loads((tmp_path / "metrics.json").read_text())  # in the task's action space
    assert m["authority"]["basis"]["dims"] == 3
    for figures in (m["authority"]["held"], m["authority"]["basis"]["held"]):  # z held 1 s
        assert set(figures) == {"s0.36", "s1"}
        assert min(figures["s1"]["wrist_spread_m"].values()) > 0
    task = m["authority"]["basis"]["s1"]
    assert (headline["wrist"], headline["upright"]) == rounded(
        (min(task["wrist_spread_m"].values()), task["upright_frac"]))
    held = m["authority"]["basis"]["held"]["s1"]
    assert (headline["held"], headline["held_up"]) == rounded(
        (min(held["wrist_spread_m"].values()), held["upright_frac"]))
    # the details file is what the stage returns; the metrics file its headline
    assert json.loads((tmp_path / "metrics_details.json").read_text()) == json.loads(json.dumps(m))
    assert json.loads((tmp_path / "metrics.json").read_text()) == rounded(prior_headline(m)[""])
    for name in ("pulse.pt", "config.json", "revision.txt", "eval_per_clip.json", "README.md",
                 "residual_basis.pt"):
        assert (model / name).is_file(), name
    # the residual basis of the student's own evaluation rollout: one residual per env step
    basis = torch.load(model / "residual_basis.pt", weights_only=True)
    assert basis["clips"] == m["clips"] and basis["steps"] >= m["clips"]
    assert torch.all(basis["scales"][:-1] >= basis["scales"][1:]) and basis["scales"][0] > 0
    assert m["residual_basis"]["explained"][-1] <= 1.0 + 1e-6
    latent = LatentActions.load(model, basis=3)
    assert latent.latent_dim == 3 and latent.basis.shape == (3, 8)
    from pdc.envs import residual_basis  # the tool measures a finished prior the same way
    again = residual_basis.measure(model, mini_library, num_envs=4)
    assert again["clips"] == basis["clips"] and again["pulse_sha256"] == basis["pulse_sha256"]
    latent = LatentActions.load(model)
    assert (latent.latent_dim, latent.act_dim) == (8, 153)
    resolved = json.loads((model / "config.json").read_text())
    assert resolved["teacher"] == str(teacher) and len(resolved["teacher_sha256"]) == 64
    rows = list(csv.DictReader((tmp_path / "train.csv").open()))
    assert [int(r["iteration"]) for r in rows] == [1, 2, 3]
    assert {"loss/action", "loss/kl", "loss/smooth", "loss/kl_weight", "episode/length",
            "dagger/action_mse"} <= set(rows[0])
    assert list((tmp_path / "ckpt" / "tensorboard").iterdir())


def _run_stage(params: Path, root: Path, teacher: Path, motions: Path):
    return start_stage("distill_prior.py", root, params=params, teacher=teacher,
                       motions=motions, checkpoints=root / "ckpt", out=root / "model",
                       metrics=root / "metrics.json", plots=root / "train.csv")


def test_killed_distillation_resumes_from_its_last_checkpoint(teacher, mini_library, tmp_path):
    iterations = 12
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"distill_prior": _section(iterations, 1)}))
    proc = _run_stage(params, tmp_path, teacher, mini_library)
    ckpt = tmp_path / "ckpt"
    done = kill_after_checkpoint(proc, ckpt)  # a real kill, mid-training
    assert not (tmp_path / "metrics.json").exists()
    assert 3 <= done < iterations
    proc = _run_stage(params, tmp_path, teacher, mini_library)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert f"resumed from {ckpt / f'ckpt_{done:06d}.pt'}" in out
    metrics = json.loads((tmp_path / "metrics_details.json").read_text())
    assert metrics["iterations"] == iterations and metrics["samples"] == iterations * 16 * 8
    history = [int(r["iteration"]) for r in csv.DictReader((ckpt / "history.csv").open())]
    assert history == list(range(1, iterations + 1))  # no iteration lost or repeated


def test_a_residual_teachers_labels_are_absolute_actions(teacher, mini_library, tmp_path):
    """A teacher trained with residual actions labels DAgger states with its action plus the
    env's reference action; the student's env acts in the absolute convention."""
    res = tmp_path / "residual_teacher"
    shutil.copytree(teacher, res)
    config = json.loads((res / "config.json").read_text())
    config["train_imitator"]["env"]["residual_actions"] = True
    (res / "config.json").write_text(json.dumps(config))
    trainer, _ = build_trainer(from_dict(DistillPriorConfig, _section(1, 1, num_envs=2)),
                               _paths(tmp_path, res, mini_library))
    env = trainer.env
    assert not env.cfg.residual_actions and trainer.teacher.residual
    obs = env.reset()
    want = trainer.teacher.policy.action_mean(obs) + torch.from_numpy(
        env.reference_action()).float()
    torch.testing.assert_close(trainer.teacher_act(obs), want)
    env.sim.close()


def test_cpu_run_prior_distils_from_the_imitators_long_run(teacher, mini_library, tmp_path):
    """``python -m pdc.tools.cpu_run distill_prior`` at a tiny size: the student learns from
    ``models/phc_x_cpu`` under the root, in its own folders; every kept checkpoint's student is
    evaluated with its gaps to the teacher, and the result has the target (gaps <= 0.10 and 25
    mm), standing and authority; without the imitator's long run it says what to run."""
    import shutil
    from pdc.tools.cpu_run import run
    root = tmp_path / "repo"
    (root / "data/processed/motions").mkdir(parents=True)
    shutil.copy(mini_library, root / "data/processed/motions/motions.npz")
    params, overrides = tmp_path / "params.yaml", tmp_path / "over.yaml"
    params.write_text(yaml.safe_dump({"distill_prior": _section(2, 1)}))
    overrides.write_text(yaml.safe_dump({"distill_prior": {"dagger": {
        "iterations": 4, "save_every": 2, "keep_checkpoints": 5}}}))
    out = dict(results_dir=root / "docs/results", img_dir=root / "docs/img", root=root)
    with pytest.raises(SystemExit, match="cpu_run train_imitator"):
        run("distill_prior", params, overrides, **out)
    shutil.copytree(teacher, root / "models/phc_x_cpu")
    r = run("distill_prior", params, overrides, **out)
    assert (root / "models/pulse_x_cpu/pulse.pt").exists()
    assert [c["samples"] for c in r["curve"]] == [2 * 8 * 16, 4 * 8 * 16]
    last = r["curve"][-1]
    assert last["success_gap"] == pytest.approx(r["metrics"]["success_gap"])
    assert last["mpjpe_gap_mm"] == pytest.approx(r["metrics"]["mpjpe_gap_mm"], rel=1e-6)
    assert r["target"] == {"success_gap": "<= 0.1", "mpjpe_gap_mm": "<= 25"}
    assert {"prior", "prior_over_uniform"} <= set(r["metrics"]["standing"])
    assert "s0.36" in r["metrics"]["authority"] and r["metrics"]["teacher"]["clips"]
    assert (root / "docs/img/pulse_x_cpu_run.png").stat().st_size > 5000


def test_device_resident_dagger_trains_as_the_host_path(teacher, mini_library, tmp_path):
    """``distill_prior.device_resident`` (issue 20): DAgger with the env's step math, the
    teacher and the student on the simulator's device; on the C backend (CPU tensors) the host
    run's student. The student's evaluation (and the residuals it records) runs on the device
    too and gives the host figures; then the env hands back to the host."""
    from pdc.envs.residual_basis import ResidualRecorder
    params, evals = {}, {}
    for resident in (False, True):
        cfg = from_dict(DistillPriorConfig, _section(3, 100, device_resident=resident))
        trainer, _ = build_trainer(cfg, _paths(tmp_path / str(resident), teacher, mini_library))
        assert trainer.env.device_resident is resident
        trainer.learn(None, None)
        params[resident] = [p.detach().clone() for p in trainer.model.parameters()]
        trainer.model.eval()
        recorder = ResidualRecorder(trainer.model)
        evals[resident] = (evaluate_imitation(trainer.env, recorder), recorder.deltas())
        if resident:
            trainer.env.set_device_resident(False)
            obs, reward, *_ = trainer.env.step(torch.zeros(8, trainer.env.act_dim))
            assert not trainer.env.device_resident and isinstance(trainer.env.targets, np.ndarray)
            assert torch.isfinite(obs).all() and torch.isfinite(reward).all()
        trainer.env.sim.close()
    for a, b in zip(params[True], params[False]):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    (host_eval, host_deltas), (dev_eval, dev_deltas) = evals[False], evals[True]
    assert [r["success"] for r in dev_eval["per_clip"]] == \
        [r["success"] for r in host_eval["per_clip"]]
    assert [r["frames"] for r in dev_eval["per_clip"]] == \
        [r["frames"] for r in host_eval["per_clip"]]
    for key in ("mpjpe_mm", "g_mpjpe_mm", "vel_mm_per_frame"):
        assert dev_eval["summary"][key] == pytest.approx(host_eval["summary"][key], rel=1e-4)
    np.testing.assert_allclose(dev_deltas, host_deltas, rtol=1e-4, atol=1e-5)
    fresh, _ = build_trainer(from_dict(DistillPriorConfig, _section(3, 100)),
                             _paths(tmp_path / "fresh", teacher, mini_library))
    fresh.env.sim.close()  # 3 iterations changed the student: the comparison means something
    assert any(not torch.equal(a, b) for a, b in zip(params[False], fresh.model.parameters()))
