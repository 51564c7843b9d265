"""The tabletop env on freshly built mini inputs (objects, pre-grasps, the tabletop scene, the
motion library, a small PULSE-X): contract, determinism, contact sensing, the agent's view,
and the train_oracle stage (smoke, resume after a real kill)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import kill_after_checkpoint, start_stage
from test_objects import stage  # noqa: F401  (the shared extract_pregrasps run, built once)

from pdc.config import from_dict
from pdc.envs.latent import IMITATION_GOAL_DIM, PROPRIO_DIM
from pdc.envs.tabletop import TabletopConfig
from pdc.models.pulse import Pulse, PulseConfig, save_pulse
from pdc.scenes.config import SynthKitchensConfig
from pdc.scenes.config import TabletopConfig as TableScene
from pdc.scenes.tabletop import build_tabletop
from pdc.train.oracle import TabletopPaths, make_tabletop_env


@pytest.fixture(scope="module")
def inputs(stage, mini_library, tmp_path_factory) -> TabletopPaths:  # noqa: F811
    root = tmp_path_factory.mktemp("tabletop")
    build_tabletop(TableScene(), root / "tabletop", SynthKitchensConfig())
    pulse = Pulse(PROPRIO_DIM, IMITATION_GOAL_DIM, 153,
                  PulseConfig(encoder_hidden=(32,), decoder_hidden=(32,), prior_hidden=(32,)),
                  torch.Generator().manual_seed(0))
    save_pulse(root / "pulse_x", pulse, {"pulse": {"action_scale": 1.0}})
    return TabletopPaths(scene=root / "tabletop", objects=stage["objects"],
                         pregrasps=stage["pregrasps"] / "pregrasps.npz", motions=mini_library,
                         prior=root / "pulse_x")


def _env(inputs, n=3, seed=0, **cfg):
    return make_tabletop_env(from_dict(TabletopConfig, cfg), n, 4, 1, seed, inputs)


def test_contract_shapes_terms_and_no_nan(inputs):
    env = _env(inputs)
    obs = env.reset()
    assert obs.shape == (3, env.obs_dim) and env.obs_dim == PROPRIO_DIM + 553
    assert env.act_dim == 48
    for _ in range(5):
        obs, rew, term, trunc, info = env.step(torch.randn(3, 48))
        assert torch.isfinite(obs).all() and torch.isfinite(rew).all()
        assert set(info["reward_terms"]) == {"approach", "pregrasp", "object", "release",
                                             "look_at"}
        total = sum(info["reward_terms"].values())
        assert torch.allclose(total, rew, atol=1e-5)
        assert info["final_obs"].shape == obs.shape
    groups = env.observation_groups()
    assert groups["proprio"].shape == (3, PROPRIO_DIM)
    assert groups["privileged"].shape == (3, 553)
    env.close()


def test_reset_puts_the_object_on_the_table_and_the_humanoid_in_the_spawn_region(inputs):
    env = _env(inputs, n=4)
    env.reset()
    state = env.sim.state()
    pos, _ = env._object_pose(state)
    sc = env.scene
    assert (pos[:, 2] > sc.table_top_z).all() and (pos[:, 2] < sc.table_top_z + 0.2).all()
    assert (pos[:, :2] >= sc.placement_min - 1e-9).all()
    root = state.body_pos[:, 0, :2]
    assert (root >= sc.spawn_min - 1e-9).all() and (root <= sc.spawn_max + 1e-9).all()
    # parked objects stay where they were put, far behind
    for i in range(4):
        for o in range(len(sc.grasps.objects)):
            if o != env.obj[i]:
                assert state.qpos[i, sc.obj_qpos[o]] < -2.0
    # a second of standing still (zero latent) leaves the object resting within 2 cm
    for _ in range(30):
        env.step(torch.zeros(4, 48))
    moved = np.linalg.norm(env._object_pose(env.sim.state())[0] - pos, axis=-1)
    assert (moved[env.t == 30] < 0.02).all()
    env.close()


def test_same_seed_same_rollout(inputs):
    out = []
    for _ in range(2):
        env = _env(inputs, seed=7)
        obs = env.reset()
        z = torch.Generator().manual_seed(1)
        for _ in range(4):
            obs, rew, *_ = env.step(torch.randn(3, 48, generator=z))
        out.append((obs, rew))
        env.close()
    assert torch.equal(out[0][0], out[1][0]) and torch.equal(out[0][1], out[1][1])


def test_touch_sensor_sees_the_hand_on_the_object(inputs):
    """Put the used wrist exactly at its pre-grasp beside the object: the touch sensor of that
    hand reads contact once the fingers close on it, the other hand's does not."""
    env = _env(inputs, n=1)
    env.reset()
    state = env.sim.state()
    hand_pos, _, pre_pos, _ = env._hand_and_pregrasp(state)
    assert env._touch(state).shape == (1, 2)
    # the object dropped onto the used hand's palm: move the object to the hand instead
    used = env.scene.grasps.hand_used[env.seq[0]]
    side = int(np.flatnonzero(used)[0])
    qpos = state.qpos.copy()
    adr = env.scene.obj_qpos[env.obj[0]]
    qpos[0, adr:adr + 3] = hand_pos[0, side, 0]  # object origin at the wrist
    env.sim.reset(np.arange(1), qpos, np.zeros_like(state.qvel))
    env.sim.step()
    touch = env._touch(env.sim.state())[0]
    assert touch[side] and not touch[1 - side]
    env.close()


