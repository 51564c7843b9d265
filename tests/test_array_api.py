"""One code path for the task math (issue 20): the rotations, observations, imitation reward and
termination terms and body velocities run on NumPy arrays (the C backend) and on torch tensors
on any device, and agree on the same real simulator states.

The torch device is ``PDC_TEST_DEVICE`` when set, else ``cuda`` when torch sees a GPU, else
``cpu``: the same test checks the CUDA path on a GPU machine.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from pdc.data import rotations as rot
from pdc.data.motionlib import MotionLibrary
from pdc.envs import imitation_terms as terms
from pdc.envs import observations as ob
from pdc.envs.imitation import ImitationConfig, ImitationEnv
from pdc.envs.terms import TermConfig, combine
from pdc.humanoid.builder import build_model
from pdc.sim.cpu import CpuSimulator
from pdc.sim.frames import body_velocity_w

DEVICE = os.environ.get("PDC_TEST_DEVICE") or ("cuda" if torch.cuda.is_available() else "cpu")


def to_torch(tree, dtype=torch.float64):
    """The NumPy arrays of ``tree`` (a dict, a tuple or an array) as tensors on DEVICE (floats
    as ``dtype``, bools and ints kept)."""
    if isinstance(tree, dict):
        return {k: to_torch(v, dtype) for k, v in tree.items()}
    t = torch.from_numpy(np.ascontiguousarray(tree)).to(DEVICE)
    return t.to(dtype) if t.is_floating_point() else t


def assert_same(torch_value, numpy_value, dtype, name):
    """A torch result on DEVICE equals the NumPy one: to 1e-9 in float64, to float32 rounding
    (relative 1e-4, absolute 1e-5) in float32; bools exactly."""
    assert isinstance(torch_value, torch.Tensor), f"{name}: {type(torch_value).__name__}"
    assert torch_value.device.type == torch.device(DEVICE).type, name
    got = torch_value.cpu().numpy()
    assert got.shape == np.shape(numpy_value), name
    if got.dtype == bool:
        assert (got == numpy_value).all(), name
        return
    assert torch_value.dtype == dtype, f"{name}: {torch_value.dtype}"
    tol = {"rtol": 0, "atol": 1e-9} if dtype == torch.float64 else {"rtol": 1e-4, "atol": 1e-5}
    np.testing.assert_allclose(got, numpy_value, err_msg=name, **tol)


@pytest.fixture(scope="module")
def states(mini_library):
    """Real states: 8 envs of the imitation env stepped 12 times from the mini clips under
    random actions (some bodies drift off their references), with the references, PD torques
    and the simulator's raw velocities."""
    lib = MotionLibrary.load(mini_library)
    sim = CpuSimulator(build_model(), 8, num_threads=1)
    env = ImitationEnv(ImitationConfig(num_envs=8), lib, sim, np.random.default_rng(0))
    env.auto_reset = False
    env.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(12):
        env.step(0.3 * torch.randn(8, env.act_dim, generator=gen))
    state = sim.state()
    ref = env._ref_at(env._frame())
    nxt = env._ref_at(env._frame(1))
    lay = sim.layout
    raw = {"cvel": sim._cvel[:, lay.bodies].copy(), "xpos": state.body_pos,
           "com": sim._com[:, lay.root_bodies].copy()}
    yield state, ref, nxt, env, raw
    sim.close()


