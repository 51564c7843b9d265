"""The CNN(-Siamese)-GRU image policy and recurrent PPO: hidden-state resets while acting and in
the chunked forward, chunked == step-by-step, GRU bypassed == feed-forward PPO, uint8 images in
storage, model shapes per modality and Siamese weight sharing, storage bytes per sample, and a
tiny memory task that only a recurrent policy solves."""

from __future__ import annotations

import copy
import math

import pytest
import torch
import torch.nn.functional as F

from pdc.config import from_dict
from pdc.models.visual import VisualActorCritic, VisualPolicyConfig
from pdc.rl.checkpoint import latest_checkpoint, load_checkpoint
from pdc.rl.config import PPOConfig, RunnerConfig
from pdc.rl.ppo import PPO, gaussian_log_prob
from pdc.rl.recurrent import RecurrentPPO, bytes_per_sample
from pdc.rl.runner import Runner

torch.set_num_threads(1)

TINY = dict(image_size=8, cnn_channels=(8, 8), cnn_kernels=(3, 3), cnn_features=16,
            gru_hidden=16, mlp_hidden=(32,), critic_hidden=(32,))
PROPRIO, CRITIC, ACT = 5, 7, 2


def make_model(modality="rgb", recurrent=True, seed=0, **kw) -> VisualActorCritic:
    cfg = VisualPolicyConfig(modality=modality, recurrent=recurrent, **{**TINY, **kw})
    return VisualActorCritic(PROPRIO, ACT, cfg, action_sigma=0.3, critic_obs_dim=CRITIC,
                             generator=torch.Generator().manual_seed(seed))


def random_obs(model: VisualActorCritic, lead: tuple[int, ...], g: torch.Generator) -> dict:
    shape = model.cfg.image_shape()
    return {"image": torch.randint(0, 256, (*lead, *shape), generator=g, dtype=torch.uint8),
            "proprio": torch.randn(*lead, PROPRIO, generator=g)}


def at(obs: dict, t) -> dict:
    return {k: v[t] for k, v in obs.items()}


def rollout(learners, steps: int, num_envs: int, seed: int = 3) -> None:
    """Feed the same random rollout (dones and time-outs included) to each learner."""
    g = torch.Generator().manual_seed(seed)
    model = learners[0].model
    for _ in range(steps):
        obs, cobs = random_obs(model, (num_envs,), g), torch.randn(num_envs, CRITIC, generator=g)
        final = random_obs(model, (num_envs,), g)
        fcobs = torch.randn(num_envs, CRITIC, generator=g)
        reward = torch.randn(num_envs, generator=g)
        u = torch.rand(num_envs, generator=g)
        term, trunc = u < 0.15, (u > 0.8)
        actions = [ln.act(obs, cobs) for ln in learners]
        for a in actions[1:]:
            assert torch.equal(a, actions[0])
        for ln in learners:
            ln.process_step(reward, term, trunc, final, fcobs)
    g_last = torch.Generator().manual_seed(seed + 1)
    last = random_obs(model, (num_envs,), g_last)
    lcobs = torch.randn(num_envs, CRITIC, generator=g_last)
    for ln in learners:
        ln.compute_returns(last, lcobs)


# -- (5) model shapes and the Siamese encoder ----------------------------------------------------
@pytest.mark.parametrize("modality,size,shape", [("rgb", 16, (16, 16, 3)),
                                                 ("rgbd", 24, (24, 24, 4)),
                                                 ("stereo", 16, (2, 16, 16, 3))])
