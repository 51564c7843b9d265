"""The tabletop env on freshly built mini inputs (objects, pre-grasps, the tabletop scene, the
motion library, a small PULSE-X): contract, determinism, contact sensing, the agent's view,
and the train_oracle stage (smoke, resume after a real kill)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import REPO, kill_after_checkpoint, start_stage
from test_objects import stage  # noqa: F401  (the shared extract_pregrasps run, built once)

from pdc.config import from_dict
from pdc.data import rotations as rot
from pdc.envs.latent import IMITATION_GOAL_DIM, PROPRIO_DIM
from pdc.envs.tabletop import HEAD, TabletopConfig
from pdc.envs import residual_basis
from pdc.envs import tabletop_terms as tt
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
    # a residual basis as distill_prior writes one (params.yaml's oracle acts in it)
    deltas = np.random.default_rng(0).normal(size=(200, pulse.latent_dim)) * np.geomspace(
        3.0, 0.1, pulse.latent_dim)
    residual_basis.save(root / "pulse_x", deltas, clips=1)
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


def test_observe_pregrasp_adds_each_used_wrists_offset_to_its_pregrasp(inputs):
    """``observe_pregrasp`` (docs/tabletop.md): 18 privileged dims after the 553, per hand the
    pre-grasp wrist's position less the wrist's in the heading frame and the pre-grasp wrist's
    orientation in the wrist's frame; zeros for the unused hand; the same on the device path."""
    plain, seen = _env(inputs, n=4, seed=3), _env(inputs, n=4, seed=3, observe_pregrasp=True)
    resident = _env(inputs, n=4, seed=3, observe_pregrasp=True, device_resident=True)
    assert seen.obs_dim == plain.obs_dim + 18 == PROPRIO_DIM + 571
    gen = torch.Generator().manual_seed(0)
    for step in range(3):
        if step:
            a = 2.0 * torch.randn(4, seen.act_dim, generator=gen)
            for env in (plain, seen, resident):
                env.step(a)
        priv = seen.observation_groups()["privileged"].numpy()
        torch.testing.assert_close(resident.observation_groups()["privileged"].cpu(),
                                   torch.from_numpy(priv), rtol=0, atol=1e-6)
        np.testing.assert_allclose(priv[:, :553],
                                   plain.observation_groups()["privileged"].numpy(), atol=1e-6)
        hand_pos, hand_quat, pre_pos, pre_quat = seen._hand_and_pregrasp(seen.sim.state())
        blocks = priv[:, 553:].reshape(4, 2, 9)
        used = seen.hand_used()
        assert used.any(1).all() and (~used).any()
        assert (blocks[~used] == 0).all()
        gap = pre_pos[:, :, 0] - hand_pos[:, :, 0]
        np.testing.assert_allclose(np.linalg.norm(blocks[..., :3], axis=-1)[used],
                                   np.linalg.norm(gap, axis=-1)[used], atol=1e-5)
        np.testing.assert_allclose(blocks[..., 2][used], gap[..., 2][used], atol=1e-5)
        a, b = blocks[..., 3:6][used], blocks[..., 6:9][used]  # the turn's first two columns
        turn = np.stack([a, b, np.cross(a, b)], axis=-1)
        np.testing.assert_allclose(rot.quat_to_matrix(hand_quat[:, :, 0][used]) @ turn,
                                   rot.quat_to_matrix(pre_quat[:, :, 0][used]), atol=1e-5)
    for env in (plain, seen, resident):
        env.close()


def test_action_repeat_holds_each_action_and_sums_its_steps(inputs):
    """``action_repeat`` k (docs/tabletop.md): one decision is k control steps of the same
    action, as k steps of a k = 1 env; rewards and terms sum up to an episode's end, the
    metrics average, and once an episode ended inside a decision its new one gets the zero
    action; ``final_obs`` and the ended episodes' results are the ending step's."""
    k = 4  # no contact ends every episode at step 75, the third step of the 19th decision
    one, held = _env(inputs, n=3, seed=4), _env(inputs, n=3, seed=4, action_repeat=k)
    one.reset(), held.reset()
    gen = torch.Generator().manual_seed(0)
    ends = 0
    for _ in range(20):
        a = 2.0 * torch.randn(3, held.act_dim, generator=gen)
        obs, rew, term, trunc, info = held.step(a)
        ended, total, final = torch.zeros(3, dtype=torch.bool), torch.zeros(3), None
        terms, results = {}, []
        for _ in range(k):
            o, r, te, tr, i1 = one.step(torch.where(ended.unsqueeze(-1), 0.0, a))
            total += r * ~ended
            for name, v in i1["reward_terms"].items():
                terms[name] = terms.get(name, 0.0) + v * ~ended
            now = (te | tr) & ~ended
            final = i1["final_obs"] if final is None else torch.where(
                (~ended).unsqueeze(-1), i1["final_obs"], final)
            results.append(i1["episode_metrics"]["pregrasp_distance_m"])
            ended |= now
        torch.testing.assert_close(obs, o, rtol=0, atol=0)
        torch.testing.assert_close(rew, total, rtol=0, atol=1e-6)
        torch.testing.assert_close(info["final_obs"], final, rtol=0, atol=0)
        assert torch.equal(term | trunc, ended)
        for name, v in terms.items():
            torch.testing.assert_close(info["reward_terms"][name], v, rtol=0, atol=1e-6)
        torch.testing.assert_close(sum(info["reward_terms"].values()), rew, rtol=0, atol=1e-5)
        torch.testing.assert_close(info["episode_metrics"]["pregrasp_distance_m"],
                                   torch.cat(results), rtol=0, atol=0, equal_nan=True)
        ends += int(ended.sum())
    assert ends == 3 and (held.t == 80 - 75).all()  # each ended once, one step into the next
    with pytest.raises(ValueError, match="action_repeat"):
        _env(inputs, n=1, action_repeat=0)
    for env in (one, held):
        env.close()


