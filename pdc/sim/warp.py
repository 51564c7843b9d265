"""MuJoCo Warp backend: every env is one world of one batched ``mujoco_warp`` Data; see
docs/gpu_backend.md.

Needs the optional extra (``pip install -e .[warp]``). Runs on a CUDA GPU when there is one and
on Warp's CPU device otherwise (correct but slow there: Warp's CPU kernels run on one thread,
so the CPU device is for tests, the C backend is the one to train with on a CPU).

A ``step()`` is ``substeps`` calls of ``mjw.step`` on all worlds (one CUDA graph on a GPU), then
kinematics, ``com_pos`` and ``com_vel`` at the new state so that body poses and velocities
describe the state returned, as the C backend does. MuJoCo Warp computes in float32: states
agree with the C backend to about 1e-5 after one step (docs/gpu_backend.md has the measured
tolerances) and trajectories drift apart over time like any two float implementations.
``state()`` gives float64 host copies; ``torch_state()`` float32 torch tensors on the Warp
device, gathered from the device arrays (``wp.to_torch``, no host copy), and ``set_targets``
copies a torch tensor into the controls on the device; ``time`` is counted on the host in
float64. The per-step stability check reads qpos and qvel on the device and brings back one
bool per world.
"""

from __future__ import annotations

import logging

import mujoco
import numpy as np
import torch

from pdc.sim.base import Simulator
from pdc.sim.frames import body_velocity_w
from pdc.sim.state import SimState

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install -e .[warp]"
MAX_CTRL = 1e10  # mjMAXVAL: |ctrl| beyond it (or NaN) is mjWARN_BADCTRL in MuJoCo C


def import_warp():
    """(warp, mujoco_warp), initialised; ImportError naming the extra when missing."""
    try:
        import warp as wp
        wp.config.log_level = wp.LOG_WARNING  # no banner, no per-module load lines
        import mujoco_warp as mjw
    except ImportError as err:
        raise ImportError(f"the warp backend needs MuJoCo Warp, an optional extra: "
                          f"`{INSTALL_HINT}` ({err})") from err
    wp.init()
    return wp, mjw


def default_device(wp) -> str:
    """"cuda:0" when Warp sees a CUDA device, else "cpu"."""
    return "cuda:0" if wp.is_cuda_available() else "cpu"


def capacity_overflows(mjw) -> int:
    """The ``mjw.OverflowType`` bits after which a world's result is wrong (constraints or
    contacts dropped for lack of room): such worlds count as unstable."""
    o = mjw.OverflowType
    return int(o.NEFC | o.NJMAX_NNZ | o.BROADPHASE | o.NARROWPHASE | o.CCD | o.HFIELD | o.NVMAX)


def overflow_names(mjw, bits: int) -> list[str]:
    return [f.name for f in mjw.OverflowType
            if f.value and not f.value & (f.value - 1) and bits & f.value]


def default_capacity(model: mujoco.MjModel, nconmax: int | None = None,
                     njmax: int | None = None) -> tuple[int, int]:
    """(contacts, constraint rows) to allocate per world. MuJoCo Warp's own guesses (48, 64
    for the humanoid) overflow as soon as both feet are down, so: 128 contacts, and rows for
    every contact at the model's largest condim plus every joint limit and equality."""
    nconmax = 128 if nconmax is None else int(nconmax)
    if njmax is None:
        condim = int(model.geom_condim.max()) if model.ngeom else 3
        elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        rows = condim if elliptic else max(1, 2 * (condim - 1))
        njmax = nconmax * rows + int(model.jnt_limited.sum()) + 6 * model.neq
    return nconmax, int(njmax)