def test_shapes_per_modality(modality, size, shape):
    model = make_model(modality, image_size=size, cnn_channels=(32, 32, 32),
                       cnn_kernels=(5, 3, 3))
    assert model.cfg.image_shape() == shape
    eyes = 2 if modality == "stereo" else 1
    assert model.feature_dim == eyes * 16 + PROPRIO
    g = torch.Generator().manual_seed(0)
    obs = random_obs(model, (4,), g)
    mean, h = model.step(obs, model.initial_hidden(4))
    assert mean.shape == (4, ACT) and h.shape == (4, 16)
    assert model.value(obs, torch.randn(4, CRITIC)).shape == (4,)
    seq = random_obs(model, (3, 4), g)
    assert model.sequence(seq, model.initial_hidden(4)).shape == (3, 4, ACT)
    assert model.value(seq, torch.randn(3, 4, CRITIC)).shape == (3, 4)
    with pytest.raises(TypeError, match="uint8"):
        model.step({**obs, "image": obs["image"].float()}, h)
    with pytest.raises(ValueError, match="expected"):
        model.step({**obs, "image": obs["image"][:, 1:]}, h)


def test_stereo_shares_one_cnn_and_swapping_eyes_swaps_feature_halves():
    model = make_model("stereo", image_size=16)
    convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 2  # one CNN (two layers), not one per eye
    image = random_obs(model, (3,), torch.Generator().manual_seed(1))["image"]
    feats = model.image_features(image)
    swapped = model.image_features(image.flip(1))
    assert feats.shape == (3, 32)
    assert torch.allclose(swapped, torch.cat([feats[:, 16:], feats[:, :16]], 1), atol=1e-6)
    left_alone = model.cnn((image[:, 0].float() / 255 - 0.5).permute(0, 3, 1, 2))
    assert torch.allclose(feats[:, :16], left_alone, atol=1e-6)


def test_config_from_dict_and_default_sizes():
    cfg = from_dict(VisualPolicyConfig, {"modality": "rgbd", "mlp_hidden": [64, 64]})
    assert cfg.mlp_hidden == (64, 64) and cfg.size == 100 and cfg.image_shape() == (100, 100, 4)
    assert VisualPolicyConfig().image_shape() == (2, 80, 80, 3)
    assert VisualPolicyConfig(modality="rgb").size == 128
    with pytest.raises(ValueError, match="unknown key"):
        from_dict(VisualPolicyConfig, {"lstm": True})


# -- (1) hidden-state resets ----------------------------------------------------------------------
def test_acting_resets_hidden_of_done_envs_and_keeps_chunk_starts():
    model = make_model()
    cfg = PPOConfig(horizon=4, seq_len=2)
    ppo = RecurrentPPO(model, cfg, 3, torch.Generator().manual_seed(0))
    g = torch.Generator().manual_seed(1)
    hidden_before = []
    for t in range(4):
        hidden_before.append(ppo.hidden.clone())
        ppo.act(random_obs(model, (3,), g), torch.randn(3, CRITIC, generator=g))
        assert (ppo.hidden.abs().sum(1) > 0).all()  # advanced: no longer zero
        h = ppo.hidden.clone()
        term, trunc = torch.tensor([t == 1, False, False]), torch.tensor([False, t == 1, False])
        ppo.process_step(torch.zeros(3), term, trunc, random_obs(model, (3,), g),
                         torch.randn(3, CRITIC, generator=g))
        if t == 1:  # env 0 terminated, env 1 truncated: zeroed; env 2 carried on
            assert (ppo.hidden[:2] == 0).all() and torch.equal(ppo.hidden[2], h[2])
        else:
            assert torch.equal(ppo.hidden, h)
    assert torch.equal(ppo.chunk_hidden[0], hidden_before[0])  # zeros at the rollout start
    assert torch.equal(ppo.chunk_hidden[1], hidden_before[2])  # the hidden step 2 acted from
    assert (ppo.chunk_hidden[1][:2] == 0).all() and (ppo.chunk_hidden[1][2] != 0).all()

    state = ppo.state_dict()  # the hidden state travels in checkpoints
    again = RecurrentPPO(make_model(seed=5), cfg, 3, torch.Generator().manual_seed(9))
    again.load_state_dict(state)
    assert torch.equal(again.hidden, ppo.hidden)