def test_fixed_start_repeats_the_first_start_and_keeps_it_in_checkpoints(inputs):
    """``fixed_start`` (the smallest task, docs/tabletop.md): every env and every later
    episode starts as the env's first start did; a checkpoint carries that start, so a resumed
    env does not draw a new one."""
    env = _env(inputs, n=3, seed=6, fixed_start=True)
    env.reset()
    first = env.sim.state()
    assert (first.qpos == first.qpos[:1]).all() and (env.obj == env.obj[0]).all()
    for _ in range(env.contact_start + 15):  # no contact: every episode ends and restarts
        env.step(torch.zeros(3, env.act_dim))
    assert (env.t == 0).all()
    np.testing.assert_allclose(env.sim.state().qpos, first.qpos, atol=1e-12)
    snap = env.state_dict()
    env.close()
    other = _env(inputs, n=3, seed=99, fixed_start=True)
    other.load_state_dict(snap)
    other._reset_envs(np.arange(3))  # after a resume: the checkpoint's start, not a new draw
    np.testing.assert_allclose(other.sim.state().qpos, first.qpos, atol=1e-12)
    fresh = _env(inputs, n=3, seed=99, fixed_start=True)
    fresh.reset()
    assert not np.allclose(fresh.sim.state().qpos, first.qpos)  # another seed, another start
    for e in (other, fresh):
        e.close()


def _kept_start(env, pool) -> np.ndarray:
    """[num_envs] the kept start each env's episode began from (-1: none of them)."""
    q = env.sim.state().qpos
    same = np.abs(q[:, None] - pool["qpos"][None]).max(-1) < 1e-9  # [envs, kept]
    return np.where(same.any(1), same.argmax(1), -1)


def test_start_curriculum_grows_its_pool_of_kept_starts_then_draws_fresh(inputs):
    """``start_pool`` (docs/tabletop.md): episodes share ``start_pool`` kept starts at progress
    0, more as the progress grows (geometrically to ``start_pool_last`` at
    ``start_pool_until``), fresh draws from then on; the pool is kept in checkpoints; an
    evaluation runs the full task and leaves the progress and the pool as they were."""
    from pdc.eval.tabletop import run_episodes
    cfg = dict(start_pool=2, start_pool_last=8, start_pool_until=0.5)
    env = _env(inputs, n=6, seed=6, **cfg)
    env.set_progress(0.0)
    env.reset()
    pool = env._start_pool
    assert len(pool["obj"]) == 2
    kept = _kept_start(env, pool)
    assert set(kept) == {0, 1}  # two kept starts shared by the six envs
    np.testing.assert_array_equal(env.obj, pool["obj"][kept])
    np.testing.assert_allclose(env.goal, pool["goal"][kept])
    env.set_progress(0.25)  # 2 * (8 / 2) ** 0.5 = 4 kept starts
    assert env._pool_size() == 4
    env.reset()
    assert len(env._start_pool["obj"]) == 4 and (_kept_start(env, env._start_pool) >= 0).all()
    run_episodes(env, lambda o: torch.zeros(o.shape[0], env.act_dim), rounds=1, seed=3)
    assert env.start_progress == 0.25 and len(env._start_pool["obj"]) == 4
    snap = env.state_dict()
    other = _env(inputs, n=6, seed=99, **cfg)
    other.load_state_dict(snap)
    other.set_progress(0.25)
    other._reset_envs(np.arange(6))  # after a resume: the checkpoint's pool, not new draws
    np.testing.assert_array_equal(other._start_pool["qpos"], env._start_pool["qpos"])
    assert (_kept_start(other, other._start_pool) >= 0).all()
    for progress in (0.5, None):  # the full task: fresh draws, the pool left alone
        env.set_progress(progress)
        assert env._pool_size() == 0
        env.reset()
        assert (_kept_start(env, env._start_pool) == -1).all()
        assert len(env._start_pool["obj"]) == 4
    with pytest.raises(ValueError, match="start curriculum"):
        _env(inputs, n=1, start_pool=4, start_pool_last=2)
    with pytest.raises(ValueError, match="start curriculum"):
        _env(inputs, n=1, start_pool=4, start_pool_until=0.0)
    for e in (env, other):
        e.close()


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
    # a second of standing still (zero latent) leaves the object resting within 2 cm: every
    # env still in its first episode (none reset, so ``pos`` is still its object's start)
    for _ in range(30):
        _, _, term, trunc, _ = env.step(torch.zeros(4, 48))
        assert not (term | trunc).any()
    assert (env.t == 30).all()
    moved = np.linalg.norm(env._object_pose(env.sim.state())[0] - pos, axis=-1)
    assert (moved < 0.02).all(), moved
    env.close()


