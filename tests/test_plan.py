"""The planner (``pdc.plan``) on freshly built mini inputs with a small untrained prior: the
state copy it plans from, the plan's interpolation and shift, the planner against the zero plan
by its own score, the ``plan_demos`` stage (dataset, headline, resume, a bad file), and the
oracle's learning from demonstrations (behaviour cloning, the demonstrations' term in PPO)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from conftest import start_stage
from test_objects import stage  # noqa: F401  (the shared extract_pregrasps run, built once)
from test_tabletop import inputs  # noqa: F401  (the tabletop inputs with a tiny prior)

from pdc.config import from_dict
from pdc.envs.tabletop import TabletopConfig
from pdc.plan.config import PlannerConfig
from pdc.plan.demos import PlanDemosConfig, load_dataset, make_planner, plan_demos
from pdc.plan.episode import start_episode
from pdc.plan.mpc import Planner, restore, snapshot
from pdc.train.demo_learning import DemoConfig, DemoLoss, behaviour_clone
from pdc.train.oracle import make_tabletop_env

ENV = {"latent_basis": 4, "spawn_y": "hand"}
TINY = {"samples": 6, "horizon": 4, "replan_every": 2, "knots": 2}
TEST_SPLIT = {**ENV, "split": "test"}  # one object: the stage's runs stay short


def _env(inputs, n, **cfg):  # noqa: F811
    return make_tabletop_env(from_dict(TabletopConfig, {**ENV, **cfg}), n, 4, 1, 0, inputs)


def test_restore_copies_the_episode_so_the_same_actions_give_the_same_steps(inputs):  # noqa: F811
    """Breaks if a piece of the state the task reads (physics, PD targets, a counter such as
    ``touched`` or the goal) is left out of ``snapshot``: the planning env would score plans
    from another state than the episode's."""
    episode, planning = _env(inputs, 1), _env(inputs, 3)
    start_episode(episode, 7)
    rng = np.random.default_rng(0)
    for _ in range(5):
        episode.step(torch.as_tensor(rng.normal(size=(1, episode.act_dim)), dtype=torch.float32))
    planning.auto_reset = False
    restore(planning, snapshot(episode))
    planning.observe()
    for k in ("t", "obj", "seq", "goal", "obj_start", "touched"):
        assert (getattr(planning, k) == getattr(episode, k)[0]).all(), k
    actions = rng.normal(size=(4, episode.act_dim))
    for a in actions:
        _, r_e, *_ = episode.step(torch.as_tensor(a[None], dtype=torch.float32))
        _, r_p, *_ = planning.step(torch.as_tensor(np.repeat(a[None], 3, 0),
                                                   dtype=torch.float32))
        assert torch.allclose(r_p, r_e.expand(3), atol=1e-4), (r_p, r_e)
    q_e, q_p = episode.sim.state().qpos[0], planning.sim.state().qpos
    assert np.abs(q_p - q_e).max() < 1e-4  # the solver's warm start is not copied


def test_plans_interpolate_their_knots_and_shift_forward(inputs):  # noqa: F811
    env = _env(inputs, 6)
    cfg = from_dict(PlannerConfig, {**TINY, "horizon": 5, "knots": 3, "replan_every": 2})
    planner = Planner(env, cfg, np.random.default_rng(0))
    knots = np.array([[0.0], [2.0], [4.0]]) * np.ones((1, env.act_dim))
    plan = planner.actions_of(knots)
    assert plan.shape == (5, env.act_dim)
    assert np.allclose(plan[:, 0], [0.0, 1.0, 2.0, 3.0, 4.0])  # linear between the knots
    # two steps on: the knots (at steps 0, 2, 4) become the old plan at steps 2, 4, 6 (held)
    assert np.allclose(planner._shift(knots)[:, 0], [2.0, 4.0, 4.0])
    with pytest.raises(ValueError, match="planning env has 6 envs"):
        Planner(env, from_dict(PlannerConfig, {**TINY, "samples": 4}), np.random.default_rng(0))


