"""The PPO core cannot silently stop learning (issue 17): the lr schedule, the warnings, the
normaliser's floor and the defaults of the clips."""

from __future__ import annotations

import csv
import math
import logging

import pytest
import torch
import yaml

from conftest import REPO
from pdc.models import MLPActorCritic
from pdc.rl import PPO, MLPConfig, PPOConfig, Runner, RunnerConfig, RunningNorm
from pdc.rl.health import HealthMonitor
from test_runner import MLP_CFG, SliderEnv


def _rollout_ppo(cfg: PPOConfig, act_dim: int = 153, num_envs: int = 16) -> PPO:
    """A PPO over a fixed sigma in ``act_dim`` dimensions with one random rollout stored."""
    model = MLPActorCritic.from_configs(8, act_dim, MLPConfig((32,), (32,)), cfg,
                                        generator=torch.Generator().manual_seed(0))
    ppo = PPO(model, cfg, num_envs, generator=torch.Generator().manual_seed(1))
    g = torch.Generator().manual_seed(2)
    for _ in range(cfg.horizon):
        ppo.act(torch.randn(num_envs, 8, generator=g))
        ppo.process_step(torch.randn(num_envs, generator=g), torch.zeros(num_envs, dtype=bool),
                         torch.zeros(num_envs, dtype=bool))
    ppo.compute_returns(torch.randn(num_envs, 8, generator=g))
    return ppo


def test_the_default_learning_rate_is_constant_in_153_dimensions():
    """A fixed sigma of 0.05 in 153 dimensions: the default lr stays what it is asked to be."""
    cfg = PPOConfig(horizon=8, lr=1e-5, epochs=2, minibatches=2, action_sigma=0.05)
    assert cfg.desired_kl == 0.0
    for _ in range(3):
        ppo = _rollout_ppo(cfg)
        assert ppo.update()["lr"] == 1e-5


def test_the_adaptive_rule_moves_the_lr_once_per_epoch():
    """Per minibatch, each update's first KL (exactly 0) raised the rate before every update
    and then 16 steps a rollout overshot and pinned it at lr_min; now it moves once an epoch,
    on the epoch's mean KL. Breaks if the rule goes back inside the minibatch loop."""
    cfg = PPOConfig(horizon=8, lr=1e-5, epochs=3, minibatches=4, action_sigma=0.05,
                    desired_kl=1e6, lr_max=1.0)  # a KL always below half the target: grow
    ppo = _rollout_ppo(cfg)
    assert ppo.update()["lr"] == pytest.approx(1e-5 * 1.5 ** 3)  # not 1.5 ** 12


def test_mini_and_paper_params_use_a_constant_rate_for_the_imitator():
    for name in ("params.yaml", "params-paper.yaml"):
        section = yaml.safe_load((REPO / name).read_text())["train_imitator"]
        assert section["ppo"].get("desired_kl", 0.0) == 0.0, name


def _runner(tmp_path, ppo_cfg: PPOConfig, iterations: int, warn_after: int = 3) -> Runner:
    env = SliderEnv(num_envs=8, seed=0)
    model = MLPActorCritic.from_configs(env.obs_dim, env.act_dim, MLP_CFG, ppo_cfg,
                                        generator=torch.Generator().manual_seed(0))
    cfg = RunnerConfig(iterations=iterations, save_every=100, seed=0, progress=False,
                       warn_after=warn_after)
    return Runner(env, model, ppo_cfg, cfg, tmp_path / "ckpt", log_dir=tmp_path / "tb",
                  history_path=tmp_path / "history.csv")


def test_runner_warns_when_the_lr_sits_at_a_bound(tmp_path, caplog):
    """An unreachable KL target pins the rate at lr_min: a warning (log and TensorBoard) after
    warn_after iterations and a health/lr_at_bound column. Before, nothing said so."""
    ppo_cfg = PPOConfig(horizon=8, lr=1e-3, epochs=2, minibatches=2, action_sigma=0.3,
                        desired_kl=1e-12, lr_min=1e-4)
    with caplog.at_level(logging.WARNING, logger="pdc.rl.runner"):
        _runner(tmp_path, ppo_cfg, iterations=7).learn()
    messages = [r.getMessage() for r in caplog.records if "bound" in r.getMessage()]
    assert len(messages) == 1 and "desired_kl" in messages[0]  # once per streak
    rows = list(csv.DictReader((tmp_path / "history.csv").open()))
    assert float(rows[-1]["loss/lr"]) == pytest.approx(1e-4)
    assert float(rows[-1]["health/lr_at_bound"]) == 1.0
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    events = EventAccumulator(str(tmp_path / "tb"), size_guidance={"tensors": 0}).Reload()
    assert "health/text_summary" in events.Tags()["tensors"]