def test_hand_spawn_puts_the_commanded_shoulder_in_front_of_its_pre_grasp(inputs):
    """``spawn_y: hand``: the used wrists' mean pre-grasp lies within ``spawn_hand_y`` (plus the
    yaw noise's share) of the shoulder that reaches for it, in the heading frame; the region's
    spawn leaves offsets of up to half a metre (hands reaching across the body)."""
    from pdc.envs.observations import heading_inverse, to_heading
    from pdc.humanoid import skeleton as sk
    shoulders = [sk.BODY_NAMES.index(f"{s}_Shoulder") for s in "LR"]

    def offsets(**cfg):
        env = _env(inputs, n=24, seed=3, spawn_yaw_noise=0.0, **cfg)
        env.reset()
        st = env.sim.state()
        _, _, pre, _ = env._hand_and_pregrasp(st)
        used = env.hand_used()
        q_inv = heading_inverse(st.body_quat[:, 0])
        rel = to_heading(q_inv, pre[:, :, 0] - st.body_pos[:, shoulders])[..., 1]  # [N, 2]
        n = used.sum(1)
        shoulder_mid = np.where(n == 2, (rel * used).sum(1) / 2, (rel * used).sum(1))
        root = st.body_pos[:, 0, :2] - env.scene.spawn_min  # x: still the region's
        env.close()
        return shoulder_mid, used, root

    off, used, root = offsets(spawn_y="hand", spawn_hand_y=0.05)
    one = used.sum(1) == 1
    assert one.any() and (np.abs(off[one]) < 0.05 + 0.02).all(), off[one]
    assert (root[:, 0] >= -1e-9).all()
    off_r, used_r, _ = offsets()
    assert np.abs(off_r[used_r.sum(1) == 1]).max() > 0.15
    with pytest.raises(ValueError, match="spawn_y"):
        _env(inputs, spawn_y="object")


def test_picked_needs_the_commanded_hands_and_a_lift_while_carrying(inputs):
    """The context's ``picked`` (the release term pays only after it): the used hands holding
    the object during the carry phase with it ``lift_height`` above its start; a touch alone,
    a lift outside the carry phase, or a reset leave it False."""
    env = _env(inputs, n=3)
    env.reset()
    state = env.sim.state()
    env._touch = lambda st, ids=None: np.ones((3, 2), bool)  # every hand on the object
    assert not env._context(state)["picked"].any()  # held, on the table: not picked
    qpos = state.qpos.copy()
    for i in range(3):
        a = env.scene.obj_qpos[env.obj[i]]
        qpos[i, a + 2] += 0.1  # 10 cm up
    env.sim.reset(np.arange(3), qpos, state.qvel)
    lifted = env.sim.state()
    assert not env._context(lifted)["picked"].any()  # before contact start: not yet
    env.t[:] = [env.contact_start, env.contact_start + 1, 0]  # two envs carrying
    ctx = env._context(lifted)
    assert ctx["picked"].tolist() == [True, True, False]
    env.t[:] = env.contact_end + 1  # it stays picked for the rest of the episode
    assert env._context(state)["picked"][:2].all()
    assert tt.release({**ctx, "after": np.ones(3, bool)}).tolist() == [0.0, 0.0, 0.0]  # held
    env.reset()
    assert not env.lifted.any()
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


def test_sleep_takes_resting_objects_out_and_a_touch_or_a_reset_brings_them_back(inputs):
    """``env.sleep``: the objects at rest (parked on the floor, or on the table) fall asleep and
    their contacts leave the step; a reset that moves one wakes it at its new pose, and a
    hand on the sleeping object wakes it and reads as a touch, as without sleep."""
    env = _env(inputs, n=2, sleep=True)
    assert env.sim.sleep
    env.reset()
    model = env.scene.model
    humanoid = model.body_treeid[model.body("Pelvis").id]  # actuated: never asleep
    objects = [model.body_treeid[model.body(f"{o}/object").id] for o in env.scene.grasps.objects]
    assert sorted([humanoid, *objects]) == list(range(model.ntree))
    for _ in range(10):
        env.step(torch.zeros(2, 48))
    asleep = env.sim.asleep()
    assert asleep.shape == (2, model.ntree)
    assert not asleep[:, humanoid].any() and asleep[:, objects].all()
    # moved by a reset: awake at once, at the pose it was given
    state = env.sim.state()
    hand_pos, _, _, _ = env._hand_and_pregrasp(state)
    used = env.scene.grasps.hand_used[env.seq[0]]
    side = int(np.flatnonzero(used)[0])
    qpos = state.qpos.copy()
    adr = env.scene.obj_qpos[env.obj[0]]
    qpos[0, adr:adr + 3] = hand_pos[0, side, 0]  # the object onto the used hand (as below)
    env.sim.reset(np.arange(1), qpos[:1], np.zeros_like(state.qvel[:1]))
    assert not env.sim.asleep()[0].any() and env.sim.asleep()[1, objects].all()
    pos, _ = env._object_pose(env.sim.state())
    np.testing.assert_allclose(pos[0], hand_pos[0, side, 0], atol=1e-9)
    env.sim.step()
    touch = env._touch(env.sim.state())[0]
    assert touch[side] and not touch[1 - side]
    env.close()


