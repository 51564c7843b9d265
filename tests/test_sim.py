"""The batched simulator (pdc/sim): state shapes, exact resets, held PD targets, determinism
across thread counts, instability handling, body velocities and hand contact forces."""

import mujoco
import numpy as np
import pytest
import torch

from pdc.data import rotations as rot
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import HumanoidConfig, build_model, build_spec
from pdc.sim import CpuSimulator, SimState, free_qvel_from_world, free_qvel_to_world


@pytest.fixture(scope="module")
def model():
    return build_model()


def random_states(model, num: int, rng: np.random.Generator, speed: float = 1.0,
                  lift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """[num, nq], [num, nv]: hinge angles inside their ranges, a random upright-ish root
    orientation, root ``lift`` metres above its default height, random velocities."""
    qpos = np.tile(model.qpos0, (num, 1))
    lo, hi = model.jnt_range[1:].T
    qpos[:, 7:] = lo + (hi - lo) * rng.uniform(0.3, 0.7, size=(num, lo.size))
    qpos[:, :2] += rng.uniform(-1, 1, size=(num, 2))
    qpos[:, 2] += lift
    aa = rng.normal(scale=0.3, size=(num, 3))
    qpos[:, 3:7] = rot.axis_angle_to_quat(aa)
    qvel = rng.normal(scale=speed, size=(num, model.nv))
    return qpos, qvel


def mid_targets(model, num: int, rng: np.random.Generator) -> np.ndarray:
    lo, hi = model.actuator_ctrlrange.T
    return lo + (hi - lo) * rng.uniform(0.4, 0.6, size=(num, model.nu))


def test_state_shapes_after_construction_and_step(model):
    sim = CpuSimulator(model, 3, num_threads=2)
    for s in (sim.state(), (sim.step(), sim.state())[1]):
        assert isinstance(s, SimState) and s.num_envs == 3
        shapes = {"body_pos": (3, 52, 3), "body_quat": (3, 52, 4), "body_vel": (3, 52, 3),
                  "body_angvel": (3, 52, 3), "dof_pos": (3, 153), "dof_vel": (3, 153),
                  "contact_force": (3, 30, 3), "qpos": (3, model.nq), "qvel": (3, model.nv),
                  "time": (3,)}
        for name, shape in shapes.items():
            value = getattr(s, name)
            assert value.shape == shape and value.dtype == np.float64, name
            assert np.isfinite(value).all(), name
    assert np.allclose(s.time, 4 / 120) and sim.dt == pytest.approx(1 / 30)
    assert sim.humanoid_qpos_slice == slice(0, 160) and sim.humanoid_qvel_slice == slice(0, 159)
    assert (sim.nq, sim.nv, sim.nu) == (160, 159, 153)
    kp, kd = sim.pd_gains
    assert kp.shape == kd.shape == (153,) and (kp > 0).all() and (kd > 0).all()
    np.testing.assert_array_equal(sim.ctrl_range, model.actuator_ctrlrange)
    np.testing.assert_allclose(np.linalg.norm(s.body_quat, axis=-1), 1.0, atol=1e-12)
    s.qpos[:] = 0.0  # a copy: the simulator is unaffected
    assert sim.state().qpos[0, 3] != 0.0


def test_reset_puts_envs_exactly_at_given_states(model):
    rng = np.random.default_rng(0)
    sim = CpuSimulator(model, 3, num_threads=2)
    sim.step()
    before = sim.state()
    qpos, qvel = random_states(model, 2, rng)
    sim.reset(np.array([2, 0]), qpos, qvel)  # any order
    s = sim.state()
    data = mujoco.MjData(model)
    for row, env in enumerate([2, 0]):
        assert np.array_equal(s.qpos[env], qpos[row]) and np.array_equal(s.qvel[env], qvel[row])
        assert s.time[env] == 0.0
        data.qpos[:], data.qvel[:] = qpos[row], qvel[row]
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(s.body_pos[env], data.xpos[1:], atol=1e-12)
        np.testing.assert_allclose(s.body_quat[env], data.xquat[1:], atol=1e-12)
        vel = np.zeros(6)
        for b in range(52):
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, b + 1, vel, 0)
            np.testing.assert_allclose(s.body_angvel[env, b], vel[:3], atol=1e-10)
            np.testing.assert_allclose(s.body_vel[env, b], vel[3:], atol=1e-10)
        np.testing.assert_array_equal(s.dof_pos[env], qpos[row, 7:])
    for name in ("qpos", "qvel", "body_pos", "time"):  # env 1 untouched
        assert np.array_equal(getattr(s, name)[1], getattr(before, name)[1])
    with pytest.raises(ValueError):
        sim.reset(np.array([0, 0]), np.tile(qpos[:1], (2, 1)), np.tile(qvel[:1], (2, 1)))
    with pytest.raises(ValueError):
        sim.reset(np.array([0]), qpos[:1, :-1], qvel[:1])
    # torch tensors (a device-resident task's) put the envs at the same states
    sim.reset(torch.tensor([2, 0]), torch.from_numpy(qpos[::-1].copy()),
              torch.from_numpy(qvel[::-1].copy()))
    t = sim.state()
    assert np.array_equal(t.qpos[[0, 2]], qpos) and np.array_equal(t.qvel[[0, 2]], qvel)


