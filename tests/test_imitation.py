"""The imitation task: hand-computed reward terms, heading-frame observations, the env contract."""

import numpy as np
import pytest
import torch

from pdc.data import rotations as rot
from pdc.data.motionlib import MotionLibrary
from pdc.envs import imitation_terms as terms
from pdc.envs.imitation import ImitationConfig, ImitationEnv
from pdc.envs.observations import heading_inverse, imitation_goal, proprioception
from pdc.envs.terms import TermConfig, combine
from pdc.eval.imitation import clip_errors, evaluate_imitation
from pdc.humanoid.builder import build_model
from pdc.sim.cpu import CpuSimulator


def _ctx(n=2, b=3):
    z = np.zeros((n, b, 3))
    q = np.tile([1.0, 0, 0, 0], (n, b, 1))
    return {"body_pos": z.copy(), "ref_pos": z.copy(), "body_quat": q.copy(),
            "ref_quat": q.copy(), "body_vel": z.copy(), "ref_vel": z.copy(),
            "body_angvel": z.copy(), "ref_angvel": z.copy(),
            "torque": np.zeros((n, 4)), "dof_vel": np.zeros((n, 4))}


def test_reward_terms_hand_computed():
    ctx = _ctx()
    ctx["ref_pos"][0, :, 0] = 0.1  # every body 10 cm off along x in env 0
    # mean over bodies and components of 0.01, 0, 0 -> 0.01 / 3
    np.testing.assert_allclose(terms.body_pos(ctx), [np.exp(-100 * 0.01 / 3), 1.0])
    half = np.array([np.cos(0.25), 0, 0, np.sin(0.25)])  # 0.5 rad about z
    ctx["ref_quat"][1, 0] = half  # one of three bodies rotated 0.5 rad in env 1
    np.testing.assert_allclose(terms.body_rot(ctx), [1.0, np.exp(-10 * 0.25 / 3)])
    ctx["ref_vel"][:, :, 2] = 3.0
    np.testing.assert_allclose(terms.body_vel(ctx), np.exp(-0.1 * 9 / 3))
    ctx["torque"][0] = [10, -10, 0, 1]
    ctx["dof_vel"][0] = [1, 2, 5, -3]
    np.testing.assert_allclose(terms.power(ctx), [10 + 20 + 0 + 3, 0])
    total, parts = combine(terms.REWARD_TERMS, {"body_pos": TermConfig(0.5),
                                                "power": TermConfig(-0.01)}, ctx)
    np.testing.assert_allclose(total, 0.5 * terms.body_pos(ctx) - 0.01 * terms.power(ctx))
    assert set(parts) == {"body_pos", "power"}
    with pytest.raises(ValueError, match="unknown reward term"):
        combine(terms.REWARD_TERMS, {"nope": TermConfig()}, ctx)


def test_max_body_distance():
    a = np.zeros((1, 2, 3))
    b = a.copy()
    b[0, 1] = [0.3, 0.4, 0.0]
    assert terms.max_body_distance(a, b)[0] == pytest.approx(0.5)


def test_observations_invariant_to_heading_and_position():
    """Rotating the whole scene about z and moving it on the ground leaves every observation
    unchanged (they are in the root's heading frame), except nothing."""
    rng = np.random.default_rng(0)
    n, b = 3, 52
    pos = rng.normal(size=(n, b, 3))
    quat = rot.quat_normalize(rng.normal(size=(n, b, 4)))
    vel, ang = rng.normal(size=(n, b, 3)), rng.normal(size=(n, b, 3))
    ref = [rng.normal(size=(n, b, 3)), rot.quat_normalize(rng.normal(size=(n, b, 4))),
           rng.normal(size=(n, b, 3)), rng.normal(size=(n, b, 3))]
    force = rng.normal(size=(n, 30, 3))
    yaw = np.array([np.cos(0.6), 0, 0, np.sin(0.6)])
    shift = np.array([2.0, -1.0, 0.0])

    def move_p(p):
        return rot.quat_rotate(np.broadcast_to(yaw, p.shape[:-1] + (4,)), p) + shift

    def move_v(v):
        return rot.quat_rotate(np.broadcast_to(yaw, v.shape[:-1] + (4,)), v)

    def move_q(q):
        return rot.quat_mul(np.broadcast_to(yaw, q.shape), q)

    p0 = proprioception(pos, quat, vel, ang, force)
    p1 = proprioception(move_p(pos), move_q(quat), move_v(vel), move_v(ang), force)
    np.testing.assert_allclose(p0, p1, atol=1e-9)
    g0 = imitation_goal(pos, quat, vel, ang, *ref)
    g1 = imitation_goal(move_p(pos), move_q(quat), move_v(vel), move_v(ang), move_p(ref[0]),
                        move_q(ref[1]), move_v(ref[2]), move_v(ref[3]))
    np.testing.assert_allclose(g0, g1, atol=1e-9)
    # the heading frame turns the root's forward axis onto +x
    fwd = rot.quat_rotate(rot.quat_mul(heading_inverse(quat[:, 0]), quat[:, 0]),
                          np.tile([1.0, 0, 0], (n, 1)))
    np.testing.assert_allclose(fwd[:, 1], 0.0, atol=1e-9)
    assert np.all(fwd[:, 0] > 0)