def test_sleep_leaves_the_humanoid_and_the_task_as_without(inputs):
    """The same seed and actions with and without sleep: after a second the humanoid's bodies
    are the same bit for bit, and the rewards within 1e-4 (no object is touched; a sleeping
    object stops creeping on its support, at about 1e-5 of reward)."""
    out = []
    for sleep in (False, True):
        env = _env(inputs, seed=3, sleep=sleep)
        env.reset()
        z = torch.Generator().manual_seed(2)
        rewards = []
        for _ in range(30):
            _, rew, *_ = env.step(0.3 * torch.randn(3, 48, generator=z))
            rewards.append(rew)
        out.append((env.sim.state().body_pos, torch.stack(rewards)))
        env.close()
    np.testing.assert_array_equal(out[1][0], out[0][0])  # islands apart: bit for bit
    torch.testing.assert_close(out[1][1], out[0][1], atol=1e-4, rtol=0)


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
    assert (env.contact_start, env.contact_end) == (6, 12)  # 0.2 s at 30 Hz, then 0.2 s more
    for step in range(1, env.episode_steps + 1):
        _, _, term, trunc, info = env.step(torch.zeros(2, 48))
        assert not term.any(), step  # no termination configured: nothing ends it early
        assert trunc.all() == (step == env.episode_steps) and trunc.any() == trunc.all(), step
        ended = info["episode_metrics"]
        assert len(ended.get("success", [])) == (2 if step == env.episode_steps else 0), step
    # standing still picks nothing up: no success, no E_pos; then a new episode has begun
    assert ended["success"].tolist() == [0.0, 0.0] and ended["picked"].tolist() == [0.0, 0.0]
    assert torch.isnan(ended["epos_mm"]).all()
    assert (env.t == 0).all()
    env.close()


def idle_first_episodes(env, action: torch.Tensor) -> dict:
    """Step ``env`` with the same ``action`` [N, act_dim] every step until each env's first
    episode has ended. Per env [N]: that episode's return, its steps, whether it was
    terminated (not timed out); and each reward term's sum over those steps."""
    env.reset()
    n = env.num_envs
    live = np.ones(n, bool)
    out = {"return": np.zeros(n), "steps": np.zeros(n, int), "terminated": np.zeros(n, bool),
           "terms": {}}
    while live.any():
        _, reward, term, trunc, info = env.step(action)
        out["return"] += np.where(live, reward.numpy(), 0.0)
        out["steps"] += live
        for k, v in info["reward_terms"].items():
            out["terms"][k] = out["terms"].get(k, 0.0) + float(v.numpy()[live].sum())
        ended = live & (term | trunc).numpy()
        out["terminated"] |= ended & term.numpy()
        live &= ~ended
    return out


def idle_figures(runs: list[dict]) -> dict:
    """The reward per step of idle episodes (``idle_first_episodes`` results): over every step
    of every episode, the lowest episode's, how many episodes paid less than nothing, each
    term's share per step, and how many episodes a termination ended."""
    ret = np.concatenate([r["return"] for r in runs])
    steps = np.concatenate([r["steps"] for r in runs])
    terms = {k: round(float(sum(r["terms"][k] for r in runs) / steps.sum()), 4)
             for k in runs[0]["terms"]}
    return {"per_step": round(float(ret.sum() / steps.sum()), 4),
            "lowest_episode": round(float((ret / steps).min()), 4),
            "negative": f"{int((ret < 0).sum())} of {len(ret)}", "terms": terms,
            "terminated": int(sum(r["terminated"].sum() for r in runs))}


def test_standing_idle_earns_a_positive_reward_per_step(inputs):
    """The pipeline's tabletop task (params.yaml ``train_oracle.env``: rewards, terminations,
    schedule), the humanoid holding its standing pose (joint actions: the library's mean
    standing pose, which stands, see test_joint_action_space): every idle episode pays a
    positive reward per step, so that surviving is never worth less than being terminated.
    Measured: 0.029 per step, the lowest episode 0.006 (8 episodes, all ended by no_contact)."""
    import yaml

    section = yaml.safe_load((REPO / "params.yaml").read_text())["train_oracle"]["env"]
    env = make_tabletop_env(from_dict(TabletopConfig, {**section, "action_space": "joints"}), 8,
                            4, 1, 0, inputs)
    hold = torch.from_numpy(env.mean_pose_action()).float().expand(8, -1)
    idle = idle_figures([idle_first_episodes(env, hold)])
    env.close()
    assert idle["per_step"] > 0.0 and idle["lowest_episode"] > 0.0, idle