def test_pd_targets_are_held_across_steps():
    """Welded root: an elbow target of +0.8 / -0.8 rad pulls the joint there and stays."""
    model = build_model(HumanoidConfig(fixed_root=True))
    sim = CpuSimulator(model, 2, substeps=4, num_threads=2)
    assert not sim.layout.has_root and sim.humanoid_qpos_slice == slice(0, 153)
    elbow = [i for i in range(model.nu) if model.actuator(i).name == "L_Elbow_z"][0]
    targets = np.zeros((2, model.nu))
    targets[:, elbow] = [0.8, -0.8]
    sim.set_targets(targets)
    angle = [sim.state().dof_pos[:, elbow]]
    for _ in range(30):  # one second
        assert not sim.step().any()
        angle.append(sim.state().dof_pos[:, elbow])
    angle = np.array(angle)
    assert angle[1, 0] > 0 > angle[1, 1]  # moving the right way after one step
    np.testing.assert_allclose(angle[-1], [0.8, -0.8], atol=0.1)
    assert np.abs(np.diff(angle[-5:], axis=0)).max() < 0.02  # settled: the target stayed


def run(sim, qpos, qvel, targets, steps):
    sim.reset(np.arange(sim.num_envs), qpos, qvel)
    sim.set_targets(targets)
    out = []
    for _ in range(steps):
        sim.step()
        out.append(sim.state())
    return out


def test_deterministic_across_runs_and_thread_counts(model):
    rng = np.random.default_rng(1)
    qpos, qvel = random_states(model, 4, rng)
    targets = mid_targets(model, 4, rng)
    one = CpuSimulator(model, 4, num_threads=1)
    two = CpuSimulator(model, 4, num_threads=2)
    runs = [run(one, qpos, qvel, targets, 8), run(two, qpos, qvel, targets, 8),
            run(two, qpos, qvel, targets, 8)]  # the second run from the same reset
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            for name in SimState.__dataclass_fields__:
                assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize("fault", ["nan_qpos", "huge_qvel", "huge_qvel_no_limit", "nan_target"])