def test_the_plan_kept_scores_at_least_the_zero_plan(inputs):  # noqa: F811
    """The planner's first candidate is the current plan (zero at the start): the plan it keeps
    scores at least that one, by the same rollout from the same state."""
    episode = _env(inputs, 1)
    cfg = from_dict(PlannerConfig, {**TINY, "samples": 8})
    planning = _env(inputs, 8, rewards=cfg.rewards)
    planner = Planner(planning, cfg, np.random.default_rng(1))
    start_episode(episode, 3)
    snap = snapshot(episode)
    planner.replan(snap)
    scores = planner.last_scores
    assert scores.shape == (8,) and np.isfinite(scores).all()
    assert scores.max() >= scores[0]  # row 0: the zero plan
    zero = planner.score(snap, np.zeros((8, cfg.horizon, planning.act_dim)))
    assert zero[0] == pytest.approx(scores[0], abs=1e-4)  # the same rollout, scored again
    assert 0 < planner.env_steps <= 2 * 8 * cfg.horizon  # two scorings of 8 rollouts


def _stage_params(path: Path, per_object: int = 2, **planner) -> Path:
    path.write_text(yaml.safe_dump({
        "plan_demos": {"seed": 0, "per_object": per_object, "num_threads": 1,
                       "planner": {**TINY, **planner}},
        "train_oracle": {"env": TEST_SPLIT}}))
    return path


def _flags(inputs, root: Path, params: Path) -> dict:  # noqa: F811
    return dict(scene=inputs.scene, objects=inputs.objects, pregrasps=inputs.pregrasps,
                motions=inputs.motions, prior=inputs.prior, work=root / "work",
                out=root / "demos", metrics=root / "plan.json", params=params)


def test_stage_writes_demonstrations_and_resumes_from_the_finished_ones(inputs,  # noqa: F811
                                                                        tmp_path):
    """Breaks if the dataset loses a field train_oracle reads, the headline its columns, or a
    rerun plans again what it has (or mixes in the demonstrations of other params)."""
    params = _stage_params(tmp_path / "params.yaml")
    flags = _flags(inputs, tmp_path, params)
    proc = start_stage("plan_demos.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    d = load_dataset(tmp_path / "demos" / "demos.npz")
    episodes = len(d["start_seed"])
    assert episodes == 2 and set(d["object"].tolist()) == {"spheremedium"}  # 2 per object
    assert len(set(d["start_seed"].tolist())) == 2
    assert d["obs"].shape[0] == d["actions"].shape[0] == d["episode"].shape[0]
    assert d["actions"].shape[1] == 4 and np.isfinite(d["obs"]).all()
    assert set(np.unique(d["episode"])) == set(range(episodes))
    headline = json.loads((tmp_path / "plan.json").read_text())
    assert headline["kept"] == episodes and 0.0 <= headline["pick"] <= 1.0
    stats = json.loads((tmp_path / "demos" / "stats.json").read_text())
    assert set(stats["per_object"]) == set(d["object"].tolist())
    assert stats["config"]["plan_demos"]["per_object"] == 2
    assert stats["env_steps_per_demo"] > 0 and stats["seconds_per_demo"] > 0
    (folder,) = (tmp_path / "work").iterdir()
    files = sorted(folder.glob("demo_*.npz"))
    assert len(files) == episodes
    stamps = [f.stat().st_mtime_ns for f in files]
    files[-1].unlink()  # an interrupted run: the last demonstration missing
    proc = start_stage("plan_demos.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert out.count("plan_demos: demo ") == 1  # only the missing one planned again
    assert [f.stat().st_mtime_ns for f in files[:-1]] == stamps[:-1]
    again = load_dataset(tmp_path / "demos" / "demos.npz")
    assert np.array_equal(again["actions"], d["actions"])  # the same seed, the same plan
    # other params: their own subfolder, the first run's kept
    _stage_params(params, sigma=0.5)
    proc = start_stage("plan_demos.py", tmp_path, **flags)
    assert proc.wait(timeout=300) == 0
    assert len(list((tmp_path / "work").iterdir())) == 2 and folder.is_dir()


def test_a_broken_demonstration_file_is_named(tmp_path):
    bad = tmp_path / "demos.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="demos.npz: not a readable demonstrations file"):
        load_dataset(bad)
    np.savez(bad, obs=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="no actions, episode, picked, success"):
        load_dataset(bad)


def _demos(inputs, tmp_path):  # noqa: F811
    cfg = from_dict(PlanDemosConfig, {"per_object": 1, "num_threads": 1, "planner": TINY})
    return plan_demos(cfg, from_dict(TabletopConfig, TEST_SPLIT), inputs, make_tabletop_env, {},
                      tmp_path / "work", lambda m: None)


def test_behaviour_cloning_fits_and_the_demo_term_is_resumable(inputs, tmp_path):  # noqa: F811
    """BC lowers the regression loss on the demonstrations by far; the DAPG term decays by
    iteration and draws the same minibatch at the same iteration (a resumed run's)."""
    from pdc.models.mlp import MLPActorCritic
    from pdc.rl.config import MLPConfig
    demos = _demos(inputs, tmp_path)
    obs = torch.from_numpy(np.concatenate([d.obs for d in demos]))
    act = torch.from_numpy(np.concatenate([d.actions for d in demos]))
    policy = MLPActorCritic(obs.shape[1], act.shape[1], MLPConfig((64, 64), (16,)), 1.0,
                            generator=torch.Generator().manual_seed(0))
    cfg = DemoConfig(bc_epochs=30, bc_lr=1e-3, bc_batch=64, aug_coef=0.5, aug_decay=0.9,
                     aug_batch=16)
    losses = behaviour_clone(policy, obs, act, cfg, torch.Generator().manual_seed(0))
    assert losses[-1] < 0.3 * losses[0], losses
    a, b = DemoLoss(obs, act, cfg, seed=0, iteration=3), DemoLoss(obs, act, cfg, seed=0,
                                                                     iteration=3)
    assert a.weight == pytest.approx(0.5 * 0.9 ** 3)
    assert float(a(policy).detach()) == pytest.approx(float(b(policy).detach()))
    logged = a.end_update()
    assert logged["demo_weight"] == pytest.approx(0.5 * 0.9 ** 3) and a.iteration == 4


def test_train_oracle_learns_from_demonstrations(inputs, tmp_path):  # noqa: F811
    """The stage with ``demos`` on: BC before the first iteration (its loss in the details),
    the demonstrations' term logged in every iteration; a missing dataset is named."""
    from pdc.plan.demos import write_dataset
    demos = _demos(inputs, tmp_path)
    write_dataset(tmp_path / "d", demos)
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"train_oracle": {
        "num_envs": 2, "num_threads": 1, "eval_rounds": 1, "env": ENV,
        "model": {"actor_hidden": [16], "critic_hidden": [16]},
        "ppo": {"horizon": 4, "minibatches": 2, "epochs": 1},
        "runner": {"iterations": 2, "save_every": 1, "progress": False},
        "demos": {"bc_epochs": 3, "aug_coef": 0.1, "only_picked": False}}}))
    flags = dict(scene=inputs.scene, objects=inputs.objects, pregrasps=inputs.pregrasps,
                 motions=inputs.motions, prior=inputs.prior, checkpoints=tmp_path / "ck",
                 out=tmp_path / "model", metrics=tmp_path / "m.json", plots=tmp_path / "p.csv",
                 params=params)
    proc = start_stage("train_oracle.py", tmp_path, **flags, demos=tmp_path / "nope.npz")
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 1 and "nope.npz" in out and "plan_demos" in out
    proc = start_stage("train_oracle.py", tmp_path, **flags, demos=tmp_path / "d" / "demos.npz")
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, out
    m = json.loads((tmp_path / "m_details.json").read_text())
    assert m["bc_steps"] == sum(len(d.actions) for d in demos)
    assert m["bc_loss_last"] < m["bc_loss_first"]
    header = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert "loss/demo_weight" in header and "loss/demo_nll" in header