def test_update_forward_reproduces_collection_log_probs_only_with_resets():
    """Re-running each chunk from its stored hidden, reset where an episode starts, gives the
    collection-time log-probs (ratio 1); without the resets it does not."""
    model = make_model()
    cfg = PPOConfig(horizon=8, seq_len=4, minibatches=2)
    ppo = RecurrentPPO(model, cfg, 4, torch.Generator().manual_seed(0))
    rollout([ppo], 8, 4)
    starts_seen = 0
    with torch.no_grad():
        for mb in ppo._minibatches():
            assert mb["obs"]["image"].shape[:2] == (4, 4) and mb["hidden"].shape == (4, 16)
            log_probs, values = ppo._evaluate(mb)
            assert torch.allclose(log_probs, mb["log_probs"], atol=1e-5)
            assert torch.allclose(values, mb["values"], atol=1e-6)
            starts = mb["starts"].clone()
            starts[0] = False  # resets at a chunk's first step are already in its hidden
            starts_seen += int(starts.sum())
            if starts.any():
                no_reset = model.sequence(mb["obs"], mb["hidden"], torch.zeros_like(starts))
                lp_no = gaussian_log_prob(mb["actions"], no_reset, model.action_std)
                assert not torch.allclose(lp_no[starts], log_probs[starts], atol=1e-4)
    assert starts_seen > 0


# -- (2) chunked == step by step -----------------------------------------------------------------
def test_chunked_sequence_equals_step_by_step_with_a_done_in_the_middle():
    model = make_model("stereo", image_size=16)
    g = torch.Generator().manual_seed(2)
    T, B = 6, 3
    obs = random_obs(model, (T, B), g)
    h0 = torch.randn(B, 16, generator=g)
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[3, 1] = True  # env 1's episode ended after step 2
    with torch.no_grad():
        chunked = model.sequence(obs, h0, starts)
        h, steps = h0.clone(), []
        for t in range(T):
            mean, h = model.step(at(obs, t), h)
            steps.append(mean)
            if t == 2:
                h[1] = 0.0  # what process_step does for a done env
        assert torch.allclose(chunked, torch.stack(steps), atol=1e-5)
        # env 1 from step 3 on is a fresh episode: the same as starting it alone from zeros
        h1 = torch.zeros(1, 16)
        for t in range(3, T):
            m1, h1 = model.step({k: v[t, 1:2] for k, v in obs.items()}, h1)
            assert torch.allclose(chunked[t, 1], m1[0], atol=1e-5)
        assert not torch.allclose(model.sequence(obs, h0)[3, 1], chunked[3, 1], atol=1e-4)


def test_gru_step_is_torch_gru_cell():
    model = make_model()
    g = torch.Generator().manual_seed(4)
    x, h = torch.randn(5, model.feature_dim, generator=g), torch.randn(5, 16, generator=g)
    gi = F.linear(x, model.gru.weight_ih, model.gru.bias_ih)
    with torch.no_grad():
        assert torch.allclose(model.gru_step(gi, h), model.gru(x, h), atol=1e-6)


# -- (3) GRU bypassed == feed-forward PPO --------------------------------------------------------
def test_bypassed_gru_update_equals_feed_forward_ppo():
    """With recurrent=False the model is also a feed-forward ActorCritic (action_mean/value over
    dict obs), so pdc.rl.ppo.PPO runs it as is. Same data, one epoch of one full-batch
    minibatch, same seeds: the same parameters and normaliser statistics after the update."""
    cfg = PPOConfig(horizon=8, seq_len=4, epochs=1, minibatches=1, lr=1e-3)
    ff_model = make_model(recurrent=False)
    rec_model = copy.deepcopy(ff_model)
    assert not ff_model.is_recurrent and rec_model.hidden_size == 0
    ff = PPO(ff_model, cfg, 4, torch.Generator().manual_seed(7))
    rec = RecurrentPPO(rec_model, cfg, 4, torch.Generator().manual_seed(7))
    rollout([ff, rec], 8, 4)
    assert torch.allclose(ff.storage["advantages"], rec.storage["advantages"])
    before = copy.deepcopy(ff_model.state_dict())
    l_ff, l_rec = ff.update(), rec.update()
    for k in ("surrogate", "value", "grad_norm"):
        assert l_rec[k] == pytest.approx(l_ff[k], rel=1e-5, abs=1e-7)
    moved = 0
    for (name, a), b in zip(ff_model.state_dict().items(), rec_model.state_dict().values()):
        assert torch.allclose(a, b, atol=1e-6), name
        moved += int(not torch.equal(a, before[name]))
    assert moved > 10 and rec_model.proprio_norm.count.item() == 32


