"""Runner smoke tests on a real (tiny) MuJoCo task: a 1-D slider that must stop at x = 0.

The env is built here with mujoco.MjSpec and batched by looping MjData; it follows the
pdc.rl.vecenv contract (auto-reset, final_obs, named reward terms, time-outs apart)."""

from __future__ import annotations

import csv
import math

import mujoco
import numpy as np
import pytest
import torch

from pdc.models import MLPActorCritic
from pdc.rl import MLPConfig, PPOConfig, Runner, RunnerConfig, VecEnv
from pdc.rl.checkpoint import list_checkpoints, load_checkpoint

FRAME_SKIP = 5  # 5 x 0.02 s = 0.1 s per control step
STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def slider_model() -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.02
    spec.option.gravity = [0, 0, 0]
    body = spec.worldbody.add_body(name="mass")
    body.add_joint(name="x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], damping=1.0)
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=1.0)
    spec.add_actuator(name="force", target="x", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gear=[5, 0, 0, 0, 0, 0], ctrlrange=[-1, 1])
    return spec.compile()


class SliderEnv:
    """obs [x, v]; reward terms position = exp(-(x / 0.3)^2), effort = -0.05 a^2;
    terminated where |x| > 1.5, truncated after ``episode_steps``; x0 ~ U(-1, 1)."""

    obs_dim, act_dim = 2, 1

    def __init__(self, num_envs: int = 16, seed: int = 0, episode_steps: int = 20):
        self.num_envs, self.episode_steps = num_envs, episode_steps
        self.model = slider_model()
        self.data = [mujoco.MjData(self.model) for _ in range(num_envs)]
        self.rng = torch.Generator().manual_seed(seed)
        self.t = torch.zeros(num_envs, dtype=torch.long)

    def _reset_rows(self, rows: torch.Tensor) -> None:
        x0 = torch.rand(len(rows), generator=self.rng, dtype=torch.float64) * 2 - 1
        for i, x in zip(rows.tolist(), x0.tolist()):
            mujoco.mj_resetData(self.model, self.data[i])
            self.data[i].qpos[0] = x
            mujoco.mj_forward(self.model, self.data[i])
        self.t[rows] = 0

    def _obs(self) -> torch.Tensor:
        return torch.tensor([[d.qpos[0], d.qvel[0]] for d in self.data], dtype=torch.float32)

    def reset(self) -> torch.Tensor:
        self._reset_rows(torch.arange(self.num_envs))
        return self._obs()

    def step(self, actions: torch.Tensor):
        a = actions[:, 0].clamp(-1, 1)
        for d, u in zip(self.data, a.tolist()):
            d.ctrl[0] = u
            mujoco.mj_step(self.model, d, nstep=FRAME_SKIP)
        self.t += 1
        obs = self._obs()
        terms = {"position": torch.exp(-(obs[:, 0] / 0.3) ** 2), "effort": -0.05 * a ** 2}
        reward = terms["position"] + terms["effort"]
        terminated = obs[:, 0].abs() > 1.5
        truncated = (self.t >= self.episode_steps) & ~terminated
        info = {"final_obs": obs.clone(), "reward_terms": terms,
                "metrics": {"abs_x": float(obs[:, 0].abs().mean())}}
        done = (terminated | truncated).nonzero().squeeze(-1)
        if len(done):
            self._reset_rows(done)
            obs = self._obs()
        return obs, reward, terminated, truncated, info


class SliderEnvWithState(SliderEnv):
    """Adds the optional full-state hooks: resumes continue mid-episode bit-identically."""

    def state_dict(self) -> dict:
        size = mujoco.mj_stateSize(self.model, STATE)
        sim = np.zeros((self.num_envs, size))
        for i, d in enumerate(self.data):
            mujoco.mj_getState(self.model, d, sim[i], STATE)
        return {"sim": torch.from_numpy(sim), "t": self.t.clone(), "rng": self.rng.get_state()}

    def load_state_dict(self, state: dict) -> None:
        for i, d in enumerate(self.data):
            mujoco.mj_setState(self.model, d, state["sim"][i].numpy(), STATE)
            mujoco.mj_forward(self.model, d)
        self.t = state["t"].clone()
        self.rng.set_state(state["rng"])


PPO_CFG = PPOConfig(horizon=32, gamma=0.95, lam=0.95, lr=1e-3, epochs=5, minibatches=4,
                    action_sigma=0.3)
MLP_CFG = MLPConfig(actor_hidden=(32, 32), critic_hidden=(32, 32), activation="tanh")


def make(env_cls, iterations, tmp, name, seed=0, ppo_cfg=PPO_CFG, save_every=1):
    env = env_cls(num_envs=16, seed=seed)
    model = MLPActorCritic.from_configs(env.obs_dim, env.act_dim, MLP_CFG, ppo_cfg,
                                        generator=torch.Generator().manual_seed(seed))
    cfg = RunnerConfig(iterations=iterations, save_every=save_every, keep_checkpoints=2,
                       seed=seed, progress=False)
    return Runner(env, model, ppo_cfg, cfg, tmp / name / "ckpt", log_dir=tmp / name / "tb",
                  history_path=tmp / name / "history.csv", config={"model": MLP_CFG.__dict__})