def test_start_poses_stand_upright(mini_library):
    """Episodes start from upright, slow library frames (``MotionLibrary.standing_frames``):
    never from the hold of a reach down to the table (the head ~0.25 m lower) or a crouch,
    which the pelvis speed alone let in (a bent-over start paid a negative idle reward)."""
    from pdc.data.motionlib import STANDING_HEAD_DROP, MotionLibrary
    from pdc.humanoid import skeleton as sk

    lib = MotionLibrary.load(mini_library)
    ids = lib.standing_frames(0.3)
    head = lib.frames["body_pos"][:, sk.BODY_NAMES.index("Head"), 2]
    assert head[ids].min() >= np.percentile(head, 95) - STANDING_HEAD_DROP
    for c, name in enumerate(lib.clip_names):
        s, n = int(lib.clip_start[c]), int(lib.clip_length[c])
        if "reach_table" in str(name):
            hold = np.arange(s + int(0.5 * n), s + int(0.58 * n))
            assert not np.isin(hold, ids).any(), name  # bent over: no start
            assert s in ids, name  # its first frame stands
    assert 0.3 * lib.num_frames < len(ids) < lib.num_frames


def test_joint_action_space(inputs):
    env = _env(inputs, n=2, action_space="joints", terminations={})
    env.reset()
    assert env.act_dim == 153
    # the action is the PD targets themselves (in units of half the joint ranges): no decoder
    mean = np.clip(env._starts["dof_pos"].mean(axis=0), env.ctrl_lo, env.ctrl_hi)
    a = torch.from_numpy(env.mean_pose_action()).float().expand(2, -1)
    for _ in range(30):  # a second holding the library's mean standing pose
        obs, *_ = env.step(a)
    np.testing.assert_allclose(env.targets, np.broadcast_to(mean, (2, 153)), atol=1e-6)
    state = env.sim.state()
    err = np.abs(state.dof_pos - mean).mean(axis=1)
    head = state.body_pos[:, HEAD, 2]
    assert (err < 0.1).all(), err  # the PD servos track the targets (rad, mean over joints)
    assert (head > 1.3).all(), head  # and the humanoid still stands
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


def check_tabletop_summary(m: dict, episodes: int, objects: list[str]) -> None:
    """The evaluation summary of a tabletop stage (``pdc.eval.tabletop.summarize``, as written
    to JSON: NaN is null) holds ``episodes`` episodes of ``objects``, with consistent counts,
    rates in [0, 1] that agree by hand and by object, and distances in metres."""
    assert m["episodes"] == episodes
    groups = {g: m[f"episodes_{g}"] for g in ("left", "right", "both")}
    assert sum(groups.values()) == episodes, groups
    assert 0.0 <= m["success_rate"] <= m["pick_rate"] <= 1.0  # a success is picked up first
    hits = 0.0
    for g, n in groups.items():
        rate = m[f"success_{g}"]
        assert (rate is None) if n == 0 else 0.0 <= rate <= 1.0, (g, n, rate)
        hits += n * (rate or 0.0)
    assert hits == pytest.approx(m["success_rate"] * episodes)
    per = m["per_object"]
    assert per and set(per) <= set(objects), per
    assert sum(r["episodes"] for r in per.values()) == episodes
    assert sum(r["episodes"] * r["success_rate"] for r in per.values()) == pytest.approx(hits)
    # E_pos exists only once something was picked up; then it is a distance in mm
    assert (m["epos_mm"] is None) == (m["pick_rate"] == 0.0)
    assert m["epos_mm"] is None or 0.0 < m["epos_mm"] < 2000.0
    # hands to their pre-grasp (m): the humanoid starts a step or so from the table
    assert 0.0 < m["min_pregrasp_distance_m"] < 3.0 and 0.0 < m["pregrasp_distance_m"] < 3.0
    assert 0.0 < m["pregrasp_distance_median_m"] < 3.0
    if episodes <= 2:  # the median of one or two episodes is their mean
        assert m["pregrasp_distance_median_m"] == pytest.approx(m["pregrasp_distance_m"])
    for name, r in per.items():  # by object: the pick-up rate and the distances
        assert 0.0 <= r["success_rate"] <= r["pick_rate"] <= 1.0, (name, r)
        assert 0.0 < r["pregrasp_distance_median_m"] < 3.0, (name, r)
    assert sum(r["episodes"] * r["pregrasp_distance_m"] for r in per.values()) == \
        pytest.approx(m["pregrasp_distance_m"] * episodes)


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
    headline = json.loads((tmp_path / "m.json").read_text())
    m = json.loads((tmp_path / "m_details.json").read_text())  # every figure
    assert m["iterations"] == left + 2  # continued, not restarted
    assert headline["samples"] == m["samples"] == (left + 2) * 2 * 4  # x 2 envs x horizon 4
    untrained = json.loads((tmp_path / "m_untrained.json").read_text())  # its own row
    assert untrained["succ"] == m["untrained"]["success_rate"]
    assert untrained["d_pre"] == pytest.approx(m["untrained"]["pregrasp_distance_m"], rel=1e-3)
    config = json.loads((tmp_path / "model" / "config.json").read_text())
    assert config["revision"]
    check_tabletop_summary(m, 2, config["objects"])  # eval: 1 round x 2 envs
    check_tabletop_summary(m["untrained"], 2, config["objects"])
    assert (tmp_path / "model" / "policy.pt").is_file()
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


