"""PPO pieces against hand-computed numbers: GAE, time-out bootstrapping, the clipped losses,
the Gaussian log-prob, the running normaliser, and one PPO update."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from pdc.config import from_dict
from pdc.models import MLPActorCritic
from pdc.rl import (PPO, MLPConfig, PPOConfig, RunningNorm, bootstrap_timeouts, compute_gae,
                    surrogate_loss, value_loss)
from pdc.rl.ppo import gaussian_log_prob

GAMMA, LAM = 0.9, 0.5

# Worked example: T = 3 steps, N = 2 envs.
#   env 0: rewards 1, 1, 1; TERMINATED after step 1; V(s_t) = 0.5, 0.4, 0.3; V(last obs) = 0.2
#   env 1: rewards 1, 0, 2; TRUNCATED after step 0 with V(final_obs) = 2.0;
#          V(s_t) = 1.0, 0.5, 1.5; V(last obs) = 1.0
# Bootstrapping: env 1's step-0 reward becomes 1 + 0.9 * 2.0 = 2.8 (env 0's stays 1: terminal).
# GAE, delta_t = r_t + g (1 - d_t) V_{t+1} - V_t,  A_t = delta_t + g l (1 - d_t) A_{t+1}:
#   env 0: t2: d = 1 + .9*.2 - .3 = .88            A = .88            R = .88 + .3 = 1.18
#          t1: d = 1 - .4 = .6 (done)              A = .6             R = 1.0
#          t0: d = 1 + .9*.4 - .5 = .86            A = .86 + .45*.6 = 1.13   R = 1.63
#   env 1: t2: d = 2 + .9*1.0 - 1.5 = 1.4           A = 1.4            R = 2.9
#          t1: d = 0 + .9*1.5 - .5 = .85           A = .85 + .45*1.4 = 1.48  R = 1.98
#          t0: d = 2.8 - 1.0 = 1.8 (done)          A = 1.8            R = 2.8
REWARDS_RAW = [[1.0, 1.0], [1.0, 0.0], [1.0, 2.0]]
VALUES = [[0.5, 1.0], [0.4, 0.5], [0.3, 1.5]]
TERMINATED = [[False, False], [True, False], [False, False]]
TRUNCATED = [[False, True], [False, False], [False, False]]
LAST_VALUES = [0.2, 1.0]
FINAL_VALUE_ENV1_T0 = 2.0
ADVANTAGES = [[1.13, 1.8], [0.6, 1.48], [0.88, 1.4]]
RETURNS = [[1.63, 2.8], [1.0, 1.98], [1.18, 2.9]]


def test_bootstrap_timeouts_adds_gamma_v_final_only_for_truncation():
    reward = torch.tensor([1.0, 1.0, 1.0, 1.0])
    terminated = torch.tensor([False, True, False, True])
    truncated = torch.tensor([False, False, True, True])  # last: both -> terminal wins
    final_v = torch.tensor([5.0, 5.0, 2.0, 5.0])
    out = bootstrap_timeouts(reward, terminated, truncated, final_v, GAMMA)
    assert torch.allclose(out, torch.tensor([1.0, 1.0, 2.8, 1.0]))


def test_gae_worked_example():
    rewards = torch.tensor(REWARDS_RAW)
    rewards[0, 1] += GAMMA * FINAL_VALUE_ENV1_T0
    dones = torch.tensor(TERMINATED) | torch.tensor(TRUNCATED)
    adv, ret = compute_gae(rewards, torch.tensor(VALUES), dones, torch.tensor(LAST_VALUES),
                           GAMMA, LAM)
    assert torch.allclose(adv, torch.tensor(ADVANTAGES), atol=1e-6)
    assert torch.allclose(ret, torch.tensor(RETURNS), atol=1e-6)


class TableCritic(torch.nn.Module):
    """A policy whose value is read off obs[:, 0] (so the worked example's V is set exactly);
    the actor is a linear layer. It implements the ActorCritic protocol, nothing is mocked."""

    is_recurrent = False

    def __init__(self):
        super().__init__()
        self.lin = torch.nn.Linear(2, 1)
        self.register_buffer("action_std", torch.tensor([0.5]))
        self.updates = 0

    def action_mean(self, obs):
        return self.lin(obs)

    def value(self, obs, critic_obs=None):
        return obs[:, 0] + 0.0 * self.lin.weight.sum()

    def update_normalizer(self, obs, critic_obs=None):
        self.updates += 1


def test_ppo_bootstraps_truncation_with_v_final_obs():
    cfg = PPOConfig(horizon=3, gamma=GAMMA, lam=LAM, normalize_advantage=False)
    ppo = PPO(TableCritic(), cfg, num_envs=2, generator=torch.Generator().manual_seed(0))
    for t in range(3):
        obs = torch.tensor([[VALUES[t][0], 0.0], [VALUES[t][1], 0.0]])
        ppo.act(obs)
        # final_obs carries V = 2.0 for env 1 at t = 0 and a large decoy V = 9 for env 0 at
        # t = 1 (terminated: it must not be used)
        final = torch.tensor([[9.0, 0.0], [FINAL_VALUE_ENV1_T0, 0.0]])
        ppo.process_step(torch.tensor(REWARDS_RAW[t]), torch.tensor(TERMINATED[t]),
                         torch.tensor(TRUNCATED[t]), final)
    expected_rewards = torch.tensor(REWARDS_RAW)
    expected_rewards[0, 1] = 2.8
    assert torch.allclose(ppo.storage["rewards"], expected_rewards)
    ppo.compute_returns(torch.tensor([[LAST_VALUES[0], 0.0], [LAST_VALUES[1], 0.0]]))
    assert torch.allclose(ppo.storage["returns"], torch.tensor(RETURNS), atol=1e-6)
    assert torch.allclose(ppo.storage["advantages"], torch.tensor(ADVANTAGES), atol=1e-6)


def test_clipped_surrogate_hand_computed():
    # ratios 1.5, 0.5, 0.7; advantages 1, 1, -2; clip 0.2:
    #   min(1.5*1, 1.2*1) = 1.2;  min(0.5*1, 0.8*1) = 0.5;  min(0.7*-2, 0.8*-2) = -1.6
    #   objective mean = (1.2 + 0.5 - 1.6) / 3 = 0.1 / 3; loss = -0.0333...
    old = torch.tensor([0.1, -0.3, 0.2])
    new = old + torch.log(torch.tensor([1.5, 0.5, 0.7]))
    loss = surrogate_loss(new, old, torch.tensor([1.0, 1.0, -2.0]), 0.2)
    assert loss.item() == pytest.approx(-0.1 / 3, abs=1e-6)


def test_value_loss_hand_computed():
    # V = 1.0, 0.0; V_old = 0.5, 0.5; R = 2.0, 0.6; clip 0.2
    #   sample 0: (1-2)^2 = 1;  clipped V = 0.7, (0.7-2)^2 = 1.69;  max 1.69
    #   sample 1: (0-.6)^2 = .36; clipped V = 0.3, (0.3-.6)^2 = .09;  max .36
    v, v_old, ret = torch.tensor([1.0, 0.0]), torch.tensor([0.5, 0.5]), torch.tensor([2.0, 0.6])
    assert value_loss(v, v_old, ret, 0.2).item() == pytest.approx((1.69 + 0.36) / 2)
    assert value_loss(v, v_old, ret, None).item() == pytest.approx((1.0 + 0.36) / 2)


def test_gaussian_log_prob_hand_computed():
    # a = (0.1, -0.2), mean = 0, sigma = 0.1: z = (1, -2);
    # log p = -0.5 (1 + 4) - 2 ln 0.1 - 2 * 0.5 ln(2 pi)
    lp = gaussian_log_prob(torch.tensor([[0.1, -0.2]]), torch.zeros(1, 2), torch.full((2,), 0.1))
    expected = -2.5 - 2 * math.log(0.1) - math.log(2 * math.pi)
    assert lp.item() == pytest.approx(expected, abs=1e-5)


def test_running_norm_matches_numpy():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) for n in (5, 17, 1, 40)]
    norm = RunningNorm(4, clip=100.0)
    for b in batches:
        norm.update(torch.tensor(b, dtype=torch.float32))
    data = np.concatenate(batches).astype(np.float32).astype(np.float64)
    assert np.allclose(norm.mean.numpy(), data.mean(0), atol=1e-9)
    assert np.allclose(norm.var.numpy(), data.var(0), atol=1e-9)
    assert norm.count.item() == len(data)
    x = torch.tensor(data[:3], dtype=torch.float32)
    expected = (data[:3] - data.mean(0)) / np.sqrt(data.var(0) + 1e-5)
    assert np.allclose(norm(x).numpy(), expected, atol=1e-5)
    assert norm(torch.full((1, 4), 1e6)).max().item() == 100.0  # clipped


def test_act_samples_mean_plus_sigma_noise_and_inference_is_mean():
    """The mean is computed here by hand from the weights (normalise with the running
    statistics, clip, Linear, SiLU, Linear); ``act`` adds N(0, sigma^2) noise around it, fresh
    per env and dimension; ``act_inference`` is that mean, deterministic, recording nothing."""
    cfg = PPOConfig(horizon=1, action_sigma=0.05)
    model = MLPActorCritic.from_configs(3, 2, MLPConfig((8,), (8,)), cfg,
                                        generator=torch.Generator().manual_seed(1))
    with torch.no_grad():  # non-trivial statistics and output bias, so each stage matters
        model.update_normalizer(3.0 + 2.0 * torch.randn(500, 3,
                                                       generator=torch.Generator().manual_seed(4)))
        model.actor[-1].bias.copy_(torch.tensor([0.5, -0.25]))
    ppo = PPO(model, cfg, num_envs=4000, generator=torch.Generator().manual_seed(2))
    obs = 3.0 + 2.0 * torch.randn(4000, 3, generator=torch.Generator().manual_seed(3))
    obs[0] = 100.0  # beyond the clip (5 standard deviations)
    norm = model.obs_norm
    x = ((obs.double() - norm.mean) / torch.sqrt(norm.var + 1e-5)).clamp(-5.0, 5.0)
    (w1, b1), (w2, b2) = ((m.weight.double(), m.bias.double()) for m in model.actor[::2])
    h = x @ w1.T + b1
    want = (h * torch.sigmoid(h)) @ w2.T + b2  # SiLU, the default activation
    mean = ppo.act_inference(obs)
    torch.testing.assert_close(mean.double(), want, rtol=1e-5, atol=1e-6)
    assert torch.equal(ppo.act_inference(obs), mean) and not ppo._pending
    a = ppo.act(obs)
    noise = (a - mean).double() / 0.05
    assert abs(noise.mean().item()) < 4 / math.sqrt(noise.numel())  # centred on the mean
    assert noise.std().item() == pytest.approx(1.0, rel=0.05)
    assert noise[:, 0].std().item() == pytest.approx(1.0, rel=0.1)  # every dimension
    assert abs(torch.corrcoef(noise.T)[0, 1].item()) < 0.1  # independent across dimensions
    assert torch.equal(ppo._pending["actions"], a)
    assert not torch.equal(ppo.act(obs), a)  # fresh noise every call


def test_correlated_noise_is_ar1_with_unit_marginal_and_restarts_at_episode_ends():
    """``noise_correlation`` beta: each env's exploration noise follows eps_t = beta eps_t-1 +
    sqrt(1 - beta^2) xi_t, so its lag-1 autocorrelation is beta and its marginal N(0, 1) (the
    log-probs stay the Gaussian's); an env whose episode ended starts afresh; beta 0 is PPO's
    white noise; the state travels with the checkpoint."""
    beta, n = 0.9, 4000
    cfg = PPOConfig(horizon=64, action_sigma=0.5, noise_correlation=beta)
    model = MLPActorCritic.from_configs(3, 2, MLPConfig((8,), (8,)), cfg,
                                        generator=torch.Generator().manual_seed(1))
    ppo = PPO(model, cfg, num_envs=n, generator=torch.Generator().manual_seed(2))
    obs = torch.randn(n, 3, generator=torch.Generator().manual_seed(3))
    mean = ppo.act_inference(obs)
    no, yes = torch.zeros(n, dtype=torch.bool), torch.ones(n, dtype=torch.bool)
    eps = []
    for t in range(40):
        eps.append((ppo.act(obs) - mean) / 0.5)
        done = yes if t == 29 else no  # every episode ends after step 29
        ppo.process_step(torch.zeros(n), done, no)
    eps = torch.stack(eps)  # [T, N, 2]
    assert eps[10:29].std().item() == pytest.approx(1.0, rel=0.03)
    lag1 = (eps[11:29] * eps[10:28]).mean().item()
    assert lag1 == pytest.approx(beta, abs=0.03)
    assert abs((eps[30] * eps[29]).mean().item()) < 0.05  # a new episode: fresh noise
    assert (eps[31] * eps[30]).mean().item() == pytest.approx(beta, abs=0.03)
    state = ppo.state_dict()
    again = PPO(model, cfg, num_envs=n, generator=torch.Generator().manual_seed(9))
    again.load_state_dict(state)
    torch.testing.assert_close(again.act(obs), ppo.act(obs))  # resumes the same process
    white = PPO(model, PPOConfig(horizon=64, action_sigma=0.5), num_envs=n,
                generator=torch.Generator().manual_seed(2))
    e0, e1 = ((white.act(obs) - mean) / 0.5 for _ in range(2))
    assert abs((e0 * e1).mean().item()) < 0.05
    with pytest.raises(ValueError, match="noise_correlation"):
        PPO(model, PPOConfig(noise_correlation=1.0), num_envs=2,
            generator=torch.Generator().manual_seed(0))


def test_update_first_ratio_is_one_and_normaliser_absorbs_rollout():
    cfg = from_dict(PPOConfig, {"horizon": 4, "epochs": 1, "minibatches": 1, "lr": 1e-3})
    model = MLPActorCritic.from_configs(3, 2, MLPConfig((8,), (8,)), cfg, critic_obs_dim=5,
                                        generator=torch.Generator().manual_seed(1))
    ppo = PPO(model, cfg, num_envs=6, generator=torch.Generator().manual_seed(2))
    g = torch.Generator().manual_seed(4)
    obs_seen = []
    for _ in range(4):
        obs, cobs = torch.randn(6, 3, generator=g), torch.randn(6, 5, generator=g)
        obs_seen.append(obs)
        ppo.act(obs, cobs)
        ppo.process_step(torch.randn(6, generator=g), torch.zeros(6, dtype=torch.bool),
                         torch.ones(6, dtype=torch.bool), torch.randn(6, 3, generator=g),
                         torch.randn(6, 5, generator=g))
    ppo.compute_returns(torch.randn(6, 3, generator=g), torch.randn(6, 5, generator=g))
    before = [p.detach().clone() for p in model.parameters()]
    losses = ppo.update()
    assert set(losses) == {"surrogate", "value", "approx_kl", "clip_fraction", "grad_norm",
                           "grad_clipped", "value_grad_norm", "lr"}
    assert losses["value_grad_norm"] == losses["grad_norm"]  # global: one norm
    assert losses["approx_kl"] == pytest.approx(0.0, abs=1e-7)  # one step: ratio was 1
    assert losses["clip_fraction"] == 0.0
    assert any(not torch.equal(a, b) for a, b in zip(before, model.parameters()))
    assert model.obs_norm.count.item() == 24 and model.critic_norm.count.item() == 24
    assert torch.allclose(model.obs_norm.mean.float(), torch.cat(obs_seen).mean(0), atol=1e-6)
    assert ppo.storage.step == 0


def test_config_unknown_key_raises():
    with pytest.raises(ValueError, match="unknown key"):
        from_dict(PPOConfig, {"entropy_coef": 0.01})
    assert from_dict(MLPConfig, {"actor_hidden": [4, 4]}).actor_hidden == (4, 4)


def test_adaptive_learning_rate_follows_kl():
    """desired_kl > 0: the lr shrinks by 1.5 when KL > 2 x desired and grows when < desired / 2,
    within [lr_min, lr_max]."""
    cfg = PPOConfig(horizon=2, lr=1e-3, desired_kl=0.01, lr_min=1e-4, lr_max=2e-3)
    model = MLPActorCritic(3, 2, MLPConfig((8,), (8,)), action_sigma=0.5)
    ppo = PPO(model, cfg, num_envs=1, generator=torch.Generator().manual_seed(0))
    ppo._adapt_lr(0.05)
    assert ppo.lr == pytest.approx(1e-3 / 1.5)
    ppo._adapt_lr(0.015)  # within the band: unchanged
    assert ppo.lr == pytest.approx(1e-3 / 1.5)
    for _ in range(10):
        ppo._adapt_lr(0.0)
    assert ppo.lr == pytest.approx(2e-3)
    for _ in range(20):
        ppo._adapt_lr(1.0)
    assert ppo.lr == pytest.approx(1e-4)


def _one_update(grad_clip: str, reward_scale: float):
    """A PPO update on random data whose returns are ``reward_scale`` large (a critic far off
    them); returns (losses, the actor's weight change)."""
    cfg = from_dict(PPOConfig, {"horizon": 4, "epochs": 1, "minibatches": 1, "lr": 1e-3,
                                "max_grad_norm": 1.0, "grad_clip": grad_clip})
    model = MLPActorCritic.from_configs(3, 2, MLPConfig((8,), (8,)), cfg,
                                        generator=torch.Generator().manual_seed(1))
    ppo = PPO(model, cfg, num_envs=6, generator=torch.Generator().manual_seed(2))
    g = torch.Generator().manual_seed(4)
    for _ in range(4):
        ppo.act(torch.randn(6, 3, generator=g))
        ppo.process_step(reward_scale * torch.randn(6, generator=g),
                         torch.zeros(6, dtype=torch.bool), torch.zeros(6, dtype=torch.bool))
    ppo.compute_returns(torch.randn(6, 3, generator=g))
    before = [p.detach().clone() for p in model.actor.parameters()]
    losses = ppo.update()
    change = sum(float((a - b.detach()).square().sum())
                 for a, b in zip(before, model.actor.parameters()))
    return losses, change


def test_separate_clipping_keeps_a_large_value_loss_off_the_policy_step():
    """Under the global clip a critic far from large returns takes the whole norm (and the
    policy's gradient is scaled down with it); ``grad_clip: separate`` measures and clips the
    policy's gradient alone, which (advantages normalised) does not grow with the returns."""
    small, _ = _one_update("global", 1.0)
    big, _ = _one_update("global", 1000.0)
    sep_small, _ = _one_update("separate", 1.0)
    sep, d_sep = _one_update("separate", 1000.0)
    assert big["grad_norm"] > 30 * small["grad_norm"]  # the critic dominates the global norm
    assert big["value_grad_norm"] == big["grad_norm"]
    assert sep["value_grad_norm"] > 30 * sep["grad_norm"]  # ... and is clipped on its own
    assert sep["grad_norm"] == pytest.approx(sep_small["grad_norm"], rel=0.5)
    assert sep["grad_norm"] < big["grad_norm"] / 30 and d_sep > 0
    with pytest.raises(ValueError, match="grad_clip"):
        _one_update("both", 1.0)


def _adapting_ppo(critic_lr: float) -> PPO:
    cfg = PPOConfig(horizon=4, epochs=1, minibatches=1, lr=1e-3, desired_kl=0.01, lr_min=1e-5,
                    lr_max=2e-3, critic_lr=critic_lr)
    model = MLPActorCritic.from_configs(3, 2, MLPConfig((8,), (8,)), cfg,
                                        generator=torch.Generator().manual_seed(1))
    return PPO(model, cfg, num_envs=6, generator=torch.Generator().manual_seed(2))


def _train_once(ppo: PPO, seed: int = 4) -> None:
    g = torch.Generator().manual_seed(seed)
    for _ in range(4):
        ppo.act(torch.randn(6, 3, generator=g))
        ppo.process_step(torch.randn(6, generator=g), torch.zeros(6, dtype=torch.bool),
                         torch.zeros(6, dtype=torch.bool))
    ppo.compute_returns(torch.randn(6, 3, generator=g))
    ppo.update()


def test_critic_lr_keeps_the_critics_step_off_the_adapted_lr():
    """``critic_lr`` > 0: the critic's weights are their own Adam group at that constant lr;
    the KL-adapted lr moves the policy's group alone (0: one group, one lr for both)."""
    shared, apart = _adapting_ppo(0.0), _adapting_ppo(3e-4)
    assert len(shared.optimizer.param_groups) == 1 and len(apart.optimizer.param_groups) == 2
    critic = {id(p) for p in apart.model.critic.parameters()}
    assert {id(p) for p in apart.optimizer.param_groups[1]["params"]} == critic
    assert not critic & {id(p) for p in apart.optimizer.param_groups[0]["params"]}
    for _ in range(20):  # a policy that moved far: the adapted lr sinks to its floor
        shared._adapt_lr(1.0)
        apart._adapt_lr(1.0)
    assert shared.lr == apart.lr == pytest.approx(1e-5)
    assert shared.optimizer.param_groups[0]["lr"] == pytest.approx(1e-5)
    assert apart.optimizer.param_groups[1]["lr"] == pytest.approx(3e-4)  # the critic's: kept
    with pytest.raises(ValueError, match="critic_lr"):
        _adapting_ppo(-1.0)


def test_a_resume_turns_critic_lr_on_or_off_and_each_weight_keeps_its_moments():
    """A checkpoint saved with one optimizer group loads into a PPO with ``critic_lr`` (two)
    and back: every weight keeps its Adam moments, the policy's group its adapted lr, the
    critic's group the lr it is configured with; both then update as a fresh run would."""
    one = _adapting_ppo(0.0)
    _train_once(one)
    one._adapt_lr(1.0)
    state = one.state_dict()
    two = _adapting_ppo(3e-4)
    two.load_state_dict(state)
    assert two.lr == pytest.approx(one.lr)
    assert two.optimizer.param_groups[1]["lr"] == pytest.approx(3e-4)
    moments = {id(p): s["exp_avg"] for p, s in one.optimizer.state.items()}
    names = {id(p): n for n, p in one.model.named_parameters()}
    by_name = {names[k]: v for k, v in moments.items()}
    for n, p in two.model.named_parameters():
        assert torch.equal(two.optimizer.state[p]["exp_avg"], by_name[n]), n
    _train_once(two, seed=5)
    back = _adapting_ppo(0.0)
    back.load_state_dict(two.state_dict())
    assert len(back.optimizer.param_groups) == 1 and back.lr == pytest.approx(two.lr)
    _train_once(back, seed=6)
