"""The simulator interface: N copies of one model stepped together at the policy rate.

Tasks talk to a ``Simulator`` only through these verbs and the ``SimState`` it returns, never
through MuJoCo data structures, so a GPU backend (MuJoCo Warp) can replace the CPU one. The
contract (frames, timing, instability handling) is written out in docs/sim.md.

Two array kinds, one contract: ``state()`` gives NumPy float64 host copies; ``torch_state()``
the same state as torch tensors on the simulation device (``torch_device``: the CPU for the C
backend, the Warp device for MuJoCo Warp, read there without a host copy), and ``set_targets``
takes either. The task math (``pdc.envs`` terms and observations) runs on both kinds
(docs/gpu_backend.md, "Device-resident tasks").
"""

from __future__ import annotations

import abc
from dataclasses import fields

import mujoco
import numpy as np
import torch

from pdc.envs.arrays import host
from pdc.sim.layout import HumanoidLayout
from pdc.sim.state import SimState


class Simulator(abc.ABC):
    """N envs of ``model``; one ``step`` = ``substeps`` physics steps with the PD targets held.

    Subclasses set up the backend and implement the four verbs. Shared here: sizes, the
    humanoid layout, argument checks and the instability counter.
    """

    def __init__(self, model: mujoco.MjModel, num_envs: int, substeps: int = 4):
        if num_envs < 1 or substeps < 1:
            raise ValueError("num_envs and substeps must be positive")
        self.num_envs = int(num_envs)
        self.substeps = int(substeps)
        self.nq, self.nv, self.nu = model.nq, model.nv, model.nu
        self.physics_dt = float(model.opt.timestep)
        self.dt = self.substeps * self.physics_dt  # seconds per step() (the policy period)
        self.layout = HumanoidLayout.from_model(model)
        self.qpos0 = model.qpos0.copy()  # [nq] the model's default pose (unstable envs go here)
        self.ctrl_range = model.actuator_ctrlrange.copy()  # [nu, 2] target limits (lo, hi)
        # position servos: force = kp * (target - q) - kd * qdot, each [nu]
        self.pd_gains = (model.actuator_gainprm[:, 0].copy(), -model.actuator_biasprm[:, 2].copy())
        self.num_unstable = 0  # envs reset for instability since construction

    @property
    def humanoid_qpos_slice(self) -> slice:
        """The humanoid's part of qpos: root position and quaternion (if free), then hinges."""
        return self.layout.qpos

    @property
    def humanoid_qvel_slice(self) -> slice:
        """The humanoid's part of qvel: root linear (world) and angular (body) velocity, hinges."""
        return self.layout.qvel

    @abc.abstractmethod
    def reset(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put envs ``env_ids`` [K] (distinct) at ``qpos`` [K, nq], ``qvel`` [K, nv], time 0,
        solver warm start and actuator activations zeroed, PD targets kept; ``state()`` is
        valid for them right after. A state that is unstable already is reported by the next
        ``step()`` (see there). ``qpos`` and ``qvel`` are NumPy arrays or torch tensors (on
        ``torch_device``, the Warp backend writes them there without the host)."""

    @abc.abstractmethod
    def set_targets(self, targets: np.ndarray | torch.Tensor) -> None:
        """PD targets (MuJoCo ctrl) [N, nu] of every env, held until the next call: a NumPy
        array or a torch tensor (on ``torch_device``, the Warp backend copies it there without
        the host)."""

    @abc.abstractmethod
    def step(self) -> np.ndarray:
        """Advance every env ``substeps`` physics steps; return [N] bool, the envs that became
        unstable (MuJoCo warnings, NaN/Inf or huge qvel, MuJoCo errors). Those envs are reset
        to the model's default state (qpos0, zero velocity) and counted in ``num_unstable``."""

    @abc.abstractmethod
    def state(self) -> SimState:
        """The current state of every env (copies)."""

    torch_device = torch.device("cpu")  # where ``torch_state`` lives (Warp: its device)
    torch_dtype = torch.float64  # its floats (Warp: float32, what MuJoCo Warp computes in)

    def torch_state(self) -> SimState:
        """``state()`` as torch tensors on ``torch_device`` (copies the caller owns). Here: the
        host arrays of ``state()`` wrapped without a further copy, float64, so the task math
        gives the NumPy path's numbers; the Warp backend reads its device arrays (float32)."""
        s = self.state()
        return SimState(**{f.name: torch.from_numpy(getattr(s, f.name)) for f in fields(s)})

    def close(self) -> None:
        """Release backend resources (threads, device memory). Idempotent."""

    def __enter__(self) -> "Simulator":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_reset(self, env_ids, qpos, qvel, tensors: bool = False) -> tuple:
        """Validated (ids, qpos, qvel), sorted by env id: ids a host int64 array; qpos and
        qvel float64 host arrays, or, with ``tensors`` and torch tensors given, those tensors
        (on their device, rows in the same order) for a backend that writes them there."""
        ids = host(env_ids)
        if ids.dtype == bool:
            ids = np.flatnonzero(ids)
        ids = ids.astype(np.int64).reshape(-1)
        keep = tensors and torch.is_tensor(qpos) and torch.is_tensor(qvel)
        if not keep:
            qpos = np.asarray(host(qpos), dtype=np.float64)
            qvel = np.asarray(host(qvel), dtype=np.float64)
        if tuple(qpos.shape) != (ids.size, self.nq) or tuple(qvel.shape) != (ids.size, self.nv):
            raise ValueError(f"qpos, qvel must be [{ids.size}, {self.nq}], [{ids.size}, "
                             f"{self.nv}], got {tuple(qpos.shape)}, {tuple(qvel.shape)}")
        order = np.argsort(ids, kind="stable")
        ids = ids[order]
        if keep:
            rows = torch.from_numpy(order).to(qpos.device)
            qpos, qvel = qpos[rows], qvel[rows.to(qvel.device)]
        else:
            qpos, qvel = qpos[order], qvel[order]
        if ids.size and (ids[0] < 0 or ids[-1] >= self.num_envs):
            raise ValueError(f"env ids must lie in [0, {self.num_envs})")
        if ids.size > 1 and (np.diff(ids) == 0).any():
            raise ValueError("env ids must be distinct")
        return ids, qpos, qvel

    def _check_targets(self, targets) -> np.ndarray:
        targets = np.asarray(host(targets), dtype=np.float64)
        self._check_target_shape(targets.shape)
        return targets

    def _check_target_shape(self, shape) -> None:
        if tuple(shape) != (self.num_envs, self.nu):
            raise ValueError(f"targets must be [{self.num_envs}, {self.nu}], got {tuple(shape)}")