def test_time_out_and_schedule(inputs):
    env = _env(inputs, n=2, contact_start_s=0.2, carry_s=0.2, release_s=0.2,
               terminations={})
    env.reset()
    assert env.episode_steps == 18
    truncated = None
    for _ in range(env.episode_steps):
        _, _, term, truncated, info = env.step(torch.zeros(2, 48))
    assert truncated.all() or (term | truncated).all()
    assert "success" in info["episode_metrics"]
    env.close()


def test_joint_action_space(inputs):
    env = _env(inputs, n=2, action_space="joints")
    env.reset()
    assert env.act_dim == 153
    a = torch.from_numpy(env.mean_pose_action()).float().expand(2, -1)
    obs, *_ = env.step(a)
    assert torch.isfinite(obs).all()
    env.close()


def test_agent_view_has_the_overlays(inputs):
    env = _env(inputs, n=2)
    env.reset()
    stereo = env.render_view("stereo", 40)
    assert stereo.shape == (2, 2, 40, 40, 3) and stereo.dtype == np.uint8
    rgbd = env.render_view("rgbd", 32)
    assert rgbd.shape == (2, 32, 32, 4)
    used = env.scene.grasps.hand_used[env.seq]
    for i in range(2):  # corner squares: purple for a hand to get ready, white otherwise
        for side, (r, c) in enumerate(((0, 0), (0, -1))):
            want = [160, 32, 240] if used[i, side] else [255, 255, 255]
            assert stereo[i, 0, r, c].tolist() == want
    env.close()


def _stage_flags(inputs, root: Path, params: Path) -> dict:
    return dict(scene=inputs.scene, objects=inputs.objects, pregrasps=inputs.pregrasps,
                motions=inputs.motions, prior=inputs.prior, checkpoints=root / "ck",
                out=root / "model", metrics=root / "m.json", plots=root / "p.csv", params=params)


def _tiny_params(path: Path, iterations: int) -> Path:
    import yaml
    params = {"train_oracle": {"num_envs": 2, "num_threads": 1, "eval_rounds": 1,
                               "model": {"actor_hidden": [16], "critic_hidden": [16]},
                               "ppo": {"horizon": 4, "minibatches": 2, "epochs": 1},
                               "runner": {"iterations": iterations, "save_every": 1,
                                          "keep_checkpoints": 10, "progress": False}}}
    path.write_text(yaml.safe_dump(params))
    return path


def test_stage_writes_model_and_metrics_and_resumes_after_a_kill(inputs, tmp_path):
    params = _tiny_params(tmp_path / "params.yaml", 40)
    flags = _stage_flags(inputs, tmp_path, params)
    proc = start_stage("train_oracle.py", tmp_path, **flags)
    left = kill_after_checkpoint(proc, tmp_path / "ck", iteration=3, timeout=240)
    assert left >= 3 and not (tmp_path / "m.json").exists()
    _tiny_params(params, left + 2)
    proc = start_stage("train_oracle.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, out
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["iterations"] == left + 2  # continued, not restarted
    for key in ("success_rate", "epos_mm", "success_left", "success_right", "success_both",
                "pregrasp_distance_m", "per_object", "untrained"):
        assert key in m
    assert (tmp_path / "model" / "policy.pt").is_file()
    assert json.loads((tmp_path / "model" / "config.json").read_text())["revision"]
    from pdc.train.oracle import load_oracle
    policy, resolved = load_oracle(tmp_path / "model")
    assert resolved["act_dim"] == 48
    assert (tmp_path / "ck" / "tensorboard").is_dir()
    header = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert "reward/approach" in header and "reward/look_at" in header


def test_stage_names_a_missing_input(inputs, tmp_path):
    params = _tiny_params(tmp_path / "params.yaml", 1)
    flags = {**_stage_flags(inputs, tmp_path, params), "prior": tmp_path / "nope"}
    proc = start_stage("train_oracle.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "nope/pulse.pt: missing" in out