def test_runner_picks_the_learner_from_is_recurrent(tmp_path):
    env = CueMemoryEnv(4)
    runner_cfg = RunnerConfig(iterations=2, save_every=1, progress=False)
    ppo_cfg = PPOConfig(horizon=6, seq_len=3, epochs=1, minibatches=2)
    for rec, cls in ((True, RecurrentPPO), (False, PPO)):
        model = memory_model(env, rec, ppo_cfg)
        runner = Runner(env, model, ppo_cfg, runner_cfg, tmp_path / str(rec))
        assert type(runner.ppo) is cls
    with pytest.raises(TypeError, match="RecurrentPPO"):
        PPO(memory_model(env, True, ppo_cfg), ppo_cfg, 4, torch.Generator())
    with pytest.raises(ValueError, match="multiple"):
        RecurrentPPO(memory_model(env, True, ppo_cfg), PPOConfig(horizon=6, seq_len=4), 4,
                     torch.Generator())


# -- (4) images stay uint8 ------------------------------------------------------------------------
def test_images_stay_uint8_in_storage_and_minibatches():
    model = make_model("stereo", image_size=16)
    ppo = RecurrentPPO(model, PPOConfig(horizon=4, seq_len=2, minibatches=2), 2,
                       torch.Generator().manual_seed(0))
    rollout([ppo], 4, 2)
    st = ppo.storage
    assert st.data["obs/image"].dtype == torch.uint8
    assert st.data["obs/image"].shape == (4, 2, 2, 16, 16, 3)
    assert st.data["obs/proprio"].dtype == torch.float32
    assert set(st["obs"]) == {"image", "proprio"} and "obs" in st
    mb = next(iter(ppo._minibatches()))
    assert mb["obs"]["image"].dtype == torch.uint8 and mb["obs"]["image"].shape[:2] == (2, 2)


def test_bytes_per_sample_hand_computed():
    # image 2 x 4 x 4 x 3 uint8 = 96 B; proprio 5 float32 = 20; critic 7 x 4 = 28; actions 2 x 4
    # = 8; scalars 5 x 4 + 1 = 21; hidden 8 x 4 B per 4 steps = 8  ->  181 B
    obs = {"image": torch.zeros(3, 2, 4, 4, 3, dtype=torch.uint8), "proprio": torch.zeros(3, 5)}
    assert bytes_per_sample(obs, 7, 2, hidden_size=8, seq_len=4) == 181
    # the paper's sizes (the module docstring): stereo 80x80 uint8, proprio 868, critic 1421,
    # act 48 float32, five float32 scalars and a bool, H 128 float32 per seq_len 16 steps
    paper = {"image": torch.zeros(1, 2, 80, 80, 3, dtype=torch.uint8),
             "proprio": torch.zeros(1, 868)}
    want = 2 * 80 * 80 * 3 * 1 + 868 * 4 + 1421 * 4 + 48 * 4 + (5 * 4 + 1) + 128 * 4 / 16
    per = bytes_per_sample(paper, 1421, 48, 128, 16)
    assert per == want
    float_images = bytes_per_sample({**paper, "image": paper["image"].float()}, 1421, 48, 128, 16)
    assert float_images - per == 2 * 80 * 80 * 3 * 3  # what storing the images as uint8 saves