def test_observations_match_their_quaternion_definitions():
    """The heading-frame observations are computed with a yaw rotation's cos and sin (two
    multiply-adds per vector); they equal the definitions written with quaternions
    (``to_heading``, ``quat_in_heading``, ``rot6d`` of ref * sim^-1 conjugated into the
    heading frame), unit or not quite unit quaternions alike (library frames are float32)."""
    from pdc.envs.observations import (imitation_goal_by_quaternions,
                                       proprioception_by_quaternions)
    rng = np.random.default_rng(3)
    n, b = 4, 52
    pos, vel, ang = (rng.normal(size=(n, b, 3)) for _ in range(3))
    quat = rot.quat_normalize(rng.normal(size=(n, b, 4)))
    r_pos, r_vel, r_ang = (rng.normal(size=(n, b, 3)) for _ in range(3))
    r_quat = rot.quat_normalize(rng.normal(size=(n, b, 4))).astype(np.float32).astype(float)
    force = rng.normal(size=(n, 30, 3))
    np.testing.assert_allclose(proprioception(pos, quat, vel, ang, force),
                               proprioception_by_quaternions(pos, quat, vel, ang, force),
                               atol=1e-12)
    args = (pos, quat, vel, ang, r_pos, r_quat, r_vel, r_ang)
    np.testing.assert_allclose(imitation_goal(*args), imitation_goal_by_quaternions(*args),
                               atol=1e-12)
    # the reference frames' float32 rounding leaves them off unit length: both normalise
    assert np.abs(np.linalg.norm(r_quat, axis=-1) - 1).max() > 1e-9


def test_clip_errors_hand_computed():
    ref = np.zeros((3, 2, 3))
    sim = ref.copy()
    sim[:, :, 0] = 0.01  # 1 cm off everywhere, constant: no velocity or acceleration error
    e = clip_errors(sim, ref)
    assert e["g_mpjpe_mm"] == pytest.approx(10.0)
    assert e["mpjpe_mm"] == pytest.approx(0.0)
    assert e["vel_mm_per_frame"] == pytest.approx(0.0)
    sim[2, :, 0] = 0.03  # the last frame jumps 2 cm more
    e = clip_errors(sim, ref)
    assert e["vel_mm_per_frame"] == pytest.approx(20.0 / 2)
    assert e["acc_mm_per_frame2"] == pytest.approx(20.0)


@pytest.fixture(scope="module")
def env(mini_library):
    lib = MotionLibrary.load(mini_library)
    sim = CpuSimulator(build_model(), 4, num_threads=1)
    env = ImitationEnv(ImitationConfig(num_envs=4), lib, sim, np.random.default_rng(0))
    yield env
    sim.close()


def test_env_contract(env):
    obs = env.reset()
    assert obs.shape == (4, env.obs_dim) and obs.dtype == torch.float32
    assert env.act_dim == 153
    for _ in range(5):
        obs, reward, term, trunc, info = env.step(torch.zeros(4, env.act_dim))
        assert obs.shape == (4, env.obs_dim) and torch.isfinite(obs).all()
        assert reward.shape == (4,) and term.dtype == torch.bool and trunc.dtype == torch.bool
        assert not (term & trunc).any()
        total = sum(info["reward_terms"].values())
        torch.testing.assert_close(total, reward, atol=1e-5, rtol=1e-5)
        assert info["final_obs"].shape == obs.shape


def test_reset_puts_the_humanoid_on_its_reference(env):
    clips = np.array([0, 1, 2, 3]) % env.lib.num_clips
    env.reset_to(np.arange(4), clips, np.array([0, 3, 5, 1]))
    np.testing.assert_allclose(env.sim.state().body_pos, env.reference_body_pos(), atol=1e-5)