def link_mini_inputs(inputs, root: Path) -> None:
    """The mini tabletop inputs linked under ``root`` at the pipeline's paths, as a checkout
    holds them (the long runs' commands read them there)."""
    d = TabletopPaths.mini()
    for src, dst in ((inputs.scene, d.scene), (inputs.objects, d.objects),
                     (inputs.pregrasps, d.pregrasps), (inputs.motions, d.motions)):
        (root / dst).parent.mkdir(parents=True, exist_ok=True)
        (root / dst).symlink_to(Path(src).resolve())


def test_cpu_run_oracle_writes_result_splits_and_curve(inputs, tmp_path):
    """``python -m pdc.tools.cpu_run train_oracle`` at a tiny size: the oracle trains in its
    own folders under the root, every kept checkpoint is evaluated for the curve, and the result
    holds the final policy on both object splits (per object), the target (median pre-grasp
    distance <= 0.10 m, pick-up rate > 0), samples, hours and the command."""
    import yaml
    from pdc.tools.cpu_run import meets, run
    root = tmp_path / "repo"
    link_mini_inputs(inputs, root)
    params, overrides = _tiny_params(tmp_path / "params.yaml", 2), tmp_path / "over.yaml"
    overrides.write_text(yaml.safe_dump({"train_oracle": {"runner": {
        "iterations": 4, "save_every": 2, "keep_checkpoints": 5}}}))
    with pytest.raises(SystemExit, match="cpu_run distill_prior"):  # the prior's long run first
        run("train_oracle", params, overrides, results_dir=root / "docs/results",
            img_dir=root / "docs/img", root=root)
    (root / "models").mkdir(parents=True, exist_ok=True)
    (root / "models/pulse_x_cpu").symlink_to(Path(inputs.prior).resolve())
    r = run("train_oracle", params, overrides, results_dir=root / "docs/results",
            img_dir=root / "docs/img", root=root)
    assert (root / "checkpoints/tabletop_state_cpu/ckpt_000004.pt").exists()
    assert (root / "models/tabletop_state_cpu/policy.pt").exists()
    assert [c["samples"] for c in r["curve"]] == [2 * 2 * 4, 4 * 2 * 4]
    assert r["samples"] == 4 * 2 * 4 and r["hours"] > 0 and r["cores"] >= 1
    assert r["target"] == {"pregrasp_distance_median_m": "<= 0.1", "pick_rate": "> 0"}
    assert not meets({"pregrasp_distance_median_m": 0.05, "pick_rate": 0.0},
                     {"pick_rate": (">", 0.0)})
    assert meets({"pregrasp_distance_median_m": 0.1, "pick_rate": 0.1},
                 {"pregrasp_distance_median_m": ("<=", 0.10), "pick_rate": (">", 0.0)})
    config = json.loads((root / "models/tabletop_state_cpu/config.json").read_text())
    saved = json.loads((root / "docs/results/tabletop_state_cpu.json").read_text())
    splits = saved["metrics"]["splits"]  # as written (NaN is null)
    check_tabletop_summary(splits["train"], 2, config["objects"])
    assert splits["test"]["episodes"] == 2 and splits["test"]["per_object"]
    assert set(splits["train"]["per_object"]).isdisjoint(splits["test"]["per_object"])
    assert saved["metrics"]["pregrasp_distance_median_m"] == \
        splits["train"]["pregrasp_distance_median_m"]
    assert (root / "docs/img/tabletop_state_cpu_run.png").stat().st_size > 5000


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_reward_terms_and_terminations_agree_on_numpy_and_torch(inputs, dtype):
    """Issue 20's one code path: every tabletop and kitchen term and termination on the real
    context of a stepped env, as NumPy (the C backend) and as torch tensors on the test device
    (``test_array_api.DEVICE``: CUDA on a GPU machine)."""
    from test_array_api import assert_same, to_torch

    from pdc.envs import kitchen_terms as kt
    from pdc.envs import tabletop_terms as tt

    env = _env(inputs, n=6, seed=3)
    env.auto_reset = False
    env.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(env.contact_start + 2):  # some envs approach, the phases all occur later
        env.step(torch.randn(6, env.act_dim, generator=gen))
    ctx = env._context(env.sim.state())
    rng = np.random.default_rng(0)  # the kitchen's extra keys
    ctx.update(is_drawer=np.array([True, False] * 3), drawer_open=rng.uniform(-0.2, 1.2, 6),
               hand_dist_best=ctx["hand_dist"] + rng.uniform(-0.05, 0.05, (6, 2)))
    ctx["before"] = np.array([True, True, False, False, False, False])  # every phase present
    ctx["carry"] = np.array([False, False, True, True, False, False])
    ctx["after"] = ~ctx["before"] & ~ctx["carry"]
    ctx["since_start"] = np.array([-2, -1, 0, 0, 1, 2])  # arrive pays at 0
    t_ctx = to_torch(ctx, dtype)
    for registry, kind in ((tt.REWARD_TERMS, "tabletop"), (kt.REWARD_TERMS, "kitchen")):
        for name, fn in registry.items():
            assert_same(fn(t_ctx), fn(ctx), dtype, f"{kind} {name}")
    assert np.abs(tt.look_at(ctx)).max() > 0 and np.abs(tt.pregrasp(ctx, radius=9.0)).max() > 0
    assert (tt.arrive(ctx)[2:4] > 0).all()
    config = {"no_contact": {"grace_steps": 1}, "late_contact": {"grace_steps": 0},
              "far_from_marker": {"max_steps": 0}, "fallen": {"min_head_height": 1.7}}
    want, got = tt.terminations(config, ctx), tt.terminations(config, t_ctx)
    for name in want:
        assert_same(got[name], want[name], dtype, name)
    assert_same(tt.hand_distance(t_ctx["hand_pos"], t_ctx["pre_pos"]), ctx["hand_dist"], dtype,
                "hand_distance")


