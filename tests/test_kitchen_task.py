"""The kitchen task on a freshly built kitchen and the mini inputs of test_tabletop: the env
contract (the tabletop's observations and actions), scenes rotating across envs, the drawer
reward under a scripted pull, the search signal when the camera turns to the target, a tabletop
checkpoint loading unchanged, and the train_kitchen stage (smoke, resume after a real kill)."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import REPO, kill_after_checkpoint, start_stage
from test_objects import stage  # noqa: F401  (the shared extract_pregrasps run)
from test_tabletop import inputs  # noqa: F401  (the mini tabletop inputs)

from pdc.config import from_dict
from pdc.envs.kitchen import KitchenConfig
from pdc.envs.latent import PROPRIO_DIM
from pdc.rl import checkpoint as ckpt
from pdc.scenes.build import build_scene
from pdc.scenes.config import SynthKitchensConfig
from pdc.train.kitchen import (KitchenPaths, TrainKitchenConfig, make_kitchen_env, train_kitchen,
                               warm_start)
from pdc.train.oracle import OutputPaths
from pdc.train.policy_io import save_policy
from pdc.train.tabletop import TrainTabletopConfig, make_policy

SHORT = {"contact_start_s": 0.4, "carry_s": 0.3, "release_s": 0.2}


@pytest.fixture(scope="module")
def kitchens(tmp_path_factory) -> Path:
    """A synth_kitchens folder: one freshly built single-wall kitchen as a training scene and a
    copy of it as a second training scene and as the test scene."""
    root = tmp_path_factory.mktemp("kitchens")
    build_scene("kitchen_single_wall", 0, root / "wall_a", SynthKitchensConfig())
    for name in ("wall_b", "wall_test"):
        shutil.copytree(root / "wall_a", root / name)
    index = [{"id": "wall_a", "split": "train"}, {"id": "wall_b", "split": "train"},
             {"id": "wall_test", "split": "test"}]
    (root / "index.json").write_text(json.dumps({"scenes": index}))
    return root


def _tabletop_folder(root: Path, modality: str = "stereo") -> Path:
    """A (untrained) tabletop model folder as train_tabletop writes it, at a tiny size."""
    cfg = from_dict(TrainTabletopConfig, {"model": {
        "modality": modality, "image_size": 16, "cnn_channels": [8], "cnn_kernels": [3],
        "cnn_features": 8, "gru_hidden": 8, "mlp_hidden": [8], "critic_hidden": [8]}})
    policy = make_policy(cfg, PROPRIO_DIM, 48, PROPRIO_DIM + 553)
    with torch.no_grad():
        policy.proprio_norm.mean.add_(0.25)  # a non-default buffer must come through too
    resolved = {"train_tabletop": dataclasses.asdict(cfg), "obs_dim": PROPRIO_DIM,
                "act_dim": 48, "critic_obs_dim": PROPRIO_DIM + 553, "revision": "test"}
    save_policy(root / f"tabletop_{modality}", policy, resolved, "# tiny tabletop policy\n")
    return root / f"tabletop_{modality}"


@pytest.fixture(scope="module")
def paths(inputs, kitchens, tmp_path_factory) -> KitchenPaths:  # noqa: F811
    root = tmp_path_factory.mktemp("kitchen_inputs")
    return KitchenPaths(kitchens=kitchens, objects=inputs.objects, pregrasps=inputs.pregrasps,
                        motions=inputs.motions, prior=inputs.prior,
                        tabletop=_tabletop_folder(root))


def _cfg(**env) -> TrainKitchenConfig:
    return from_dict(TrainKitchenConfig, {"num_threads": 1, "env": {**SHORT, **env}})


def _env(paths, n=2, seed=0, split="train", **env):
    return make_kitchen_env(_cfg(**env), paths, split, "train", n, "stereo", 16, seed)


def test_contract_is_the_tabletops_and_deterministic(paths):
    env = _env(paths)
    obs = env.reset()
    assert env.num_envs == 4 and env.act_dim == 48 and env.obs_dim == PROPRIO_DIM
    assert obs["image"].shape == (4, 2, 16, 16, 3) and obs["image"].dtype == torch.uint8
    assert obs["proprio"].shape == (4, PROPRIO_DIM)
    assert env.get_critic_obs().shape == (4, PROPRIO_DIM + 553)
    gen = torch.Generator().manual_seed(0)
    actions = [torch.randn(4, 48, generator=gen) for _ in range(30)]
    ended = 0
    for a in actions:
        obs, reward, term, trunc, info = env.step(a)
        assert torch.isfinite(reward).all() and torch.isfinite(obs["proprio"]).all()
        assert set(info["reward_terms"]) == {"approach", "pregrasp", "object", "drawer",
                                             "release", "look_at"}
        ended += len(info["episode_metrics"].get("search", []))
    assert ended > 0  # 0.9 s segments: every env finished at least one
    again = _env(paths)
    again.reset()
    for a in actions:
        obs2, *_ = again.step(a)
    torch.testing.assert_close(obs2["proprio"], obs["proprio"])
    assert torch.equal(obs2["image"], obs["image"])
    # half the envs of each scene have a drawer task, the others an object and distractors
    for sub in env.envs:
        k = sub.env
        assert k.drawer_env.tolist() == [False, True]
        assert k.placed[0].sum() == min(6, len(k.scene.grasps.objects))
    # with one env per kitchen, the kitchens alternate (half the batch still opens drawers)
    one = _env(paths, n=1)
    assert [e.env.drawer_env.tolist() for e in one.envs] == [[False], [True]]
    one.close()
    env.close()
    again.close()


def test_each_segment_gives_a_new_target_and_the_last_one_ends_the_episode(paths):
    env = _env(paths, n=2, segments=2, terminations={})
    env.reset()
    k = env.envs[0].env
    steps = k.segment_steps
    assert k.episode_steps == 2 * steps
    first = (k.obj_start.copy(), k.goal_start.copy())
    records = 0
    for step in range(1, 2 * steps + 1):
        _, _, term, trunc, info = env.step(torch.zeros(4, 48))
        assert not term.any()
        records += len(info["episode_metrics"]["search"])
        if step == steps:  # the first segment ends: a record each, no episode end, new task
            assert records == 4 and not trunc.any()
            assert (k.segment == 1).all() and (k.t == 0).all()
            assert not np.allclose(k.goal_start, first[1])
    assert trunc.all() and records == 8  # the second segment ends the episode
    assert (k.segment == 0).all()  # and the auto-reset started new ones
    env.close()


def test_scenes_rotate_across_envs_and_checkpoint(paths):
    env = _env(paths, n=2)
    env.reset()
    assert [e.env.scene_name for e in env.envs] == ["wall_a", "wall_b"]
    # each row stands at a spawn point of its own scene, and gets its own actions
    for e in env.envs:
        root = e.sim.state().body_pos[:, 0, :2]
        spawns = e.env.scene.spawns_w[:, :2]
        assert np.linalg.norm(root[:, None] - spawns[None], axis=-1).min(axis=1).max() < 0.05
    actions = torch.zeros(4, 48)
    actions[2:] = 1.0
    env.step(actions)
    assert not np.allclose(env.envs[0].env.targets, env.envs[1].env.targets)
    state = env.state_dict()
    obs = [env.step(actions)[0]["proprio"] for _ in range(3)][-1]
    fresh = _env(paths, n=2, seed=5)
    fresh.reset()
    fresh.load_state_dict(state)
    obs2 = [fresh.step(actions)[0]["proprio"] for _ in range(3)][-1]
    torch.testing.assert_close(obs2, obs)
    assert ckpt.generator_state(fresh.envs[1].rng) == ckpt.generator_state(env.envs[1].rng)
    env.close()
    fresh.close()


def test_standing_idle_earns_a_positive_reward_per_step(paths):
    """The pipeline's kitchen task (params.yaml ``train_kitchen.env``: rewards, terminations,
    schedule; object and drawer tasks), the humanoid holding its standing pose (joint
    actions: the library's mean standing pose): every idle episode pays a positive reward per
    step, as in the tabletop (test_tabletop), so that surviving is never worth less than
    being terminated. Measured (two mini kitchens, 8 envs each): 0.049 per step, the lowest
    episode 0.011, none of 16 negative (look_at 0.038, approach 0.011 per step); with the
    tabletop's look_at and approach it was 0.016, the lowest -0.088, 7 of 16 negative (issue
    22: facing away from the target and hands drifting as the humanoid falls)."""
    import yaml
    from test_tabletop import idle_figures, idle_first_episodes
    section = yaml.safe_load((REPO / "params.yaml").read_text())["train_kitchen"]["env"]
    cfg = from_dict(TrainKitchenConfig, {"num_threads": 1,
                                         "env": {**section, "action_space": "joints"}})
    env = make_kitchen_env(cfg, paths, "train", "train", 8, "stereo", 16, 0)
    runs = []
    for sub in env.envs:  # each kitchen's state env (the reward needs no image)
        k = sub.env
        hold = torch.from_numpy(k.mean_pose_action()).float().expand(k.num_envs, -1)
        runs.append(idle_first_episodes(k, hold))
    env.close()
    idle = idle_figures(runs)
    assert idle["per_step"] > 0.0 and idle["lowest_episode"] > 0.0, idle


def _ctx(cos: np.ndarray) -> dict:
    """A look_at context: the eye at the origin, the target on +x, the gaze at angle
    ``arccos(cos)`` from it."""
    n = len(cos)
    gaze = np.stack([cos, np.sqrt(1.0 - cos ** 2), np.zeros(n)], axis=1)
    target = np.tile([2.0, 0.0, 0.0], (n, 1))
    return {"before": np.ones(n, bool), "obj_pos": target, "target_pos": target,
            "eye": np.zeros((n, 3)), "gaze": gaze}


def test_kitchen_look_at_is_the_tabletops_mapped_onto_zero_to_one():
    from pdc.envs import kitchen_terms as kt
    from pdc.envs import tabletop_terms as tt
    cos = np.array([1.0, 0.0, -1.0, 0.5])
    ctx = _ctx(cos)
    np.testing.assert_allclose(tt.look_at(ctx), [1.0, 0.0, 1.0 - np.sqrt(2.0), 1.0 - np.sqrt(0.5)],
                               atol=1e-7)
    np.testing.assert_allclose(kt.look_at(ctx), [1.0, 1.0 - np.sqrt(0.5), 0.0, 0.5], atol=1e-7)
    # rising all the way round: turning toward a target behind still pays
    sweep = kt.look_at(_ctx(np.linspace(-1.0, 1.0, 41)))
    assert (np.diff(sweep) > 0).all() and sweep.min() >= 0.0


def test_kitchen_approach_pays_only_progress_beyond_the_best_distance():
    from pdc.envs import kitchen_terms as kt
    # one env, the right hand used: 1.0 m -> 0.9 (pays 0.1) -> 1.2 (drifts: 0) -> 0.95 (back,
    # not past its best: 0) -> 0.8 (0.1 past its best) -> 0.15 (inside the radius: 0)
    dist, best, paid = [0.9, 1.2, 0.95, 0.8, 0.15], 1.0, []
    for d in dist:
        ctx = {"before": np.array([True]), "hand_used": np.array([[False, True]]),
               "hand_dist": np.array([[5.0, d]]), "hand_dist_best": np.array([[5.0, best]])}
        paid.append(float(kt.approach(ctx, radius=0.2)[0]))
        best = min(best, d)
    np.testing.assert_allclose(paid, [0.1, 0.0, 0.0, 0.1, 0.0], atol=1e-12)
    ctx["before"] = np.array([False])  # after contact start: nothing
    assert kt.approach(ctx)[0] == 0.0


def _drawer_env(paths, sleep=False):
    env = _env(paths, n=2, terminations={}, sleep=sleep).envs[0]
    env.reset()
    return env, env.env, 1  # env 1 of a scene has the drawer task


@pytest.mark.parametrize("sleep", [False, True])
def test_drawer_reward_rises_when_a_scripted_pull_opens_it(paths, sleep):
    """With ``env.sleep`` too: each pull is a reset that moves the drawer, which wakes it
    (were it asleep) where it was put."""
    visual, k, i = _drawer_env(paths, sleep)
    assert k.is_drawer[i] and k.sim.sleep == sleep
    d, j = k.scene.drawers, k.drawer[i]
    k.t[:] = k.contact_start  # told to grasp: the drawer term is on
    rewards, opened = [], []
    for q in np.linspace(0.0, 1.2, 7) * d.open_range[j]:
        s = k.sim.state()
        qpos, qvel = s.qpos.copy(), np.zeros_like(s.qvel)
        qpos[i, d.qpos_adr[j]] = q  # the scripted pull: the drawer slides out by q
        k.sim.reset(np.arange(k.num_envs), qpos, qvel)
        k.t[:] = k.contact_start
        _, _, _, _, info = visual.step(torch.zeros(2, 48))
        rewards.append(float(info["reward_terms"]["drawer"][i]))
        opened.append(float(k.drawer_open(k.sim.state())[i]))
    assert rewards[0] == pytest.approx(0.0, abs=0.02)
    assert all(b > a for a, b in zip(rewards[:4], rewards[1:5]))  # rises while it opens
    assert max(rewards) <= 1.0 and rewards[-1] == pytest.approx(1.0)  # clipped at fully open
    np.testing.assert_allclose(rewards[:5], np.clip(opened[:5], 0, 1), atol=0.02)
    assert float(info["reward_terms"]["drawer"][1 - i]) == 0.0  # the object task has none
    visual.close()


def _face(k, i: int, distance: float, turn: float = 0.0) -> None:
    """Stand env ``i``'s humanoid ``distance`` m from its target on the line toward the
    nearest spawn point (open floor), facing the target (``turn``: rad more)."""
    s = k.sim.state()
    pos, _ = k._object_pose(s)
    floor = k.scene.spawns_w[:, :2]
    near = floor[np.argmin(np.linalg.norm(floor - pos[i, :2], axis=1))]
    away = (near - pos[i, :2]) / np.linalg.norm(near - pos[i, :2])
    xy = pos[i, :2] + distance * away
    yaw = np.arctan2(-away[1], -away[0]) + turn
    qpos, qvel = s.qpos.copy(), np.zeros_like(s.qvel)
    row, _ = k._humanoid_start(np.array([0]), xy[None], np.array([yaw]))
    qpos[i, k.hq] = row[0, k.hq]
    k.sim.reset(np.arange(k.num_envs), qpos, qvel)


@pytest.mark.parametrize("task,color", [("object", (0, 255, 0)), ("drawer", (255, 0, 0))])
def test_search_signal_turns_on_when_the_camera_turns_to_the_target(paths, task, color):
    from pdc.envs.kitchen_view import render_kitchen_view
    visual, k, i = _drawer_env(paths)
    i = i if task == "drawer" else 1 - i
    if task == "drawer":  # the highest handle, in the head camera's view from 1.4 m
        k.drawer[i] = int(np.argmax(k.scene.drawers.handle_w0[:, 2]))
    distance = 1.4 if task == "drawer" else 1.1
    _face(k, i, distance, turn=np.pi)
    _, away = render_kitchen_view(k, "stereo", 128)
    _face(k, i, distance)
    images, toward = render_kitchen_view(k, "stereo", 128)
    assert away[i] == 0 and toward[i] >= k.search_pixels(128 * 128)
    # the target's pixels are blended with its colour: green object, red handle
    from pdc.vision.overlays import blend_mask, target_mask
    raw = k._pool.render(k.sim.state().qpos[i:i + 1], mocap_pos=k.goal[i:i + 1, None])
    mask = target_mask(raw["seg"][:, 0], [k.target_geoms([i])[0]])[0]
    expected = blend_mask(raw["rgb"][0, 0], mask, color)
    assert mask.sum() == toward[i]
    np.testing.assert_array_equal(images[i, 0][mask], expected[mask])
    assert (images[i, 0][mask] != raw["rgb"][0, 0][mask]).any()
    k.tracker.start(np.array([i]), np.zeros(1), k.is_drawer[i:i + 1])
    k.render_view("stereo", 128)  # the env's own render (the agent's view) counts it
    assert k.tracker.seen[i]
    visual.close()


def test_tabletop_checkpoint_loads_into_the_kitchen_policy_unchanged(paths):
    cfg = _cfg()
    policy, resolved = warm_start(paths.tabletop, cfg)
    saved = torch.load(paths.tabletop / "policy.pt", weights_only=True)
    for name, value in policy.state_dict().items():
        torch.testing.assert_close(value, saved[name], rtol=0, atol=0)
    env = _env(paths, n=1)
    obs = env.reset()
    mean, hidden = policy.step(obs, policy.initial_hidden(env.num_envs))
    assert mean.shape == (2, 48) and torch.isfinite(mean).all()
    with pytest.raises(ValueError, match="warm_start is 'rgb'"):
        warm_start(paths.tabletop, from_dict(TrainKitchenConfig, {"warm_start": "rgb"}))
    env.close()


def _tiny_params(path: Path, iterations: int) -> Path:
    import yaml
    params = {"train_kitchen": {
        "envs_per_scene": 1, "num_threads": 1, "eval_envs_per_scene": 1, "log_frames": 1,
        "env": SHORT, "ppo": {"horizon": 4, "seq_len": 2, "minibatches": 1, "epochs": 1},
        "runner": {"iterations": iterations, "save_every": 1, "keep_checkpoints": 10,
                   "progress": False}}}
    path.write_text(yaml.safe_dump(params))
    return path


def check_kitchen_summary(s: dict, scenes: set[str], objects: set[str]) -> None:
    """One split's summary (``pdc.eval.kitchen.summarize_kitchen``, as JSON: NaN is null):
    one episode in each kitchen of ``scenes`` (one env per kitchen: the kitchens alternate
    object and drawer tasks), objects of ``objects`` only, rates in [0, 1] with Succ_traj <=
    Succ_grasp (a transport needs a pick-up), drawer figures only where drawers were tasks."""
    assert "skipped" not in s, s
    per_scene = s["per_scene"]
    assert set(per_scene) == scenes and all(r["episodes"] == 1 for r in per_scene.values())
    drawers = len(scenes) // 2  # wall_b's single env has the drawer task, wall_a's the object
    assert (s["episodes"], s["episodes_drawer"]) == (len(scenes), drawers)
    assert s["episodes_object"] + s["episodes_drawer"] == s["episodes"]
    assert 0.0 <= s["succ_search"] <= 1.0
    assert 0.0 <= s["succ_traj"] <= s["succ_grasp"] <= 1.0
    assert (s["e_pos_mm"] is None) == (s["succ_grasp"] == 0.0)
    for key in ("succ_drawer", "drawer_succ_search", "drawer_open"):
        assert (s[key] is None) == (drawers == 0), key
        assert s[key] is None or 0.0 <= s[key] <= 1.0 + 1e-9, key
    per = s["per_object"]
    assert per and set(per) <= objects, per
    assert sum(r["episodes"] for r in per.values()) == s["episodes_object"]
    assert sum(r["episodes"] * r["succ_traj"] for r in per.values()) == pytest.approx(
        s["episodes_object"] * s["succ_traj"])


def test_stage_warm_starts_trains_resumes_after_a_kill(paths, tmp_path):
    params = _tiny_params(tmp_path / "params.yaml", 40)
    flags = dict(kitchens=paths.kitchens, objects=paths.objects, pregrasps=paths.pregrasps,
                 motions=paths.motions, prior=paths.prior, tabletop=paths.tabletop,
                 checkpoints=tmp_path / "ck", out=tmp_path / "model", metrics=tmp_path / "m.json",
                 plots=tmp_path / "p.csv", params=params)
    proc = start_stage("train_kitchen.py", tmp_path, **flags)
    left = kill_after_checkpoint(proc, tmp_path / "ck", iteration=2, timeout=300)
    assert left >= 2 and not (tmp_path / "m.json").exists()
    _tiny_params(params, left + 1)
    proc = start_stage("train_kitchen.py", tmp_path, **flags)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    m = json.loads((tmp_path / "m_details.json").read_text())  # every figure
    assert m["iterations"] == left + 1 and m["samples"] == (left + 1) * 4 * 2
    assert not (tmp_path / "m.json").exists()  # one row file per scenes x objects split
    for split in ("train_train", "train_test", "test_train", "test_test"):
        row = json.loads((tmp_path / f"m_{split}.json").read_text())
        assert set(row) == {"search", "grasp", "traj", "e_pos", "drawer", "samples"}, split
        assert row["samples"] == m["samples"], split
    # every split is evaluated (the mini objects have test pre-grasps, the index a test
    # kitchen): eval_envs_per_scene 1 x 1 round per scene, so 2 in the train kitchens, 1 in
    # the test one (one env per kitchen: its first row, an object task)
    from pdc.envs.tabletop_scene import GraspSet
    names = {s: set(GraspSet.load(paths.pregrasps, paths.objects, s).objects)
             for s in ("train", "test")}
    assert names["train"] and names["test"] and not names["train"] & names["test"]
    kitchens = {"train": {"wall_a", "wall_b"}, "test": {"wall_test"}}
    for scenes in ("train", "test"):
        for objects in ("train", "test"):
            check_kitchen_summary(m[f"{scenes}_scenes"][f"{objects}_objects"],
                                  kitchens[scenes], names[objects])
    check_kitchen_summary(m["warm_start"]["train_scenes"]["train_objects"],
                          kitchens["train"], names["train"])
    from pdc.train.kitchen import load_kitchen_policy
    policy, resolved = load_kitchen_policy(tmp_path / "model")
    assert resolved["scenes"] == ["wall_a", "wall_b"] and policy.is_recurrent
    header = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert "reward/drawer" in header and "episode/search" in header


def test_a_warm_start_in_another_action_space_is_refused_by_name(paths, tmp_path):
    """The tiny tabletop policy acts in the raw latent (48); a kitchen in the residual basis (8
    actions) cannot continue it: the stage says which folder and which params, and writes
    nothing."""
    cfg = from_dict(TrainKitchenConfig, {"num_threads": 1, "envs_per_scene": 1,
                                         "env": {**SHORT, "latent_basis": 8}})
    out = OutputPaths(checkpoints=tmp_path / "ck", model_dir=tmp_path / "model",
                      metrics=tmp_path / "m.json", plots=tmp_path / "p.csv")
    with pytest.raises(ValueError, match=r"tabletop_stereo: the tabletop policy reads \d+ / "
                                         r"acts 48, the kitchen gives \d+ / 8 .*latent_basis"):
        train_kitchen(cfg, paths, out)
    assert not any(tmp_path.iterdir())


def test_a_scene_that_is_not_a_kitchen_is_refused_by_name(paths, inputs):  # noqa: F811
    from pdc.envs.kitchen_scene import build_kitchen_scene
    with pytest.raises(ValueError, match=r"tabletop/scene.json: not a kitchen scene"):
        build_kitchen_scene(inputs.scene, paths.objects, paths.pregrasps)
    with pytest.raises(FileNotFoundError, match="index.json: missing"):
        make_kitchen_env(_cfg(), dataclasses.replace(paths, kitchens=paths.objects), "train",
                         "train", 1, "stereo", 16, 0)