def _ctx(state, ref, env):
    return {"body_pos": state.body_pos, "body_quat": state.body_quat,
            "body_vel": state.body_vel, "body_angvel": state.body_angvel,
            "ref_pos": ref["body_pos"], "ref_quat": ref["body_quat"],
            "ref_vel": ref["body_vel"], "ref_angvel": ref["body_angvel"],
            "torque": env.kp * (env.targets - state.dof_pos) - env.kd * state.dof_vel,
            "dof_vel": state.dof_vel}


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_observations_agree_on_numpy_and_torch(states, dtype):
    state, _, nxt, _, _ = states
    args = (state.body_pos, state.body_quat, state.body_vel, state.body_angvel)
    refs = (nxt["body_pos"], nxt["body_quat"], nxt["body_vel"], nxt["body_angvel"])
    for name, fn, inputs in [
            ("proprioception", ob.proprioception, args + (state.contact_force,)),
            ("imitation_goal", ob.imitation_goal, args + refs),
            ("proprioception_by_quaternions", ob.proprioception_by_quaternions,
             args + (state.contact_force,)),
            ("imitation_goal_by_quaternions", ob.imitation_goal_by_quaternions, args + refs)]:
        want = fn(*inputs)
        assert isinstance(want, np.ndarray) and np.isfinite(want).all()
        assert_same(fn(*[to_torch(a, dtype) for a in inputs]), want, dtype, name)
    q = state.body_quat[:, 0]
    assert_same(ob.heading_inverse(to_torch(q, dtype)), ob.heading_inverse(q), dtype,
                "heading_inverse")


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_imitation_reward_and_termination_agree_on_numpy_and_torch(states, dtype):
    state, ref, _, env, _ = states
    ctx = _ctx(state, ref, env)
    cfg = {k: TermConfig(weight=w) for k, w in
           {"body_pos": 0.5, "body_rot": 0.3, "body_vel": 0.1, "body_angvel": 0.1,
            "power": -1e-5}.items()}
    total, parts = combine(terms.REWARD_TERMS, cfg, ctx)
    t_total, t_parts = combine(terms.REWARD_TERMS, cfg, to_torch(ctx, dtype))
    assert set(t_parts) == set(parts)
    for name in parts:
        assert_same(t_parts[name], parts[name], dtype, name)
    assert_same(t_total, total, dtype, "total")
    far = terms.max_body_distance(state.body_pos, ref["body_pos"])
    assert far.max() > 0.01  # the random actions moved bodies off their references
    assert_same(terms.max_body_distance(to_torch(state.body_pos, dtype),
                                        to_torch(ref["body_pos"], dtype)), far, dtype, "far")
    angle = terms.body_angle_error(state.body_quat, ref["body_quat"])
    assert_same(terms.body_angle_error(to_torch(state.body_quat, dtype),
                                       to_torch(ref["body_quat"], dtype)), angle, dtype, "angle")


def test_rotations_and_body_velocities_agree_on_numpy_and_torch(states):
    state, ref, _, _, raw = states
    q, r = state.body_quat, ref["body_quat"]
    v = state.body_vel
    t = torch.float64
    for name, fn, inputs in [("quat_mul", rot.quat_mul, (q, r)),
                             ("quat_rotate", rot.quat_rotate, (q, v)),
                             ("quat_rotate_broadcast", rot.quat_rotate, (q[:, :1], v)),
                             ("quat_conj", rot.quat_conj, (q,)),
                             ("quat_normalize", rot.quat_normalize, (2.0 * q,)),
                             ("quat_to_matrix", rot.quat_to_matrix, (q,)),
                             ("quat_to_axis_angle", rot.quat_to_axis_angle,
                              (rot.quat_mul(r, rot.quat_conj(q)),)),
                             ("axis_angle_to_quat", rot.axis_angle_to_quat,
                              (state.body_angvel * 0.01,))]:
        assert_same(fn(*[to_torch(a) for a in inputs]), fn(*inputs), t, name)
    vel, ang = body_velocity_w(raw["cvel"], raw["xpos"], raw["com"])
    np.testing.assert_array_equal(vel, state.body_vel)  # the C backend's own computation
    t_vel, t_ang = body_velocity_w(*(to_torch(raw[k]) for k in ("cvel", "xpos", "com")))
    assert_same(t_vel, vel, t, "body_vel")
    assert_same(t_ang, ang, t, "body_angvel")


def test_a_torch_term_keeps_its_device_and_dtype():
    """No silent host round trip: a float32 tensor in gives a float32 tensor on the same
    device, and NumPy in gives NumPy out."""
    x = torch.zeros(2, 3, 3, device=DEVICE)
    ctx = {"body_pos": x, "ref_pos": x + 0.1}
    out = terms.body_pos(ctx)
    assert out.device == x.device and out.dtype == torch.float32
    assert torch.allclose(out.cpu(), torch.full((2,), float(np.exp(-100 * 0.01))))
    assert isinstance(terms.body_pos({k: v.cpu().numpy() for k, v in ctx.items()}), np.ndarray)


