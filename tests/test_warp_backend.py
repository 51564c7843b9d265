"""The backend switch (pdc.sim.factory, pdc.vision.factory) and the MuJoCo Warp backend, run on
``WARP_DEVICE`` (Warp's CPU device here; a GPU where there is one) against the MuJoCo C
backend: one step and one render agree within the
tolerances of docs/gpu_backend.md. The Warp tests skip when the ``warp`` extra is not installed;
the switch's errors are checked always."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (the OpenGL comparison)

import sys

import mujoco
import numpy as np
import pytest
import torch

from pdc.humanoid.builder import CAMERA_NAMES, build_model
from pdc.sim import make_simulator
from pdc.vision import make_render_pool

# |warp - C| after one policy step (4 substeps) from a state with both feet in contact;
# measured maxima about 30x below these (docs/gpu_backend.md)
STEP_TOL = {"qpos": 2e-5, "body_pos": 2e-5, "body_quat": 2e-5, "dof_pos": 2e-5,
            "qvel": 5e-4, "dof_vel": 5e-4, "body_vel": 5e-4, "body_angvel": 5e-4,
            "contact_force": 0.1}  # rad, m, m/s, rad/s, N (hand contact forces here: ~60 N)


# the Warp device under test: PDC_TEST_DEVICE (e.g. "cuda:0"), else the first GPU torch sees,
# else Warp's CPU device; the same tests then check the CUDA path on a GPU machine
WARP_DEVICE = os.environ.get("PDC_TEST_DEVICE") or ("cuda:0" if torch.cuda.is_available()
                                                    else "cpu")


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def mjw():
    return pytest.importorskip(
        "mujoco_warp", reason="by design: the MuJoCo Warp backend is an optional extra that "
        "`make test` and CI do not install; `make test-warp` installs it and runs these tests")


# ---------------------------------------------------------------- the switch (always runs)
def test_unknown_backend_names_the_choices(model):
    with pytest.raises(ValueError, match=r"unknown simulation backend 'gpu'.*'cpu', 'warp'"):
        make_simulator("gpu", model, 2)
    with pytest.raises(ValueError, match=r"unknown render backend 'gl'.*'cpu', 'warp'"):
        make_render_pool("gl", model, ["head_cam"], 8, 8)
    with pytest.raises(ValueError, match="CPU only"):
        make_simulator("cpu", model, 2, device="cuda:0")


def test_cpu_backend_is_the_c_simulator(model):
    from pdc.sim import CpuSimulator
    sim = make_simulator("cpu", model, 2, substeps=2, num_threads=1)
    assert isinstance(sim, CpuSimulator) and sim.num_threads == 1 and sim.substeps == 2


def test_warp_missing_names_the_extra(model, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)  # import fails as if not installed
    with pytest.raises(ImportError, match=r"pip install -e \.\[warp\]"):
        make_simulator("warp", model, 2)
    with pytest.raises(ImportError, match=r"pip install -e \.\[warp\]"):
        make_render_pool("warp", model, ["head_cam"], 8, 8)


# ---------------------------------------------------------------- physics
def contact_states(model, rng):
    """2 envs with both feet pressed 2 mm into the floor (contacts found by both backends;
    at the default pose the soles touch at distance -4e-17, which float32 rounds to no
    contact): standing still, and with perturbed hinges and random velocities."""
    qpos = np.tile(model.qpos0, (2, 1))
    qvel = np.zeros((2, model.nv))
    qpos[:, 2] -= 0.002
    qpos[1, 7:] += rng.uniform(-0.2, 0.2, model.nq - 7)
    qvel[1, 6:] = rng.normal(0.0, 0.5, model.nv - 6)
    qvel[1, :3] = [0.3, 0.0, -0.2]
    lo, hi = model.actuator_ctrlrange.T
    targets = np.clip(qpos[:, 7:] + rng.normal(0.0, 0.1, (2, model.nu)), lo, hi)
    return qpos, qvel, targets


def test_one_step_matches_the_c_backend(model, mjw):
    qpos, qvel, targets = contact_states(model, np.random.default_rng(0))
    cpu = make_simulator("cpu", model, 2, num_threads=1)
    warp = make_simulator("warp", model, 2, device=WARP_DEVICE)
    assert (warp.dt, warp.nq, warp.nv, warp.nu) == (cpu.dt, cpu.nq, cpu.nv, cpu.nu)
    np.testing.assert_array_equal(warp.ctrl_range, cpu.ctrl_range)
    for sim in (cpu, warp):
        sim.reset(np.arange(2), qpos, qvel)
        sim.set_targets(targets)
    a, b = cpu.state(), warp.state()
    np.testing.assert_allclose(b.qpos, qpos, atol=1e-6)  # float32 storage of the reset state
    np.testing.assert_allclose(b.contact_force, a.contact_force, atol=STEP_TOL["contact_force"])
    assert not cpu.step().any() and not warp.step().any()
    a, b = cpu.state(), warp.state()
    for name, tol in STEP_TOL.items():
        x, y = getattr(a, name), getattr(b, name)
        assert y.dtype == np.float64 and y.shape == x.shape, name
        np.testing.assert_allclose(y, x, rtol=0, atol=tol, err_msg=name)
    np.testing.assert_allclose(b.time, a.time, atol=1e-12)
    assert np.abs(b.qpos - qpos).max() > 1e-4  # it moved
    warp.close()


def test_unstable_env_is_reset_and_counted(model, mjw):
    qpos, qvel, targets = contact_states(model, np.random.default_rng(1))
    ref = make_simulator("warp", model, 2, device=WARP_DEVICE)
    sim = make_simulator("warp", model, 2, device=WARP_DEVICE)
    for s in (ref, sim):
        s.reset(np.arange(2), qpos, qvel)
    ref.set_targets(targets)
    targets[1, 3] = np.nan  # MuJoCo C: mjWARN_BADCTRL; Warp would clamp it silently
    sim.set_targets(targets)
    assert not ref.step().any()
    np.testing.assert_array_equal(sim.step(), [False, True])
    s = sim.state()
    assert sim.num_unstable == 1 and s.time[1] == 0.0 and s.time[0] > 0
    np.testing.assert_allclose(s.qpos[1], model.qpos0, atol=1e-6)
    np.testing.assert_array_equal(s.qpos[0], ref.state().qpos[0])  # env 0 untouched
    np.testing.assert_array_equal(s.contact_force[0], ref.state().contact_force[0])
    bad_q = qpos[:1].copy()
    bad_q[0, 9] = np.inf  # a bad state given to reset is replaced and reported next step
    sim.set_targets(np.nan_to_num(targets))
    sim.reset([0], bad_q, qvel[:1])
    np.testing.assert_allclose(sim.state().qpos[0], model.qpos0, atol=1e-6)
    np.testing.assert_array_equal(sim.step(), [True, False])
    assert sim.num_unstable == 2


def test_a_reset_from_device_tensors_equals_one_from_host_arrays(model, mjw):
    """``reset`` with torch tensors on the Warp device (a device-resident task's resets) puts
    the worlds where the same rows from NumPy do, in any order, PD targets kept, and a bad row
    is replaced by the default state and reported by the next step, as from the host."""
    qpos, qvel, targets = contact_states(model, np.random.default_rng(2))
    sims = [make_simulator("warp", model, 2, device=WARP_DEVICE) for _ in range(2)]
    dev = sims[1].torch_device
    bad_q = qpos.copy()
    bad_q[0, 9] = np.inf
    for sim in sims:
        sim.set_targets(targets)
    sims[0].reset(np.array([1, 0]), bad_q[::-1], qvel[::-1])
    sims[1].reset(torch.tensor([1, 0]), torch.as_tensor(bad_q[::-1].copy(), device=dev),
                  torch.as_tensor(qvel[::-1].copy(), device=dev))
    a, b = sims[0].state(), sims[1].state()
    for name in ("qpos", "qvel", "body_pos", "sensordata", "time"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    np.testing.assert_allclose(b.qpos[0], model.qpos0, atol=1e-6)  # the bad row
    np.testing.assert_allclose(b.qpos[1], qpos[1], atol=1e-6)
    for sim in sims:
        np.testing.assert_array_equal(sim.step(), [True, False])  # reported, targets kept
    np.testing.assert_array_equal(sims[1].state().qpos, sims[0].state().qpos)
    for sim in sims:
        sim.close()


# ---------------------------------------------------------------- rendering
def looking_down(model, rng) -> np.ndarray:
    """[2, nq]: head pitched down so the cameras see the chest, arms and floor; env 1 with
    random hinge offsets."""
    q = np.tile(model.qpos0, (2, 1))
    for joint, angle in (("Neck_y", 0.6), ("Head_y", 0.5), ("L_Elbow_z", -1.2),
                         ("R_Elbow_z", 1.2)):
        q[:, model.joint(joint).qposadr[0]] = angle
    q[1, 7:] += rng.uniform(-0.3, 0.3, model.nq - 7)
    return q


def test_one_render_matches_opengl(model, mjw):
    qpos = looking_down(model, np.random.default_rng(0))
    w, h = 48, 40
    kw = dict(depth=True, segmentation=True)
    with make_render_pool("warp", model, CAMERA_NAMES, w, h, device=WARP_DEVICE, **kw) as pool:
        a = pool.render(qpos)
    assert a["rgb"].shape == (2, 3, h, w, 3) and a["rgb"].dtype == np.uint8
    assert a["depth"].dtype == np.float32 and a["seg"].dtype == np.int32
    try:
        gl = make_render_pool("cpu", model, CAMERA_NAMES, w, h, **kw)
    except (ImportError, RuntimeError, AttributeError, OSError, mujoco.FatalError) as e:
        pytest.skip(f"no OpenGL backend ({os.environ.get('MUJOCO_GL')}) to compare with: {e}")
    with gl:
        b = gl.render(qpos)
    assert len(np.unique(b["seg"])) > 5  # floor and several body geoms in view
    assert (a["seg"] == b["seg"]).mean() > 0.99  # edges may differ (tessellation)
    hit = (a["seg"] == b["seg"]) & (b["seg"] >= 0)
    err = np.abs(a["depth"] - b["depth"])[hit]
    assert np.median(err) < 1e-4 and np.percentile(err, 99) < 0.01 and err.max() < 0.05
    far = model.vis.map.zfar * model.stat.extent
    np.testing.assert_allclose(a["depth"][a["seg"] < 0], far, rtol=1e-6)
    diff = np.abs(a["rgb"].astype(int) - b["rgb"].astype(int))
    assert diff.mean() < 3 and (diff.max(-1) > 16).mean() < 0.03  # lighting, edges


def test_the_sim_backend_param_picks_the_backend(mjw, mini_library):
    """``train_imitator.sim_backend: warp`` gives the stage's env a Warp simulator that steps;
    an unknown name fails when the env is built."""
    from pdc.config import from_dict
    from pdc.data.motionlib import MotionLibrary
    from pdc.sim.warp import WarpSimulator
    from pdc.train.imitator import TrainImitatorConfig, make_env
    library = MotionLibrary.load(mini_library)
    cfg = from_dict(TrainImitatorConfig, {"num_envs": 2, "sim_backend": "warp",
                                          "sim_device": WARP_DEVICE})
    env = make_env(cfg, library)
    try:
        assert isinstance(env.sim, WarpSimulator)
        obs = env.reset()
        obs, reward, *_ = env.step(torch.zeros(2, env.act_dim))
        assert torch.isfinite(obs).all() and torch.isfinite(reward).all()
    finally:
        env.sim.close()
    with pytest.raises(ValueError, match="unknown simulation backend 'gpu'"):
        make_env(from_dict(TrainImitatorConfig, {"num_envs": 1, "sim_backend": "gpu"}), library)


# ---------------------------------------------------------------- the torch interface (issue 20)
def test_torch_state_and_torch_targets_match_the_host_path(model, mjw):
    """``torch_state`` (device arrays read through ``wp.to_torch``) equals ``state()`` to
    float32 rounding, on the Warp device, and stays a copy; torch PD targets on the device step
    the worlds exactly as the same targets from NumPy do."""
    rng = np.random.default_rng(0)
    qpos, qvel, targets = contact_states(model, rng)
    sims = [make_simulator("warp", model, 2, device=WARP_DEVICE) for _ in range(2)]
    for sim in sims:
        sim.reset(np.arange(2), qpos, qvel)
    sims[0].set_targets(targets)
    sims[1].set_targets(torch.as_tensor(targets, dtype=torch.float32,
                                        device=sims[1].torch_device))
    for sim in sims:
        assert not sim.step().any()
    host, dev = sims[0].state(), sims[1].torch_state()
    for name in ("body_pos", "body_quat", "body_vel", "body_angvel", "dof_pos", "dof_vel",
                 "contact_force", "qpos", "qvel", "sensordata", "time"):
        t = getattr(dev, name)
        assert isinstance(t, torch.Tensor) and t.device == sims[1].torch_device, name
        np.testing.assert_allclose(t.double().cpu().numpy(), getattr(host, name), rtol=1e-5,
                                   atol=1e-5, err_msg=name)
    before = dev.body_pos.clone()
    sims[1].step()
    assert torch.equal(dev.body_pos, before)  # a copy: the next step left it alone
    bad = torch.full((2, model.nu), float("nan"), device=sims[1].torch_device)
    sims[1].set_targets(bad)
    assert sims[1].step().all()  # NaN targets on the device flag the worlds, as from NumPy
    with pytest.raises(ValueError, match="targets must be"):
        sims[1].set_targets(torch.zeros(3, model.nu, device=sims[1].torch_device))


def test_device_resident_imitation_on_warp_trains_and_steps_as_the_host_path(mjw, mini_library,
                                                                           tmp_path):
    """``env.device_resident`` on the Warp backend: each step reads the worlds through
    ``torch_state`` and returns tensors on the Warp device, with the rewards of the host path
    (the same Warp worlds read through ``state()``) to float32 rounding; ``train_imitator``
    trains on that device and writes its model."""
    from pdc.config import from_dict
    from pdc.data.motionlib import MotionLibrary
    from pdc.train.imitator import ImitatorPaths, TrainImitatorConfig, make_env, train_imitator
    library = MotionLibrary.load(mini_library)
    rewards = {}
    for resident in (False, True):
        cfg = from_dict(TrainImitatorConfig, {
            "num_envs": 2, "sim_backend": "warp", "sim_device": WARP_DEVICE,
            "env": {"residual_actions": True, "device_resident": resident}})
        env = make_env(cfg, library)
        try:
            env.reset()
            gen = torch.Generator().manual_seed(0)
            out = []
            for _ in range(5):
                _, reward, term, _, _ = env.step(0.2 * torch.randn(2, env.act_dim,
                                                                   generator=gen))
                assert reward.device == term.device == env.device
                out.append(reward)
            rewards[resident] = torch.stack(out)
            assert env.device == (env.sim.torch_device if resident else torch.device("cpu"))
        finally:
            env.sim.close()
    torch.testing.assert_close(rewards[True], rewards[False], rtol=1e-4, atol=1e-4)
    cfg = {"num_envs": 2, "sim_backend": "warp", "sim_device": WARP_DEVICE,
           "env": {"residual_actions": True, "device_resident": True},
           "ppo": {"horizon": 4, "minibatches": 1, "epochs": 1},
           "runner": {"iterations": 2, "save_every": 2, "progress": False}}
    paths = ImitatorPaths(motions=mini_library, checkpoints=tmp_path / "ckpt",
                          model_dir=tmp_path / "model", metrics=tmp_path / "metrics.json",
                          plots=tmp_path / "train.csv")
    train_imitator(from_dict(TrainImitatorConfig, cfg), paths)
    assert (tmp_path / "model" / "policy.pt").exists()
    assert (tmp_path / "ckpt" / "ckpt_000002.pt").exists()