def test_bytes_per_sample_is_what_the_storage_holds():
    """Every tensor a recurrent rollout keeps (the storage's fields after compute_returns and
    the chunk-start hidden states), per (step, env) sample."""
    model = make_model("stereo", image_size=16)
    horizon, envs, seq_len = 4, 3, 2
    ppo = RecurrentPPO(model, PPOConfig(horizon=horizon, seq_len=seq_len, minibatches=1), envs,
                       torch.Generator().manual_seed(0))
    rollout([ppo], horizon, envs)
    g = torch.Generator().manual_seed(9)
    ppo.compute_returns(random_obs(model, (envs,), g), torch.randn(envs, CRITIC, generator=g))
    held = sum(v.nbytes for v in ppo.storage.data.values()) + ppo.chunk_hidden.nbytes
    example = random_obs(model, (1,), g)
    assert bytes_per_sample(example, CRITIC, ACT, model.hidden_size, seq_len) == \
        held / (horizon * envs)


# -- (6) a memory task, end to end ---------------------------------------------------------------
class CueMemoryEnv:
    """Recall a colour cue: at t = 0 the image is red (cue +1) or blue (cue -1), then grey; each
    of the EPISODE steps pays cue * clamp(a, -1, 1). A feed-forward policy can earn only the
    first step (return <= 1); a recurrent one can earn all three (return 3). All envs end
    (terminated) together every EPISODE steps. proprio: one-hot step [EPISODE + 1]; privileged
    critic obs: [cue, one-hot step]. Follows pdc.rl.vecenv with dict observations."""

    act_dim, episode, size = 1, 3, 8

    def __init__(self, num_envs: int, seed: int = 0):
        self.num_envs = num_envs
        self.obs_dim = self.episode + 1
        self.critic_obs_dim = self.episode + 2
        self.rng = torch.Generator().manual_seed(seed)
        self.t = torch.zeros(num_envs, dtype=torch.long)
        self.cue = torch.ones(num_envs)

    def _new(self, rows: torch.Tensor) -> None:
        self.cue[rows] = torch.randint(0, 2, (len(rows),), generator=self.rng).float() * 2 - 1
        self.t[rows] = 0

    def _obs(self) -> dict:
        img = torch.full((self.num_envs, self.size, self.size, 3), 128, dtype=torch.uint8)
        img[(self.t == 0) & (self.cue > 0)] = torch.tensor([255, 0, 0], dtype=torch.uint8)
        img[(self.t == 0) & (self.cue < 0)] = torch.tensor([0, 0, 255], dtype=torch.uint8)
        return {"image": img, "proprio": F.one_hot(self.t, self.episode + 1).float()}

    def get_critic_obs(self) -> torch.Tensor:
        return torch.cat([self.cue[:, None], F.one_hot(self.t, self.episode + 1).float()], 1)

    def reset(self) -> dict:
        self._new(torch.arange(self.num_envs))
        return self._obs()

    def step(self, actions: torch.Tensor):
        reward = self.cue * actions[:, 0].clamp(-1, 1)
        self.t += 1
        terminated = self.t >= self.episode
        info = {"final_obs": self._obs(), "final_critic_obs": self.get_critic_obs(),
                "reward_terms": {"recall": reward}}
        self._new(terminated.nonzero().squeeze(-1))
        return self._obs(), reward, terminated, torch.zeros_like(terminated), info


def memory_model(env: CueMemoryEnv, recurrent: bool, ppo_cfg: PPOConfig) -> VisualActorCritic:
    cfg = VisualPolicyConfig(modality="rgb", recurrent=recurrent, **TINY)
    return VisualActorCritic.from_configs(env.obs_dim, env.act_dim, cfg, ppo_cfg,
                                          env.critic_obs_dim, torch.Generator().manual_seed(0))