def test_far_from_reference_terminates_and_clip_end_truncates(env):
    env.reset()
    # env 1: the humanoid 1 m beside its reference -> terminated
    state = env.sim.state()
    qpos = state.qpos[1:2].copy()
    qpos[0, 0] += 1.0
    env.sim.reset(np.array([1]), qpos, state.qvel[1:2])
    # env 2: one step before its clip's end -> truncated, not terminated
    c = int(env.clip[2])
    env.reset_to(np.array([2]), np.array([c]), np.array([env.lib.clip_length[c] - 2]))
    hold = torch.from_numpy(env.targets / env.action_scale)
    obs, _, term, trunc, info = env.step(hold)
    assert term[1] and not trunc[1]
    # finished envs were reset: their rows are the new episode's first observation
    torch.testing.assert_close(obs[[1, 2]], env.observe()[[1, 2]])
    assert trunc[2] and not term[2]
    # the final observation of a finished env is its last one, not the reset's
    assert not torch.equal(info["final_obs"][1], env.observe()[1])


def test_same_seed_same_rollout(mini_library):
    lib = MotionLibrary.load(mini_library)
    outs = []
    for _ in range(2):
        sim = CpuSimulator(build_model(), 2, num_threads=2)
        e = ImitationEnv(ImitationConfig(num_envs=2), lib, sim, np.random.default_rng(7))
        obs = e.reset()
        for _ in range(3):
            obs, *_ = e.step(torch.full((2, e.act_dim), 0.01))
        outs.append(obs)
        sim.close()
    torch.testing.assert_close(outs[0], outs[1], rtol=0, atol=0)


def test_evaluation_runs_every_clip(env):
    ref_policy = lambda obs: torch.from_numpy(  # noqa: E731 - the reference's own angles
        env._ref["dof_pos"][env._frame(1)] / env.action_scale)
    res = evaluate_imitation(env, ref_policy)
    assert res["summary"]["clips"] == env.lib.num_clips == len(res["per_clip"])
    zero = evaluate_imitation(env, lambda obs: torch.zeros(4, env.act_dim))
    # replaying the reference's angles tracks far better than holding the T-pose
    assert res["summary"]["mpjpe_mm"] < zero["summary"]["mpjpe_mm"]
    assert env.auto_reset


def test_residual_actions_target_the_next_reference_pose(mini_library):
    lib = MotionLibrary.load(mini_library)
    sim = CpuSimulator(build_model(), 2, num_threads=1)
    cfg = ImitationConfig(num_envs=2, residual_actions=True)
    e = ImitationEnv(cfg, lib, sim, np.random.default_rng(0))
    e.reset_to(np.arange(2), np.array([0, 1]), np.array([2, 4]))
    nxt = lib.frames["dof_pos"][e.start + 1]  # the frame the state is compared with after a step
    np.testing.assert_allclose(e.reference_action() * e.action_scale, nxt, atol=1e-12)
    zero = e.actions_to_targets(np.zeros((2, e.act_dim)))
    np.testing.assert_allclose(zero, np.clip(nxt, e.ctrl_lo, e.ctrl_hi), atol=1e-12)
    a = np.full((2, e.act_dim), 0.01)
    absolute = ImitationEnv(ImitationConfig(num_envs=2), lib, sim, np.random.default_rng(0))
    absolute.start[:], absolute.t[:], absolute.clip[:] = e.start, e.t, e.clip
    # a residual action is the absolute action plus reference_action()
    np.testing.assert_allclose(e.actions_to_targets(a),
                               absolute.actions_to_targets(a + e.reference_action()), atol=1e-12)
    sim.close()