class WarpSimulator(Simulator):
    """``num_envs`` worlds of ``model`` on Warp ``device`` (default: the first CUDA device,
    else the CPU). ``max_qvel``: as ``CpuSimulator``. ``nconmax`` / ``njmax``: contacts and
    constraint rows allocated per world (None: ``default_capacity``); running out flags the
    world unstable and logs which capacity overflowed. ``graph``: replay ``step`` as one CUDA
    graph (CUDA devices only; ignored on the CPU). ``primitive_box_box``: box-box contacts from
    the primitive collider, as MuJoCo C makes them (MuJoCo Warp's default, its convex CCD,
    finds fewer points on deep overlaps: 1 instead of 5 for two crossed feet, and the step
    then differs by a centimetre)."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, substeps: int = 4,
                 device: str | None = None, max_qvel: float = 1e3, nconmax: int | None = None,
                 njmax: int | None = None, graph: bool = True, primitive_box_box: bool = True):
        super().__init__(model, num_envs, substeps)
        wp, mjw = import_warp()
        self._wp, self._mjw = wp, mjw
        self.device = wp.get_device(device or default_device(wp))
        self.max_qvel = float(max_qvel)
        self._capacity = capacity_overflows(mjw)
        with wp.ScopedDevice(self.device):
            self._m = mjw.put_model(model)
            self._m.opt.warn_overflow = 0  # reported through the unstable mask and the log
            if primitive_box_box:  # the flag's only use in MuJoCo Warp: box-box collider
                self._m.opt.disableflags |= int(mjw.DisableBit.NATIVECCD)
            nconmax, njmax = default_capacity(model, nconmax, njmax)
            self._d = mjw.make_data(model, nworld=self.num_envs, nconmax=nconmax, njmax=njmax)
        self._time = np.zeros(self.num_envs)  # float64 host clock (Warp's d.time is float32)
        self._pending = np.zeros(self.num_envs, bool)  # found unstable at reset
        self._bad_ctrl = np.zeros(self.num_envs, bool)  # NaN / huge targets held
        self._graph, self._warm = None, False  # the first step runs eagerly (compiles kernels)
        self._use_graph = bool(graph) and self.device.is_cuda
        self.torch_device = torch.device(wp.device_to_torch(self.device))
        self.torch_dtype = torch.float32
        lay, dev = self.layout, self.torch_device
        self._index = {k: v if isinstance(v, slice) else torch.as_tensor(np.asarray(v),
                                                                          device=dev)
                       for k, v in (("bodies", lay.bodies), ("root_bodies", lay.root_bodies),
                                    ("dof_qpos", lay.dof_qpos), ("dof_qvel", lay.dof_qvel),
                                    ("sensordata", lay.sensordata))}
        self._qpos0 = self._on_device(self.qpos0)  # the default pose, once on the device
        self._reset_default(np.arange(self.num_envs))

    # -- the four verbs ---------------------------------------------------------------------

    def reset(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        ids, qpos, qvel = self._check_reset(env_ids, qpos, qvel, tensors=True)
        if not ids.size:
            return
        qpos, qvel = self._on_device(qpos), self._on_device(qvel)  # K rows over, if host
        bad = self._bad_state(qpos, qvel).cpu().numpy()  # [K] bool: the only host copy
        if bad.any():
            good = torch.from_numpy(np.flatnonzero(~bad)).to(self.torch_device)
            self._reset_rows(ids[~bad], qpos[good], qvel[good])
            self._pending[ids[bad]] = True
            self._reset_default(ids[bad])
        else:
            self._reset_rows(ids, qpos, qvel)

    def set_targets(self, targets) -> None:
        if isinstance(targets, torch.Tensor) and targets.device == self.torch_device:
            self._check_target_shape(targets.shape)
            t = targets.detach().to(torch.float32)
            self._bad_ctrl = (~(t.abs() <= MAX_CTRL).all(dim=1)).cpu().numpy()
            self._wp.to_torch(self._d.ctrl).copy_(t)
            return
        targets = self._check_targets(targets)
        # MuJoCo C flags NaN or huge ctrl (mjWARN_BADCTRL); MuJoCo Warp clamps them silently
        self._bad_ctrl = ~(np.abs(targets) <= MAX_CTRL).all(axis=1)
        self._d.ctrl.assign(targets.astype(np.float32))

    def step(self) -> np.ndarray:
        wp = self._wp
        with wp.ScopedDevice(self.device):
            if self._graph is not None:
                wp.capture_launch(self._graph)
            elif self._use_graph and self._warm:  # kernels compiled and loaded: capture
                with wp.ScopedCapture() as capture:
                    self._advance()
                self._graph = capture.graph
                wp.capture_launch(self._graph)
            else:
                self._advance()
                self._warm = True
            overflow = self._d.overflow.numpy()
            q, v = wp.to_torch(self._d.qpos), wp.to_torch(self._d.qvel)
            unfinite = (~torch.isfinite(q).all(dim=1) | ~(v.abs() <= self.max_qvel).all(dim=1))
            unfinite = unfinite.cpu().numpy()  # [N] bool: the only host copy of the step
        self._time += self.dt
        over = (overflow & self._capacity) != 0
        if over.any():
            names = overflow_names(self._mjw, int(np.bitwise_or.reduce(overflow[over])))
            log.warning("MuJoCo Warp capacity overflow (%s) in %d envs: raise nconmax / njmax",
                        ", ".join(names), int(over.sum()))
        bad = over | unfinite | self._pending | self._bad_ctrl
        self._pending[:] = False
        self._d.overflow.zero_()
        if bad.any():
            ids = np.flatnonzero(bad)
            log.debug("resetting %d unstable envs: %s", ids.size, ids[:8])
            self._reset_default(ids)
        self.num_unstable += int(bad.sum())
        return bad

    def state(self) -> SimState:
        lay, d = self.layout, self._d
        qpos = d.qpos.numpy().astype(np.float64)
        qvel = d.qvel.numpy().astype(np.float64)
        xpos = d.xpos.numpy().astype(np.float64)
        pos = xpos[:, lay.bodies]
        cvel = d.cvel.numpy().astype(np.float64)[:, lay.bodies]
        com = d.subtree_com.numpy().astype(np.float64)[:, lay.root_bodies]
        vel, angvel = body_velocity_w(cvel, pos, com)
        sensordata = d.sensordata.numpy().astype(np.float64)
        return SimState(
            body_pos=pos, body_quat=d.xquat.numpy().astype(np.float64)[:, lay.bodies],
            body_vel=vel, body_angvel=angvel,
            dof_pos=qpos[:, lay.dof_qpos].copy(), dof_vel=qvel[:, lay.dof_qvel].copy(),
            contact_force=sensordata[:, lay.sensordata].reshape(self.num_envs, -1, 3),
            qpos=qpos, qvel=qvel, sensordata=sensordata, time=self._time.copy())

    def torch_state(self) -> SimState:
        """The state as float32 torch tensors on the Warp device (``torch_device``), gathered
        from MuJoCo Warp's arrays there (``wp.to_torch`` shares their memory; the gathers and
        clones are device copies, so a later step does not change them)."""
        wp, d, i = self._wp, self._d, self._index

        def take(array, key):  # columns of a device array, as a copy (a slice is a view)
            t = wp.to_torch(array)
            return t[:, i[key]].clone() if isinstance(i[key], slice) else t[:, i[key]]

        with wp.ScopedDevice(self.device):
            qpos, qvel = wp.to_torch(d.qpos).clone(), wp.to_torch(d.qvel).clone()
            pos, quat = take(d.xpos, "bodies"), take(d.xquat, "bodies")
            cvel, com = take(d.cvel, "bodies"), take(d.subtree_com, "root_bodies")
            sensordata = wp.to_torch(d.sensordata).clone()
        vel, angvel = body_velocity_w(cvel, pos, com)
        return SimState(
            body_pos=pos, body_quat=quat, body_vel=vel, body_angvel=angvel,
            dof_pos=qpos[:, i["dof_qpos"]].clone(), dof_vel=qvel[:, i["dof_qvel"]].clone(),
            contact_force=sensordata[:, i["sensordata"]].reshape(self.num_envs, -1, 3).clone(),
            qpos=qpos, qvel=qvel, sensordata=sensordata,
            time=torch.tensor(self._time, device=self.torch_device))

    def close(self) -> None:
        self._graph = None
        self._d = self._m = None

    # -- helpers ----------------------------------------------------------------------------

    def _advance(self) -> None:
        """``substeps`` physics steps of every world, then positions and velocities at the new
        state (contact sensors keep the last substep's solve, as ``mj_step`` leaves them)."""
        mjw, m, d = self._mjw, self._m, self._d
        for _ in range(self.substeps):
            mjw.step(m, d)
        mjw.kinematics(m, d)
        mjw.com_pos(m, d)
        mjw.com_vel(m, d)

    def _on_device(self, x) -> torch.Tensor:
        """A host array or a tensor as a float32 tensor on the Warp device."""
        return torch.as_tensor(x).to(self.torch_device, torch.float32)

    def _bad_state(self, qpos: torch.Tensor, qvel: torch.Tensor) -> torch.Tensor:
        """[K] per row of qpos [K, nq], qvel [K, nv] (device tensors): NaN/Inf, or |qvel| >
        max_qvel."""
        return ~torch.isfinite(qpos).all(dim=1) | ~(qvel.abs() <= self.max_qvel).all(dim=1)

    def _reset_default(self, ids: np.ndarray) -> None:
        """Envs ``ids`` to the model's default state (qpos0, zero velocity, time 0), targets
        kept."""
        ids = np.asarray(ids, np.int64)
        self._reset_rows(ids, self._qpos0.expand(ids.size, -1),
                         torch.zeros(ids.size, self.nv, device=self.torch_device))

    def _reset_rows(self, ids: np.ndarray, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """``mj_resetData`` of worlds ``ids``, then their qpos/qvel set (device tensors
        [K, nq], [K, nv]), PD targets kept and ``forward`` run, all on the device (the rows
        are written into MuJoCo Warp's arrays through ``wp.to_torch``, which shares their
        memory). Forward runs on every world, so the other worlds' sensor values are restored
        afterwards (it does not touch their integration state)."""
        if not ids.size:
            return
        wp, mjw, m, d, dev = self._wp, self._mjw, self._m, self._d, self.torch_device
        rows = torch.from_numpy(ids).to(dev)
        with wp.ScopedDevice(self.device):
            mask = torch.zeros(self.num_envs, dtype=torch.bool, device=dev)
            mask[rows] = True
            ctrl = wp.to_torch(d.ctrl).clone()
            sensordata = wp.to_torch(d.sensordata).clone()
            mjw.reset_data(m, d, reset=wp.from_torch(mask, dtype=wp.bool))
            wp.to_torch(d.qpos)[rows] = qpos
            wp.to_torch(d.qvel)[rows] = qvel
            wp.to_torch(d.ctrl).copy_(ctrl)
            mjw.forward(m, d)
            fresh = wp.to_torch(d.sensordata)
            sensordata[rows] = fresh[rows]
            fresh.copy_(sensordata)
        self._time[ids] = 0.0