def _tabletop_rollout(inputs, steps, **cfg):
    env = _env(inputs, n=4, seed=5, latent_basis=8, **cfg)
    gen = torch.Generator().manual_seed(0)
    obs, rew, done, dist = [env.reset()], [], [], []
    for _ in range(steps):
        o, r, te, tr, info = env.step(2.0 * torch.randn(4, env.act_dim, generator=gen))
        assert o.device == r.device == te.device == env.device
        obs.append(o)
        rew.append(r)
        done.append(te | tr)
        dist.append(info["episode_metrics"]["pregrasp_distance_m"])
    snapshot = env.state_dict()
    env.close()
    env.sim.close()
    return torch.stack(obs), torch.stack(rew), torch.stack(done), torch.cat(dist), snapshot


def test_device_resident_oracle_steps_as_the_host_path(inputs):
    """``env.device_resident`` (issue 20): the state read as tensors, the hands, pre-grasps,
    terms, observation groups, decoder and PD targets in torch; on the C backend (CPU tensors)
    the host path's rollout, episode ends and results included, and the same checkpoint."""
    steps = 90  # past the no-contact termination: every env ends and restarts once
    host = _tabletop_rollout(inputs, steps)
    dev = _tabletop_rollout(inputs, steps, device_resident=True)
    assert int(host[2].sum()) >= 4 and len(host[3]) >= 4
    torch.testing.assert_close(dev[0], host[0], rtol=0, atol=1e-6)
    torch.testing.assert_close(dev[1], host[1], rtol=0, atol=1e-6)
    assert torch.equal(dev[2], host[2])
    torch.testing.assert_close(dev[3], host[3], rtol=0, atol=1e-6, equal_nan=True)
    for key, value in host[4]["arrays"].items():
        torch.testing.assert_close(dev[4]["arrays"][key], value, rtol=0, atol=1e-9)


def test_oracle_reach_reports_where_a_standing_humanoids_hands_stop(inputs):
    """``pdc.tools.oracle_reach`` (docs/prior.md): the prior's mean action stands still, so
    the root stays put and the hands stay far (the spawn is 0.25-0.45 m from the table) and
    short of the object, in the frame the figures name."""
    from pdc.tools.oracle_reach import reach_offsets
    env = _env(inputs, n=4, seed=2, latent_basis=8)
    r = reach_offsets(env, lambda o: torch.zeros(len(o), env.act_dim), seed=2)
    env.close()
    env.sim.close()
    assert abs(r["root_forward_m"]) < 0.05
    assert r["hand_distance_median_m"] > 0.2 and r["forward_short_m"] > 0.1
    # the wrist is farther than the forward shortfall alone, and moving it onto its pre-grasp
    # leaves less than the whole distance (what its orientation and the fingers account for)
    assert r["wrist_distance_median_m"] >= r["forward_short_m"] - 0.05
    assert 0.0 < r["placed_wrist_distance_median_m"] < r["hand_distance_median_m"]
    assert 0.0 < r["wrist_angle_median_rad"] <= np.pi
    # whole episodes: a humanoid standing 0.25-0.45 m back never holds or lifts its object
    from pdc.tools.oracle_reach import contact_figures
    env = _env(inputs, n=4, seed=2, latent_basis=8)
    c = contact_figures(env, lambda o: torch.zeros(len(o), env.act_dim), seed=2)
    env.close()
    env.sim.close()
    assert c["carry_steps"] == env.contact_end - env.contact_start > 0
    assert c["held_before_start_share"] == c["held_in_carry_share"] == 0.0
    assert c["held_carry_steps_mean"] == c["rose_2cm_share"] == c["lifted_share"] == 0.0