def test_velocity_feedforward_damps_toward_the_reference_velocity(mini_library):
    """With ``velocity_feedforward`` the residual base leads the next reference pose by
    (kd / kp) x its joint velocity, so the PD torque of a zero residual is kp (q_ref - q) +
    kd (qd_ref - qd); on a walking clip from random frames the zero residual then stays
    within the termination distance longer (measured on the mini walk: 10 -> 17 steps)."""
    import dataclasses
    lib = MotionLibrary.load(mini_library)
    walk = [i for i, n in enumerate(lib.clip_names) if "walk_straight" in str(n)]
    assert walk, "the mini data has a walk_straight clip"
    n = 16
    sim = CpuSimulator(build_model(), n, num_threads=1)
    try:
        base = ImitationConfig(num_envs=n, residual_actions=True, action_scale=0.2)
        lengths = {}
        for ff in (False, True):
            e = ImitationEnv(dataclasses.replace(base, velocity_feedforward=ff), lib, sim,
                             np.random.default_rng(0))
            clips = np.full(n, walk[0])
            frames = np.linspace(0, lib.clip_length[walk[0]] - 40, n).astype(np.int64)
            e.reset_to(np.arange(n), clips, frames)
            f = e.start + 1
            lead = e.kd / e.kp * lib.frames["dof_vel"][f] if ff else 0.0
            np.testing.assert_allclose(e.reference_action() * e.action_scale,
                                       lib.frames["dof_pos"][f] + lead, atol=1e-6)
            if ff:
                torque = e.kp * (e.actions_to_targets(np.zeros((n, e.act_dim)))
                                 - lib.frames["dof_pos"][f])
                inside = (e.actions_to_targets(np.zeros((n, e.act_dim))) > e.ctrl_lo) & (
                    e.actions_to_targets(np.zeros((n, e.act_dim))) < e.ctrl_hi)
                np.testing.assert_allclose(torque[inside],
                                           (e.kd * lib.frames["dof_vel"][f])[inside], atol=1e-3)
            e.auto_reset = False
            alive, length = np.ones(n, bool), np.zeros(n)
            for _ in range(30):
                e.step(np.zeros((n, e.act_dim)))
                alive &= ~e.far_from_reference(e.sim.state().body_pos, e.reference_body_pos())
                length += alive
            lengths[ff] = length.mean()
        assert lengths[True] > 1.3 * lengths[False], lengths
    finally:
        sim.close()


def test_reset_pose_noise_moves_the_start_off_the_reference(mini_library):
    lib = MotionLibrary.load(mini_library)
    sim = CpuSimulator(build_model(), 3, num_threads=1)
    e = ImitationEnv(ImitationConfig(num_envs=3, reset_pose_noise=0.05), lib, sim,
                     np.random.default_rng(0))
    e.reset_to(np.arange(3), np.array([0, 1, 2]), np.array([0, 0, 0]))
    off = sim.state().qpos[:, 7:] - lib.frames["dof_pos"][e.start]
    assert 0.02 < off.std() < 0.08  # about the noise's std (clipped at the joint ranges)
    sim.close()


# -- the fixes that let PHC-X learn (issue 17) ----------------------------------------------

def _self_contacts(model, data) -> dict[tuple[str, str], float]:
    """{(body, body): deepest penetration in m} of the humanoid's contacts with itself."""
    out = {}
    for c in data.contact[:data.ncon]:
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if b1 and b2:
            key = tuple(sorted((model.body(b1).name, model.body(b2).name)))
            out[key] = max(out.get(key, 0.0), -c.dist)
    return out


def test_no_self_contact_in_the_rest_pose_or_any_reference_frame(mini_library):
    """Breaks if the chest/spine-upper-arm or wrist-thumb excludes go: before them the
    upper arms sank into the chest in ~90 % of the mini reference frames (up to 64 mm)."""
    import mujoco
    model = build_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert _self_contacts(model, data) == {}
    lib = MotionLibrary.load(mini_library)
    f = lib.frames
    worst = {}
    for i in range(0, len(f["dof_pos"]), 2):
        data.qpos[:] = np.concatenate([f["root_pos"][i], f["root_quat"][i], f["dof_pos"][i]])
        mujoco.mj_forward(model, data)
        for k, v in _self_contacts(model, data).items():
            worst[k] = max(worst.get(k, 0.0), v)
    assert worst == {}, {k: round(1000 * v, 1) for k, v in worst.items()}  # mm


def test_termination_bodies_leave_out_toes_and_fingers(mini_library):
    """PHC-X's set: a finger or a toe far from its reference ends nothing; the wrist does.
    Breaks if termination counts every body again (fingers ended 7 of 20 zero-action
    rollouts)."""
    from pdc.envs.imitation import termination_body_ids
    from pdc.humanoid import skeleton as sk
    ids = termination_body_ids(ImitationConfig().termination_bodies)
    names = {sk.BODY_NAMES[i] for i in ids}
    assert "L_Wrist" in names and "Head" in names and "L_Ankle" in names
    assert not names & ({"L_Toe", "R_Toe"} | set(sk.HAND_BODIES_L + sk.HAND_BODIES_R))
    assert len(termination_body_ids(())) == sk.NUM_BODIES  # empty: every body
    with pytest.raises(ValueError, match="unknown body name.*L_Tail"):
        termination_body_ids(("L_Tail",))
    lib = MotionLibrary.load(mini_library)
    sim = CpuSimulator(build_model(), 3, num_threads=1)
    try:
        ref = np.zeros((3, sk.NUM_BODIES, 3))
        pos = ref.copy()
        pos[0, sk.BODY_NAMES.index("R_Index3")] = 0.5  # a fingertip 0.5 m off
        pos[1, sk.BODY_NAMES.index("L_Toe")] = 0.5  # a toe
        pos[2, sk.BODY_NAMES.index("R_Wrist")] = 0.3  # the wrist
        for bodies, expected in ((ImitationConfig().termination_bodies, [False, False, True]),
                                 ((), [True, True, True])):
            e = ImitationEnv(ImitationConfig(num_envs=3, termination_bodies=bodies), lib, sim,
                             np.random.default_rng(0))
            assert e.far_from_reference(pos, ref).tolist() == expected
    finally:
        sim.close()