def read_history(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_slider_env_follows_contract():
    env = SliderEnv(num_envs=3)
    assert isinstance(env, VecEnv)
    obs = env.reset()
    assert obs.shape == (3, 2) and obs.dtype == torch.float32
    for _ in range(20):
        obs, r, term, trunc, info = env.step(torch.zeros(3, 1))
    assert trunc.all() and not term.any() and r.shape == (3,)
    assert torch.allclose(sum(info["reward_terms"].values()), r)
    assert (env.t == 0).all() and not torch.equal(obs, info["final_obs"])


def test_return_improves_on_slider(tmp_path):
    runner = make(SliderEnv, 25, tmp_path, "learn", save_every=100)
    runner.learn()
    rows = read_history(tmp_path / "learn" / "history.csv")
    returns = [float(r["episode/return"]) for r in rows]
    first, last = returns[0], np.mean(returns[-3:])
    assert last > first + 3.0, returns
    assert {"reward/position", "reward/effort", "metrics/abs_x", "loss/value",
            "perf/steps_per_s"} <= set(rows[0])
    assert int(rows[-1]["samples"]) == 25 * 32 * 16
    assert list((tmp_path / "learn" / "tb").glob("events.out.tfevents.*"))
    assert [i for i, _ in list_checkpoints(tmp_path / "learn" / "ckpt")] == [25]


def test_resume_is_bit_identical_to_uninterrupted(tmp_path):
    straight = make(SliderEnvWithState, 5, tmp_path, "straight")
    straight.learn()

    first = make(SliderEnvWithState, 3, tmp_path, "resumed")
    first.learn()
    assert [i for i, _ in list_checkpoints(tmp_path / "resumed" / "ckpt")] == [2, 3]
    second = make(SliderEnvWithState, 5, tmp_path, "resumed")
    assert second.iteration == 3 and second.samples == 3 * 32 * 16
    assert second.resumed_from.name == "ckpt_000003.pt"
    second.learn()
    assert second.iteration == 5

    for a, b in zip(straight.ppo.model.state_dict().values(),
                    second.ppo.model.state_dict().values()):
        assert torch.equal(a, b)
    s_opt, r_opt = straight.ppo.optimizer.state_dict(), second.ppo.optimizer.state_dict()
    for k in s_opt["state"]:
        for name in ("exp_avg", "exp_avg_sq", "step"):
            assert torch.equal(s_opt["state"][k][name], r_opt["state"][k][name])
    final = load_checkpoint(tmp_path / "resumed" / "ckpt" / "ckpt_000005.pt")
    assert final["iteration"] == 5 and final["config"]["ppo"]["lr"] == PPO_CFG.lr

    h_straight = read_history(tmp_path / "straight" / "history.csv")
    h_resumed = read_history(tmp_path / "resumed" / "history.csv")
    assert [r["iteration"] for r in h_resumed] == ["1", "2", "3", "4", "5"]
    keep = [k for k in h_straight[0] if not k.startswith("perf/")]
    assert [[r[k] for k in keep] for r in h_straight] == [[r[k] for k in keep] for r in h_resumed]


def test_resume_without_env_state_continues(tmp_path):
    make(SliderEnv, 2, tmp_path, "plain").learn()
    again = make(SliderEnv, 3, tmp_path, "plain")
    assert again.iteration == 2 and again.obs is None  # env is reset on learn()
    row = again.learn()
    assert row["iteration"] == 3 and math.isfinite(row["loss/value"])
    assert make(SliderEnv, 3, tmp_path, "plain").learn()["iteration"] == 3  # nothing left


def test_annealed_sigma_goes_linearly_and_is_logged(tmp_path):
    import dataclasses
    cfg = dataclasses.replace(PPO_CFG, action_sigma=0.3, action_sigma_final=0.1)
    runner = make(SliderEnv, 4, tmp_path, "anneal", ppo_cfg=cfg, save_every=100)
    runner.learn()
    rows = read_history(tmp_path / "anneal" / "history.csv")
    sigmas = [float(r["policy/action_sigma"]) for r in rows]
    assert np.allclose(sigmas, [0.3, 0.25, 0.2, 0.15]), sigmas
    assert torch.allclose(runner.ppo.model.action_std, torch.tensor([0.15]))
    # a resumed run recomputes the std from the iteration, whatever the checkpoint held
    again = make(SliderEnv, 8, tmp_path, "anneal", ppo_cfg=cfg, save_every=100)
    assert again.iteration == 4
    assert again.ppo.set_sigma_progress(again.iteration / 8) == pytest.approx(0.2)
    # a fixed std logs no column and never moves
    fixed = make(SliderEnv, 2, tmp_path, "fixed", save_every=100)
    fixed.learn()
    assert "policy/action_sigma" not in read_history(tmp_path / "fixed" / "history.csv")[0]
    assert torch.allclose(fixed.ppo.model.action_std, torch.tensor([PPO_CFG.action_sigma]))


class SliderEnvWithProgress(SliderEnv):
    """Records the progress the runner hands an env's curriculum (``set_progress``)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.progress: list[float] = []

    def set_progress(self, progress):
        self.progress.append(progress)


def test_runner_tells_the_env_its_progress_each_iteration(tmp_path):
    """An env with ``set_progress`` (the tabletop's start curriculum) hears iteration /
    iterations before its first reset and before each iteration's rollout."""
    runner = make(SliderEnvWithProgress, 4, tmp_path, "progress", save_every=100)
    runner.learn()
    assert runner.env.progress == [0.0, 0.0, 0.25, 0.5, 0.75]