def train_memory(tmp_path, recurrent: bool, iterations: int = 25
                 ) -> tuple[list[float], VisualActorCritic]:
    env = CueMemoryEnv(32)
    ppo_cfg = PPOConfig(horizon=12, seq_len=4, lr=3e-3, epochs=4, minibatches=2,
                        action_sigma=0.5, gamma=0.9)
    runner = Runner(env, memory_model(env, recurrent, ppo_cfg), ppo_cfg,
                    RunnerConfig(iterations=iterations, save_every=iterations, progress=False),
                    tmp_path / f"rec{recurrent}")
    runner.obs, runner.critic_obs = env.reset(), env.get_critic_obs()
    returns = []
    for _ in range(iterations):
        returns.append(runner.collect()["episode/return"])
        runner.ppo.update()
    return returns, runner.ppo.model


def greedy_episodes(model: VisualActorCritic, n: int = 4096) -> tuple[float, float]:
    """One episode in each of ``n`` envs with the action means: (mean return, mean cue)."""
    env = CueMemoryEnv(n, seed=11)
    obs, hidden = env.reset(), model.initial_hidden(n)
    cue, total = env.cue.clone(), torch.zeros(n)
    with torch.no_grad():
        for _ in range(env.episode):
            mean, hidden = model.step(obs, hidden)
            obs, reward, *_ = env.step(mean)
            total += reward
    return total.mean().item(), cue.mean().item()


def test_recurrent_ppo_learns_a_memory_task_feed_forward_cannot(tmp_path):
    rec, rec_model = train_memory(tmp_path, True)
    ff, ff_model = train_memory(tmp_path, False)
    assert abs(rec[0]) < 0.5 and rec[-1] > 2.5, rec  # recalls the cue at the later steps
    rec_greedy, _ = greedy_episodes(rec_model)
    ff_greedy, cue = greedy_episodes(ff_model)
    assert rec_greedy > 2.9, rec_greedy  # measured 3.0
    # The feed-forward ceiling: only step 0 sees the cue (pays at most 1); later steps see
    # the same grey image and step number in every env, so a deterministic policy plays one
    # action c_t there whatever the cue and earns c_t x mean(cue): at most 1 + 2 |mean(cue)|
    # (measured 1.006 under 1.015 with 4,096 episodes).
    assert ff_greedy <= 1.0 + 2.0 * abs(cue) + 1e-6, (ff_greedy, cue)
    assert ff_greedy > 0.8, ff_greedy  # it did learn the first step
    # While training (sampled actions) the same ceiling of 1 in expectation; the last 5
    # collections are 640 episodes of returns in [-3, 3] (std <= 3): at most 4 standard
    # errors above it (measured 1.005; the greedy check above is the tight one)
    assert sum(ff[-5:]) / 5 < 1.0 + 4 * 3.0 / math.sqrt(5 * 128), ff


def test_recurrent_runner_checkpoints_the_hidden_state(tmp_path):
    env = CueMemoryEnv(4)
    ppo_cfg = PPOConfig(horizon=6, seq_len=3, epochs=1, minibatches=2)
    cfg = RunnerConfig(iterations=2, save_every=1, progress=False)
    runner = Runner(env, memory_model(env, True, ppo_cfg), ppo_cfg, cfg, tmp_path / "ck")
    runner.learn()
    saved = load_checkpoint(latest_checkpoint(tmp_path / "ck"))
    assert torch.equal(saved["ppo"]["hidden"], runner.ppo.hidden)
    assert saved["obs"]["image"].dtype == torch.uint8
    resumed = Runner(env, memory_model(env, True, ppo_cfg), ppo_cfg, cfg, tmp_path / "ck")
    assert resumed.iteration == 2 and torch.equal(resumed.ppo.hidden, runner.ppo.hidden)
    assert resumed.obs is None  # no env state: learn() resets the env, and with it the hidden
    resumed.learn()
    assert (resumed.ppo.hidden == 0).all()