def test_surviving_pays_under_the_mini_exploration_noise(mini_library):
    """With the mini params (action_scale 0.2, sigma 0.05, power weight 5e-5), every step of a
    zero-mean residual policy under exploration noise earns a positive reward and the
    episodes last; before (scale 1, weight 5e-4) the noise's power cost made steps after the
    grace worth about zero or less (down to -1.4) and episodes ended after ~9 steps."""
    from pdc.config import load_section
    from pdc.train.imitator import TrainImitatorConfig
    from conftest import REPO
    mini = load_section(TrainImitatorConfig, "train_imitator", REPO / "params.yaml")
    lib = MotionLibrary.load(mini_library)
    sim = CpuSimulator(build_model(), 8, num_threads=1)
    try:
        import dataclasses
        e = ImitationEnv(dataclasses.replace(mini.env, num_envs=8), lib, sim,
                         np.random.default_rng(0))
        sigma = mini.ppo.action_sigma
        noise = e.exploration_rad(sigma)
        assert 0.02 < np.median(noise) < 0.05  # radians on the PD targets, not 0.157
        g = np.random.default_rng(1)
        e.reset()
        rewards, lengths, steps = [], [], np.zeros(8)
        for _ in range(90):
            _, r, term, trunc, _ = e.step(torch.from_numpy(g.normal(0, sigma, (8, e.act_dim))))
            rewards.append(r.numpy())
            steps += 1
            done = (term | trunc).numpy()
            lengths += steps[done].tolist()
            steps[done] = 0
        rewards = np.array(rewards)
        assert rewards.min() > 0.1, rewards.min()
        assert np.median(lengths) >= 15, lengths
    finally:
        sim.close()


def test_hard_negative_sampling_draws_failing_clips_more_often(mini_library):
    """``hard_negative`` m: resets draw clips (1 - m) uniformly and m in proportion to each
    clip's decayed termination rate per step; the counts travel in the env state; with m = 0
    the draws are the uniform ones of before. Breaks if terminations stop being counted or the
    mixture loses its uniform floor."""
    lib = MotionLibrary.load(mini_library)
    n = lib.num_clips
    sim = CpuSimulator(build_model(), 4, num_threads=1)
    try:
        plain = ImitationEnv(ImitationConfig(num_envs=4), lib, sim, np.random.default_rng(0))
        np.testing.assert_allclose(plain.clip_probabilities(), np.full(n, 1 / n))
        e = ImitationEnv(ImitationConfig(num_envs=4, hard_negative=0.5), lib, sim,
                         np.random.default_rng(0))
        np.testing.assert_allclose(e.clip_probabilities(), np.full(n, 1 / n))  # nothing seen
        e.clip[:] = [0, 0, 1, 1]
        for _ in range(200):  # clip 0 terminates every step, clip 1 never
            e._count_outcomes(np.array([True, True, False, False]))
        p = e.clip_probabilities()
        assert p.sum() == pytest.approx(1.0) and p.min() >= 0.5 / n
        assert p[0] > 0.3 and p[1] < p[2] + 1e-9  # clip 1 survives: below an unseen clip
        e.auto_reset = False  # evaluation counts nothing
        before = e.clip_terms.copy()
        e._count_outcomes(np.ones(4, dtype=bool))
        np.testing.assert_array_equal(e.clip_terms, before)
        e.auto_reset = True
        state = e.state_dict()
        other = ImitationEnv(ImitationConfig(num_envs=4, hard_negative=0.5), lib, sim,
                             np.random.default_rng(0))
        other.load_state_dict(state)
        np.testing.assert_allclose(other.clip_probabilities(), p)
    finally:
        sim.close()