def test_grip_synergy_closes_the_commanded_hand_on_top_of_the_decoder(inputs):  # noqa: F811
    """The grip actions (the last two) add each hand's full curl to its finger targets and
    nothing else; zero grip is the decoder's targets. Breaks if the hands swap, the synergy
    moves a non-finger joint or the latent part of the action shifts by the two."""
    from pdc.envs.grip import synergies
    env = _env(inputs, 2, grip_synergy=True)
    assert env.act_dim == 4 + 2
    env.reset()
    z = torch.zeros(2, env.act_dim)
    z[:, :4] = torch.randn(2, 4, generator=torch.Generator().manual_seed(0))
    base = env.actions_to_targets(z)
    z[0, 4], z[1, 5] = 0.5, 0.5  # env 0 closes its left hand, env 1 its right
    closed = env.actions_to_targets(z)
    syn = synergies()
    lo, hi = env.ctrl_lo, env.ctrl_hi
    for row, side in ((0, 0), (1, 1)):
        assert np.allclose(closed[row], np.clip(base[row] + 0.5 * syn[side], lo, hi))
        moved = np.flatnonzero(np.abs(closed[row] - base[row]) > 1e-12)
        assert set(moved) <= set(np.flatnonzero(syn[side])), moved
    with pytest.raises(ValueError, match="grip_synergy adds to the latent"):
        _env(inputs, 1, grip_synergy=True, action_space="joints")