def test_the_c_backends_torch_state_is_its_state_as_tensors():
    sim = CpuSimulator(build_model(), 2, num_threads=1)
    sim.set_targets(torch.zeros(2, sim.nu))  # torch targets on the host path
    sim.step()
    host, dev = sim.state(), sim.torch_state()
    assert sim.torch_device == torch.device("cpu") and sim.torch_dtype == torch.float64
    for name in ("body_pos", "body_quat", "body_vel", "dof_pos", "contact_force", "time"):
        assert torch.equal(getattr(dev, name), torch.from_numpy(getattr(host, name))), name
    before = dev.qpos.clone()
    sim.step()
    assert torch.equal(dev.qpos, before)  # the caller's copy
    sim.close()


def _rollout(mini_library, steps=60, **cfg):
    """Observations, rewards and dones of 8 envs under fixed random residual actions."""
    lib = MotionLibrary.load(mini_library)
    sim = CpuSimulator(build_model(), 8, num_threads=1)
    env = ImitationEnv(ImitationConfig(num_envs=8, residual_actions=True,
                                       velocity_feedforward=True, **cfg),
                       lib, sim, np.random.default_rng(0))
    kinds = set()  # what the env's resets hand the simulator
    reset = sim.reset

    def recorded(ids, qpos, qvel):
        kinds.add((type(qpos).__name__, type(qvel).__name__))
        reset(ids, qpos, qvel)

    sim.reset = recorded
    gen = torch.Generator().manual_seed(0)
    obs, rew, done = [env.reset()], [], []
    for _ in range(steps):
        o, r, te, tr, info = env.step(0.5 * torch.randn(8, env.act_dim, generator=gen))
        obs.append(o)
        rew.append(r)
        done.append(te | tr)
        assert o.device == r.device == te.device == env.device
        assert info["final_obs"].device == env.device
    snapshot = env.state_dict()
    sim.close()
    expected = ("Tensor", "Tensor") if cfg.get("device_resident") else ("ndarray", "ndarray")
    assert kinds == {expected}  # device-resident resets never leave the device
    return torch.stack(obs), torch.stack(rew), torch.stack(done), snapshot


@pytest.mark.parametrize("noise", [0.0, 0.1])
def test_device_resident_imitation_steps_as_the_host_path(mini_library, noise):
    """``device_resident``: the state read as torch tensors, the reference, observations,
    rewards, terminations, PD targets and the resets' states in torch; on the C backend (CPU
    tensors, float64) the same rollout as the NumPy path, resets (with their pose noise, drawn
    from the same generator) included, and checkpoints in the same format."""
    host = _rollout(mini_library, reset_pose_noise=noise)
    dev = _rollout(mini_library, device_resident=True, reset_pose_noise=noise)
    assert int(host[2].sum()) > 50  # many episodes ended and were reset on the way
    torch.testing.assert_close(dev[0], host[0], rtol=0, atol=1e-6)
    torch.testing.assert_close(dev[1], host[1], rtol=0, atol=1e-6)
    assert torch.equal(dev[2], host[2])
    assert set(dev[3]) == set(host[3])
    for key in host[3]:
        torch.testing.assert_close(dev[3][key], host[3][key], rtol=0, atol=1e-9)


def test_a_swapped_reference_reaches_the_device(mini_library):
    """DAgger's reference noise replaces ``env._ref`` (``pdc.train.prior``): the resident env
    must track the new reference, as the host path does."""
    lib = MotionLibrary.load(mini_library)
    rewards = {}
    for resident in (False, True):
        sim = CpuSimulator(build_model(), 2, num_threads=1)
        env = ImitationEnv(ImitationConfig(num_envs=2, device_resident=resident), lib, sim,
                           np.random.default_rng(0))
        env.reset()
        env.step(torch.zeros(2, env.act_dim))
        env._ref = {k: v + 0.05 if k == "body_pos" else v for k, v in env._ref.items()}
        rewards[resident] = env.step(torch.zeros(2, env.act_dim))[1]
        sim.close()
    torch.testing.assert_close(rewards[True], rewards[False], rtol=0, atol=1e-6)