def test_reach_plan_searches_from_one_start_and_reports_the_nearest_plan(inputs, capsys):
    """``pdc.tools.reach_plan`` (docs/prior.md): every env starts alike, so the zero plan
    lands every hand at one distance and the search's first mean plan (zero) reproduces it;
    the best plan is no farther than the zero plan, and the CLI prints it as JSON."""
    from pdc.tools.reach_plan import main, rollout
    env = _env(inputs, n=4, seed=0, latent_basis=8, spawn_y="hand", fixed_start=True)
    zero = rollout(env, np.zeros((4, 2, env.act_dim)), seed=3)
    again = rollout(env, np.zeros((4, 2, env.act_dim)), seed=3)
    moved = rollout(env, 3.0 * np.random.default_rng(0).standard_normal((4, 2, env.act_dim)),
                    seed=3)
    env.close()
    env.sim.close()
    np.testing.assert_allclose(zero["distance"], zero["distance"][0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(again["distance"], zero["distance"])
    assert np.ptp(moved["distance"]) > 1e-4  # different plans, different hands
    assert (zero["closest"] <= zero["distance"] + 1e-12).all()
    assert main(["--prior", str(inputs.prior), "--basis", "8", "--scene", str(inputs.scene),
                 "--objects", str(inputs.objects), "--pregrasps", str(inputs.pregrasps),
                 "--motions", str(inputs.motions), "--seed", "3", "--segments", "2",
                 "--iterations", "2", "--population", "4", "--elites", "2"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["history"][0]["mean_plan_m"] == pytest.approx(out["zero_plan_m"], abs=1e-9)
    assert out["best_m"] <= out["zero_plan_m"] and out["best_closest_m"] <= out["best_m"] + 1e-9
    assert out["zero_plan_m"] == pytest.approx(float(zero["distance"][0]), abs=1e-9)
    assert len(out["history"]) == 2 and out["object"] in env.scene.grasps.objects


def test_kl_probe_resumes_an_oracle_checkpoint_and_probes_its_update(inputs, tmp_path, capsys):
    """``pdc.tools.kl_probe`` (docs/rl.md): a tiny oracle checkpoint (its config names its
    inputs) is resumed, one rollout collected and the update run at each rate: no move at lr
    0, more KL at a larger rate, the checkpoint's held lr reported; a folder without a
    checkpoint is named in the error."""
    import dataclasses as dc
    from pdc.rl.runner import Runner
    from pdc.tools.kl_probe import main
    from pdc.train.oracle import TrainOracleConfig, make_policy
    cfg = from_dict(TrainOracleConfig, {
        "num_envs": 2, "num_threads": 1, "env": {"latent_basis": 8},
        "model": {"actor_hidden": [16], "critic_hidden": [16]},
        "ppo": {"horizon": 4, "minibatches": 2, "epochs": 1, "desired_kl": 0.02},
        "runner": {"iterations": 1, "progress": False}})
    env = make_tabletop_env(cfg.env, cfg.num_envs, cfg.substeps, 1, 0, inputs)
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    ck = tmp_path / "ck"
    Runner(env, policy, cfg.ppo, cfg.runner, ck,
           config={"train_oracle": dc.asdict(cfg),
                   "inputs": {k: str(v) for k, v in dc.asdict(inputs).items()}}).learn()
    env.close()
    env.sim.close()
    assert main([str(ck), "--lrs", "0,1e-4,1e-2", "--threads", "1"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["iteration"] == 1 and out["samples_per_update"] == 8
    kls = [r["approx_kl"] for r in out["rows"]]
    assert kls[0] == 0.0 and 0.0 < kls[1] < kls[2], kls
    assert 0 < out["held_lr"] <= cfg.ppo.lr_max
    assert out["explained_variance"] <= 1.0  # a one-iteration critic: any value below 1
    with pytest.raises(SystemExit, match="no checkpoint"):
        main([str(tmp_path), "--lrs", "0"])


def test_oracle_eval_gives_each_seeds_median_and_the_pooled_one(inputs, tmp_path, capsys):
    """``pdc.tools.oracle_eval`` (docs/prior.md, twenty-fifth session): a model folder's
    oracle over two seeds; the same seed gives the same figures, the pooled median is that of
    every episode, its interval holds it, and the CLI prints the JSON."""
    import dataclasses as dc
    from pdc.tools.oracle_eval import evaluate_seeds, main
    from pdc.train.oracle import TrainOracleConfig, make_policy
    from pdc.train.policy_io import save_policy
    cfg = from_dict(TrainOracleConfig, {"num_envs": 2, "env": {"latent_basis": 8},
                                        "model": {"actor_hidden": [16], "critic_hidden": [16]}})
    env = _env(inputs, n=2, latent_basis=8)
    policy = make_policy(cfg, env.obs_dim, env.act_dim)
    env.close()
    save_policy(tmp_path / "m", policy, {
        "train_oracle": dc.asdict(cfg), "obs_dim": env.obs_dim, "act_dim": env.act_dim,
        "inputs": {k: str(v) for k, v in dc.asdict(inputs).items()}, "revision": "test"}, "")
    a = evaluate_seeds(tmp_path / "m", [1, 2], envs=2, rounds=1, threads=1)
    b = evaluate_seeds(tmp_path / "m", [1], envs=2, rounds=1, threads=1)
    assert a["seeds"]["1"] == b["seeds"]["1"] and a["seeds"]["1"]["episodes"] == 2
    assert a["pooled"]["episodes"] == 4
    lo, hi = a["pooled"]["median_95_m"]
    assert lo <= a["pooled"]["median_m"] <= hi
    assert main([str(tmp_path / "m"), "--seeds", "1", "--envs", "2", "--rounds", "1",
                 "--threads", "1"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["seeds"]["1"] == b["seeds"]["1"]