def test_unstable_env_is_reset_and_counted_others_unchanged(model, fault, tmp_path,
                                                           monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    rng = np.random.default_rng(2)
    qpos, qvel = random_states(model, 3, rng, speed=0.3)
    targets = mid_targets(model, 3, rng)
    limit = np.inf if fault == "huge_qvel_no_limit" else 1e3
    ref = CpuSimulator(model, 3, num_threads=2, max_qvel=limit)
    sim = CpuSimulator(model, 3, num_threads=2, max_qvel=limit)
    bad_qpos, bad_qvel, bad_targets = qpos.copy(), qvel.copy(), targets.copy()
    if fault == "nan_qpos":
        bad_qpos[1, 9] = np.nan
    elif fault == "nan_target":
        bad_targets[1, 5] = np.nan
    else:
        bad_qvel[1, 20] = 1e10
    for s, (q, v, t) in ((ref, (qpos, qvel, targets)), (sim, (bad_qpos, bad_qvel, bad_targets))):
        s.reset(np.arange(3), q, v)
        s.set_targets(t)
    mask = sim.step()
    assert not ref.step().any()
    assert mask.tolist() == [False, True, False] and sim.num_unstable == 1
    got, want = sim.state(), ref.state()
    np.testing.assert_array_equal(got.qpos[1], model.qpos0)  # back at the default state
    assert not got.qvel[1].any() and got.time[1] == 0.0
    for name in SimState.__dataclass_fields__:
        for env in (0, 2):
            assert np.array_equal(getattr(got, name)[env], getattr(want, name)[env]), name
    if fault != "nan_target":
        assert not sim.step().any() and sim.num_unstable == 1  # runs on from the default


def test_body_velocities_match_finite_differences(model):
    """body_vel / body_angvel at a state vs. central differences of body_pos / body_quat at
    the states reached by moving along qvel for +-eps (mj_integratePos)."""
    rng = np.random.default_rng(3)
    qpos, qvel = random_states(model, 2, rng, speed=2.0)
    sim = CpuSimulator(model, 2, num_threads=2)
    sim.reset(np.arange(2), qpos, qvel)
    s = sim.state()
    eps = 1e-6
    shifted = []
    for sign in (1.0, -1.0):
        q = qpos.copy()
        for i in range(2):
            mujoco.mj_integratePos(model, q[i], qvel[i], sign * eps)
        sim.reset(np.arange(2), q, qvel)
        shifted.append(sim.state())
    plus, minus = shifted
    fd_vel = (plus.body_pos - minus.body_pos) / (2 * eps)
    fd_ang = rot.quat_to_axis_angle(rot.quat_mul(plus.body_quat, rot.quat_conj(minus.body_quat)))
    fd_ang /= 2 * eps
    assert np.abs(s.body_vel).max() > 1.0  # a meaningful test
    np.testing.assert_allclose(s.body_vel, fd_vel, atol=1e-6)
    np.testing.assert_allclose(s.body_angvel, fd_ang, atol=1e-6)
    # the free joint's convention: linear velocity world, angular velocity body frame
    lin_w, ang_w = free_qvel_to_world(s.body_quat[:, 0], s.qvel[:, :6])
    np.testing.assert_allclose(s.body_vel[:, 0], lin_w, atol=1e-12)
    np.testing.assert_allclose(s.body_angvel[:, 0], ang_w, atol=1e-12)
    np.testing.assert_allclose(free_qvel_from_world(s.body_quat[:, 0], lin_w, ang_w),
                               s.qvel[:, :6], atol=1e-12)


def test_hand_contact_force_under_a_weight():
    """A model with more than the humanoid (a free box after it in qpos): a 0.5 kg box resting
    on the right index fingertip shows in that body's sensor only, pushing up (world +z)."""
    spec = build_spec(HumanoidConfig(fixed_root=True))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    tip = data.xpos[model.body("R_Index3").id]
    box = spec.worldbody.add_body(name="weight", pos=tip + [0, -0.01, 0.04])
    box.add_freejoint()
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01], mass=0.5)
    model = spec.compile()
    sim = CpuSimulator(model, 2, num_threads=2)
    assert sim.nq == 153 + 7 and sim.humanoid_qpos_slice == slice(0, 153)
    assert not np.abs(sim.state().contact_force).any()
    for _ in range(8):
        assert not sim.step().any()
    force = sim.state().contact_force
    index3 = (sk.HAND_BODIES_L + sk.HAND_BODIES_R).index("R_Index3")
    assert (np.linalg.norm(force[:, index3], axis=-1) > 1.0).all()
    assert (force[:, index3, 2] > 0).all()
    assert np.abs(np.delete(force, index3, axis=1)).max() < 1e-9


def test_sleep_is_set_on_a_copy_of_the_model_and_only_the_cpu_backend_takes_it(model):
    """``sleep`` turns MuJoCo's flag on or off in a copy (the caller's model keeps its own);
    a humanoid alone never sleeps; the Warp backend refuses sleep before it loads Warp."""
    from pdc.sim.factory import make_simulator
    flag = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    before = model.opt.enableflags
    sim = CpuSimulator(model, 2, num_threads=1, sleep=True)
    assert sim.sleep and model.opt.enableflags == before and not before & flag
    for _ in range(3):
        sim.step()
    assert sim.asleep().shape == (2, model.ntree) and not sim.asleep().any()
    assert not CpuSimulator(model, 1, num_threads=1).sleep
    assert make_simulator("cpu", model, 1, num_threads=1, sleep=True).sleep
    with pytest.raises(ValueError, match="sleep is a cpu-backend option"):
        make_simulator("warp", model, 1, sleep=True)
