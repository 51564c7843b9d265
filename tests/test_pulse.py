"""PULSE-X model pieces: shapes, the KL term by hand, the frozen latent action interface."""

import math

import numpy as np
import pytest
import torch
from torch import nn

from pdc.envs.latent import (IMITATION_GOAL_DIM, PROPRIO_DIM, LatentActions,
                             split_imitation_obs)
from pdc.envs.observations import imitation_goal, proprioception
from pdc.models.pulse import (Gaussian, Pulse, PulseConfig, kl_diag_gaussians, load_pulse,
                              save_pulse)
from pdc.rl.dagger import env_minibatches, linear_schedule
from pdc.train.prior import DistillLossConfig, distill_loss

CFG = PulseConfig(latent_dim=8, encoder_hidden=(32,), decoder_hidden=(32, 16),
                  prior_hidden=(16,))


def _model(cfg=CFG, seed=0) -> Pulse:
    return Pulse(PROPRIO_DIM, IMITATION_GOAL_DIM, 153, cfg, torch.Generator().manual_seed(seed))


def test_observation_sizes_match_the_observation_functions():
    rng = np.random.default_rng(0)
    n, b = 2, 52
    quat = rng.normal(size=(n, b, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    vec = lambda: rng.normal(size=(n, b, 3))  # noqa: E731
    prop = proprioception(vec(), quat, vec(), vec(), rng.normal(size=(n, 30, 3)))
    goal = imitation_goal(vec(), quat, vec(), vec(), vec(), quat, vec(), vec())
    assert prop.shape == (n, PROPRIO_DIM) and PROPRIO_DIM == 868
    assert goal.shape == (n, IMITATION_GOAL_DIM) and IMITATION_GOAL_DIM == 1248
    obs = torch.from_numpy(np.concatenate([prop, goal], axis=1))
    p, g = split_imitation_obs(obs)
    assert torch.equal(p, torch.from_numpy(prop)) and torch.equal(g, torch.from_numpy(goal))
    with pytest.raises(ValueError, match="expected 868"):
        split_imitation_obs(obs[:, :-1])


def test_model_shapes_any_batch():
    m = _model().requires_grad_(False)
    for batch in [(5,), (3, 4)]:
        prop, goal = torch.randn(*batch, PROPRIO_DIM), torch.randn(*batch, IMITATION_GOAL_DIM)
        q, p = m.encode(prop, goal), m.prior_dist(prop)
        for g in (q, p):
            assert g.mean.shape == g.log_sigma.shape == (*batch, 8)
        assert m.decode(prop, q.mean).shape == (*batch, 153)
        assert m(prop, goal).shape == (*batch, 153)
    # log-sigma is clamped, the untrained posterior and prior start near N(0, 1)
    assert float(q.log_sigma.abs().max()) < 0.5
    big = Pulse(PROPRIO_DIM, IMITATION_GOAL_DIM, 153, CFG).requires_grad_(False)
    with torch.no_grad():
        big.prior[-1].bias.fill_(100.0)
    assert float(big.prior_dist(prop).log_sigma.max()) == CFG.log_sigma_max


def test_residual_encoder_adds_the_prior_mean():
    m = _model()
    prop, goal = torch.randn(4, PROPRIO_DIM), torch.randn(4, IMITATION_GOAL_DIM)
    x = torch.cat([m.proprio_norm(prop), m.goal_norm(goal)], dim=-1)
    enc_mean = m.encoder(x)[..., :8]
    torch.testing.assert_close(m.encode(prop, goal).mean, m.prior_dist(prop).mean + enc_mean)
    plain = _model(PulseConfig(**{**CFG.__dict__, "residual_encoder": False}))
    torch.testing.assert_close(plain.encode(prop, goal).mean, plain.encoder(
        torch.cat([plain.proprio_norm(prop), plain.goal_norm(goal)], -1))[..., :8])


def test_kl_of_two_diagonal_gaussians_by_hand():
    # dim 0: q = N(1, 1), p = N(0, 2^2): log 2 + (1 + 1) / 8 - 1/2;  dim 1: q = p -> 0
    q = Gaussian(torch.tensor([1.0, 0.3]), torch.tensor([0.0, math.log(0.5)]))
    p = Gaussian(torch.tensor([0.0, 0.3]), torch.tensor([math.log(2.0), math.log(0.5)]))
    assert float(kl_diag_gaussians(q, p)) == pytest.approx(math.log(2) + 0.25 - 0.5, abs=1e-6)
    assert float(kl_diag_gaussians(q, q)) == pytest.approx(0.0, abs=1e-7)
    g = torch.Generator().manual_seed(0)
    q = Gaussian(torch.randn(3, 5, generator=g), torch.randn(3, 5, generator=g))
    p = Gaussian(torch.randn(3, 5, generator=g), torch.randn(3, 5, generator=g))
    ref = torch.distributions.kl_divergence(
        torch.distributions.Normal(q.mean, q.log_sigma.exp()),
        torch.distributions.Normal(p.mean, p.log_sigma.exp())).sum(-1)
    torch.testing.assert_close(kl_diag_gaussians(q, p), ref)


def test_distill_loss_terms():
    m = _model()
    t, b = 4, 3
    prop, goal = torch.randn(t, b, PROPRIO_DIM), torch.randn(t, b, IMITATION_GOAL_DIM)
    labels, noise = torch.randn(t, b, 153), torch.zeros(t, b, 8)
    first = torch.zeros(t, b, dtype=torch.bool)
    cfg = DistillLossConfig(smooth_weight=0.5)
    total, parts = distill_loss(m, prop, goal, labels, first, noise, cfg, kl_weight=0.1)
    with torch.no_grad():
        q, p = m.encode(prop, goal), m.prior_dist(prop)
        action = (m.decode(prop, q.mean) - labels).square().sum(-1).mean()
        kl = kl_diag_gaussians(q, p).mean()
        smooth = (q.mean[1:] - q.mean[:-1]).square().sum(-1).mean()
    assert parts["loss/action"] == pytest.approx(float(action), rel=1e-5)
    assert parts["loss/action_mse"] == pytest.approx(float(action) / 153, rel=1e-5)
    assert parts["loss/kl"] == pytest.approx(float(kl), rel=1e-5)
    assert parts["loss/smooth"] == pytest.approx(float(smooth), rel=1e-5)
    assert total.item() == pytest.approx(float(action + 0.1 * kl + 0.5 * smooth), rel=1e-5)
    # smoothness never pairs steps across an episode start
    _, parts = distill_loss(m, prop, goal, labels, torch.ones(t, b, dtype=torch.bool), noise,
                            cfg, 0.1)
    assert parts["loss/smooth"] == 0.0


def test_prior_mean_dropout_decodes_the_chosen_samples_at_the_prior_mean():
    """``prior_mean_dropout``: the samples of ``drop`` are decoded at mu_p(s_p) (z ~ q for the
    others), so the action loss of a dropped sample trains the decoder and the prior's mean
    (D(s_p, mu_p) is the goal-free action); the KL and smoothness terms are unchanged."""
    m = _model()
    with torch.no_grad():  # a prior mean away from 0 and a decoder that answers to z
        m.prior[-1].bias.uniform_(-1, 1, generator=torch.Generator().manual_seed(1))
        m.decoder[-1].weight.mul_(100.0)
    t, b = 3, 4
    g = torch.Generator().manual_seed(2)
    prop, goal = torch.randn(t, b, PROPRIO_DIM, generator=g), torch.randn(
        t, b, IMITATION_GOAL_DIM, generator=g)
    labels, noise = torch.randn(t, b, 153, generator=g), torch.randn(t, b, 8, generator=g)
    first = torch.zeros(t, b, dtype=torch.bool)
    drop = torch.zeros(t, b, dtype=torch.bool)
    drop[:, 1] = True
    cfg = DistillLossConfig(smooth_weight=0.0, prior_mean_dropout=0.25)
    _, plain = distill_loss(m, prop, goal, labels, first, noise, cfg, 0.1)
    _, parts = distill_loss(m, prop, goal, labels, first, noise, cfg, 0.1, drop)
    with torch.no_grad():
        p = m.prior_dist(prop)
        q = m.encode(prop, goal, p)
        z = torch.where(drop.unsqueeze(-1), p.mean, q.sample(noise))
        action = (m.decode(prop, z) - labels).square().sum(-1).mean()
    assert parts["loss/action"] == pytest.approx(float(action), rel=1e-5)
    assert abs(parts["loss/action"] - plain["loss/action"]) > 1e-3 * plain["loss/action"]
    assert parts["loss/kl"] == pytest.approx(plain["loss/kl"], rel=1e-6)
    # only the prior's mean path reaches the prior net from a dropped sample's action loss
    only = torch.zeros(t, b, dtype=torch.bool)
    only[0, 0] = True
    m.zero_grad()
    z = torch.where(only.unsqueeze(-1), m.prior_dist(prop).mean, torch.zeros(t, b, 8))
    (m.decode(prop, z) - labels)[0, 0].square().sum().backward()
    assert m.prior[-1].weight.grad.abs().sum() > 0
    assert m.encoder[-1].weight.grad is None or m.encoder[-1].weight.grad.abs().sum() == 0


def test_latent_actions_are_frozen_and_residual_to_the_prior_mean():
    m = _model()
    with torch.no_grad():  # make the prior mean matter
        m.prior[-1].bias.uniform_(-1, 1, generator=torch.Generator().manual_seed(1))
    before = {k: v.clone() for k, v in m.state_dict().items()}
    latent = LatentActions(m, action_scale=1.0)
    assert not isinstance(latent, nn.Module)  # never part of a task policy's parameters
    assert (latent.latent_dim, latent.act_dim, latent.proprio_dim) == (8, 153, 868)
    prop = torch.randn(6, PROPRIO_DIM)
    task = nn.Linear(PROPRIO_DIM, 8)
    z_task = task(prop)
    actions = latent.actions(prop, z_task)
    with torch.no_grad():
        expected = m.decode(prop, m.prior_dist(prop).mean + z_task)
    torch.testing.assert_close(actions, expected)
    assert not actions.requires_grad
    # a task loss trains the task policy only, even with the frozen weights in the optimiser
    opt = torch.optim.Adam([*task.parameters(), *m.parameters()], lr=0.1)
    loss = z_task.square().sum() + (actions * z_task.sum()).sum()
    loss.backward()
    opt.step()
    assert task.weight.grad is not None
    assert all(p.grad is None and not p.requires_grad for p in m.parameters())
    for k, v in m.state_dict().items():
        assert torch.equal(v, before[k]), k
    assert not m.training
    with pytest.raises(ValueError, match="latent 8"):
        latent.actions(prop, torch.zeros(6, 48))


def test_model_folder_round_trip(tmp_path):
    m = _model(seed=3)
    m.update_normalizer(torch.randn(10, PROPRIO_DIM), torch.randn(10, IMITATION_GOAL_DIM))
    save_pulse(tmp_path, m, {"revision": "abc", "pulse": {"action_scale": 0.5}})
    loaded, resolved = load_pulse(tmp_path)
    assert resolved["revision"] == "abc" and resolved["pulse"]["proprio_dim"] == 868
    for k, v in m.state_dict().items():
        assert torch.equal(v, loaded.state_dict()[k]), k
    latent = LatentActions.load(tmp_path)
    assert latent.action_scale == 0.5
    prop, z = torch.randn(2, PROPRIO_DIM), torch.randn(2, 8)
    torch.testing.assert_close(latent.actions(prop, z), LatentActions(m).actions(prop, z))
    with pytest.raises(FileNotFoundError, match="distill_prior"):
        load_pulse(tmp_path / "missing")


def test_schedule_and_minibatches():
    assert linear_schedule(0.001, 0.01, 10, 0) == 0.001
    assert linear_schedule(0.001, 0.01, 10, 5) == pytest.approx(0.0055)
    assert linear_schedule(0.001, 0.01, 10, 50) == 0.01
    assert linear_schedule(0.001, 0.01, 0, 0) == 0.01
    groups = env_minibatches(10, 3, torch.Generator().manual_seed(0))
    assert len(groups) == 3 and sorted(torch.cat(groups).tolist()) == list(range(10))


def test_authority_grows_with_the_latent_scale_and_is_reported_in_radians(mini_library):
    """pdc.eval.authority: the action change under z ~ N(0, s^2) rises with s, and its radian
    figure is the action figure times action_scale x half-range (a prior at scale 0.2 moves
    targets 5x less per action unit than one at 1.0)."""
    from pdc.data.motionlib import MotionLibrary
    from pdc.envs.latent import LatentActions
    from pdc.eval.authority import action_authority, standing_proprio
    proprio, half_range = standing_proprio(MotionLibrary.load(mini_library), 4)
    assert proprio.shape == (4, PROPRIO_DIM) and half_range.shape == (153,)
    figures = {}
    for scale in (1.0, 0.2):
        a = action_authority(LatentActions(_model(), action_scale=scale), proprio, half_range)
        changes = [a[f"s{s:g}"]["action_change"] for s in (0.36, 1.0, 3.0)]
        assert changes[0] < changes[1] < changes[2], changes
        assert a["jacobian_norm_per_action"] > 0
        figures[scale] = a
    assert figures[0.2]["s1"]["action_change"] == figures[1.0]["s1"]["action_change"]
    assert figures[0.2]["s1"]["target_change_rad"] == pytest.approx(
        0.2 * figures[1.0]["s1"]["target_change_rad"], rel=1e-3)


def test_rollout_authority_spreads_the_wrists_with_the_latent_scale(mini_library):
    """pdc.eval.authority.rollout_authority: copies of the humanoid from one standing start,
    acting through the decoder with z_task ~ N(0, s^2) for the exploration steps: at s = 0 every
    copy does the same (no spread, no gain), and the wrists' spread and the decoder's gain per
    unit of z are positive and rise from s = 0.36 to s = 3; the upright share is a share."""
    from pdc.data.motionlib import MotionLibrary
    from pdc.eval.authority import rollout_authority
    out = rollout_authority(LatentActions(_model(), action_scale=0.2),
                            MotionLibrary.load(mini_library), sigmas=(0.0, 0.36, 3.0),
                            rollouts=4, starts=1, explore_steps=10, total_steps=20)
    assert out["rollouts"] == 4 and out["starts"] == 1 and out["start_frames"] == "standing"
    still = out["s0"]
    assert still["wrist_spread_m"] == {"L": 0.0, "R": 0.0} and still["action_change_per_z"] == 0
    low, high = out["s0.36"], out["s3"]
    for side in ("L", "R"):
        assert 0 < low["wrist_spread_m"][side] < high["wrist_spread_m"][side]
    assert low["action_change_per_z"] > 0 and high["action_change_per_z"] > 0
    assert all(0.0 <= out[k]["upright_frac"] <= 1.0 for k in ("s0", "s0.36", "s3"))
    # held: one draw per copy for the whole exploration, a command rather than noise; its
    # first step is the fresh run's (same generator), the rest differ
    held = rollout_authority(LatentActions(_model(), action_scale=0.2),
                             MotionLibrary.load(mini_library), sigmas=(0.36, 3.0),
                             rollouts=4, starts=1, explore_steps=10, total_steps=20, held=True)
    for side in ("L", "R"):
        assert 0 < held["s0.36"]["wrist_spread_m"][side] < held["s3"]["wrist_spread_m"][side]
    assert held["s3"]["wrist_spread_m"] != high["wrist_spread_m"]
    with pytest.raises(ValueError, match="explore_steps"):
        rollout_authority(LatentActions(_model()), MotionLibrary.load(mini_library),
                          explore_steps=40, total_steps=20)


def test_authority_starts_are_the_tabletops_standing_frames_or_the_clips_first(mini_library):
    """pdc.eval.authority.authority_starts: ``standing`` picks frames spread evenly over the
    library's standing frames (the tabletop's starts), each a (clip, frame within it) pair that
    points back at that library frame; ``clips`` keeps the earlier measure (first frames of
    the standing clips, in order); bad settings are refused."""
    from pdc.data.motionlib import STANDING_SPEED, MotionLibrary
    from pdc.eval.authority import AuthorityConfig, authority_starts
    from pdc.eval.standing import standing_starts
    lib = MotionLibrary.load(mini_library)
    ids = lib.standing_frames(STANDING_SPEED)
    clips, frames = authority_starts(lib, 5)
    assert clips.shape == frames.shape == (5,)
    assert (frames >= 0).all() and (frames < lib.clip_length[clips]).all()
    picked = lib.clip_start[clips] + frames
    assert set(picked.tolist()) <= set(ids.tolist())
    assert picked[0] == ids[0] and picked[-1] == ids[-1]  # the set's two ends, spread between
    assert (np.diff(picked) > 0).all()
    one_clip, one_frame = authority_starts(lib, 1)
    assert lib.clip_start[one_clip[0]] + one_frame[0] == ids[0]
    first, zero = authority_starts(lib, 3, "clips", 1.3)
    assert first.tolist() == standing_starts(lib, 1.3)[:3].tolist() and not zero.any()
    with pytest.raises(ValueError, match="start_frames"):
        authority_starts(lib, 2, "table")
    with pytest.raises(ValueError, match="starts 0"):
        authority_starts(lib, 0)
    with pytest.raises(ValueError, match="start_frames"):
        AuthorityConfig(start_frames="table")


def test_rollout_authority_does_not_depend_on_the_thread_count(mini_library):
    """``authority.num_threads`` only splits the simulation: 1 and 2 threads give the same
    figures, from the tabletop's standing starts and from the clips' first frames."""
    from pdc.data.motionlib import MotionLibrary
    from pdc.eval.authority import rollout_authority
    lib = MotionLibrary.load(mini_library)
    for frames in ("standing", "clips"):
        one, two = (rollout_authority(LatentActions(_model(), action_scale=0.2), lib,
                                      sigmas=(1.0,), rollouts=3, starts=2, explore_steps=6,
                                      total_steps=12, held=True, num_threads=k,
                                      start_frames=frames) for k in (1, 2))
        assert one == two and one["start_frames"] == frames