def test_runner_warns_when_the_clip_fraction_stays_high(tmp_path, caplog):
    """A step size far past the noise: most samples clipped every update, a warning."""
    ppo_cfg = PPOConfig(horizon=8, lr=0.05, epochs=4, minibatches=1, action_sigma=0.01)
    with caplog.at_level(logging.WARNING, logger="pdc.rl.runner"):
        _runner(tmp_path, ppo_cfg, iterations=6).learn()
    assert any("clip fraction" in r.getMessage() for r in caplog.records)


def test_health_monitor_is_quiet_on_a_healthy_run():
    monitor = HealthMonitor(PPOConfig(lr=1e-5), warn_after=2)
    for _ in range(10):
        warnings, flags = monitor.check({"lr": 1e-5, "clip_fraction": 0.2, "approx_kl": 0.02})
        assert warnings == [] and flags == {"health/lr_at_bound": 0.0,
                                            "health/clip_fraction_high": 0.0}


def test_normaliser_floor_keeps_a_constant_dimension_quiet():
    """A dimension that was always 0 (a hand contact force) and then reads 1e-3: with eps
    1e-8 it became a +-5 spike; with the floor it stays below 1."""
    norm = RunningNorm(2)
    norm.update(torch.cat([torch.zeros(1000, 1), torch.randn(1000, 1)], dim=1))
    y = norm(torch.tensor([[1e-3, 0.0]]))
    assert abs(float(y[0, 0])) < 1.0


def test_defaults_do_not_distort_the_update():
    """PHC's recipe: no value clip, a gradient clip far above a unit norm."""
    cfg = PPOConfig()
    assert cfg.clip_value is False and cfg.max_grad_norm >= 50


def test_kl_probe_measures_each_rate_from_one_state_and_leaves_the_learner_as_it_was():
    """``pdc.rl.kl_probe`` (docs/rl.md): at lr 0 the update moves nothing (KL exactly 0), the
    KL grows with the rate, the rate read off for a KL lies between the probed rates around
    it, and the learner afterwards updates exactly as if it had never been probed."""
    from pdc.rl.kl_probe import kl_by_lr, lr_for_kl
    cfg = PPOConfig(horizon=8, lr=1e-4, epochs=2, minibatches=2, action_sigma=0.05,
                    desired_kl=0.02, lr_min=1e-6)
    ppo = _rollout_ppo(cfg)
    reference = _rollout_ppo(cfg)
    rows = kl_by_lr(ppo, [0.0, 1e-5, 1e-4, 1e-3])
    assert rows[0]["approx_kl"] == 0.0 and rows[0]["clip_fraction"] == 0.0
    kls = [r["approx_kl"] for r in rows]
    assert kls[1] < kls[2] < kls[3], kls
    mid = math.sqrt(kls[1] * kls[2])
    assert 1e-5 < lr_for_kl(rows, mid) < 1e-4
    assert lr_for_kl(rows, 10 * kls[3]) is None  # beyond every probed rate
    assert ppo.lr == cfg.lr and ppo.cfg.desired_kl == 0.02
    after, expected = ppo.update(), reference.update()  # the probe left no trace
    assert after == expected
    for a, b in zip(ppo.model.state_dict().values(), reference.model.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    with pytest.raises(RuntimeError, match="collected rollout"):
        kl_by_lr(ppo, [1e-5])  # the update consumed the rollout


def test_explained_variance_of_the_critic_by_hand():
    """``pdc.rl.kl_probe.explained_variance``: 1 where the values are the returns, 0 where
    they are the returns' mean, 1 - Var(error) / Var(returns) in between; it needs a
    rollout."""
    from types import SimpleNamespace

    from pdc.rl.kl_probe import explained_variance
    ret = torch.tensor([[1.0, 2.0], [3.0, 6.0]])

    def ppo(values):
        return SimpleNamespace(storage=SimpleNamespace(data={"returns": ret, "values": values}))
    assert explained_variance(ppo(ret.clone())) == pytest.approx(1.0)
    assert explained_variance(ppo(torch.full_like(ret, float(ret.mean())))) == pytest.approx(0.0)
    half = ret.mean() + 0.5 * (ret - ret.mean())  # the error is half the deviation
    assert explained_variance(ppo(half)) == pytest.approx(0.75)
    with pytest.raises(RuntimeError, match="collected rollout"):
        explained_variance(SimpleNamespace(storage=SimpleNamespace(data={})))
