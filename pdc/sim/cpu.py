"""CPU backend: MuJoCo C on a pool of native threads (``mujoco.batch.Batch``).

Every env is one row of the batch's integration state (qpos, qvel, act, warm start, ctrl,
time, ...). A ``step()`` is one Batch call: ``substeps`` ``mj_step`` per env on
``num_threads`` threads with the GIL released, then the position and velocity stages at the
new state (``mjSTAGE_VEL``) so that body poses and velocities describe the state returned.
Results are bit-identical to a loop over one ``MjData`` per env, at any thread count.
docs/sim.md has the measurements behind choosing Batch over ``mujoco.rollout``.

``sleep=True`` turns on MuJoCo's sleeping islands (docs/sim.md, "Sleeping"): a passive body
(an object, not the actuated humanoid) that has come to rest is taken out of the pipeline,
its contacts with the floor or the table skipped, until it is touched or moved.
"""

from __future__ import annotations

import copy
import logging
import os

import mujoco
import numpy as np
from mujoco.batch import Batch, SimulationError

from pdc.sim.base import Simulator
from pdc.sim.frames import body_velocity_w
from pdc.sim.state import SimState

log = logging.getLogger(__name__)

# MuJoCo warnings that mean the simulation blew up (MuJoCo resets such data itself)
UNSTABLE_WARNINGS = np.array([int(w) for w in (
    mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)])
_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
# engine features that need one MjData per simulation (see mujoco.batch)
_PERSISTENT = int(mujoco.mjtEnableBit.mjENBL_SLEEP) | int(mujoco.mjtEnableBit.mjENBL_IPC)


def with_sleep(model: mujoco.MjModel, sleep: bool) -> mujoco.MjModel:
    """``model`` with MuJoCo's sleep flag (``mjENBL_SLEEP``) on or off: itself where the flag
    is already so, else a copy."""
    flag = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    if bool(model.opt.enableflags & flag) == sleep:
        return model
    out = copy.copy(model)
    out.opt.enableflags = (out.opt.enableflags | flag) if sleep else (out.opt.enableflags & ~flag)
    return out


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class CpuSimulator(Simulator):
    """``num_envs`` copies of ``model`` on ``num_threads`` native threads (default: all CPUs
    of this process). ``max_qvel`` bounds |qvel| (rad/s, m/s) before an env counts as
    unstable. ``sleep``: None keeps the model's own sleep flag; True or False sets it
    (``with_sleep``: on a copy where it differs, the caller's model is not changed)."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, substeps: int = 4,
                 num_threads: int | None = None, max_qvel: float = 1e3,
                 sleep: bool | None = None):
        if sleep is not None:
            model = with_sleep(model, sleep)
        super().__init__(model, num_envs, substeps)
        self.num_threads = int(num_threads) if num_threads else available_cpus()
        self.max_qvel = float(max_qvel)
        self.sleep = bool(model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP))
        persistent = bool(model.opt.enableflags & _PERSISTENT)
        self._batch = Batch(model, self.num_envs, self.num_threads, persistent=persistent)
        b = self._batch
        # state rows (writable views) and derived outputs (refreshed by every call)
        self._qpos, self._qvel = b.bind("qpos"), b.bind("qvel")
        self._ctrl, self._time = b.bind("ctrl"), b.bind("time")
        self._xpos, self._xquat = b.bind("xpos"), b.bind("xquat")
        self._cvel, self._com = b.bind("cvel"), b.bind("subtree_com")
        self._sensordata = b.bind("sensordata")
        self._tree_asleep = b.bind("tree_asleep") if self.sleep else None
        self._ntree = int(model.ntree)
        self._seen = np.zeros((self.num_envs, UNSTABLE_WARNINGS.size), np.int64)
        self._pending = np.zeros(self.num_envs, bool)  # found unstable at reset
        self._reset_default(np.arange(self.num_envs))

    # -- the four verbs ---------------------------------------------------------------------

    def reset(self, env_ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
        ids, qpos, qvel = self._check_reset(env_ids, qpos, qvel)
        if not ids.size:
            return
        ids32 = ids.astype(np.int32)
        targets = self._ctrl[ids].copy()
        failed = self._call(self._batch.reset, ids32, stage=_NONE)
        self._qpos[ids] = qpos
        self._qvel[ids] = qvel
        self._ctrl[ids] = targets
        failed = np.union1d(failed, self._call(self._batch.forward, ids32))
        # the batch reset cleared the warning counters: any now is this state's
        bad = (self._warning_counts()[ids] > 0).any(axis=1) | self._bad_state(qpos, qvel)
        bad_ids = np.union1d(ids[bad], failed).astype(np.int64)
        if bad_ids.size:
            self._pending[bad_ids] = True
            self._reset_default(bad_ids)
        self._seen[ids] = self._warning_counts()[ids]

    def set_targets(self, targets: np.ndarray) -> None:
        self._ctrl[...] = self._check_targets(targets)

    def step(self) -> np.ndarray:
        failed = self._call(self._batch.step, None, nstep=self.substeps, stage=_VEL)
        counts = self._warning_counts()
        bad = (counts > self._seen).any(axis=1) | self._bad_state(self._qpos, self._qvel)
        bad |= self._pending
        bad[failed] = True
        self._pending[:] = False
        if bad.any():
            ids = np.flatnonzero(bad)
            log.debug("resetting %d unstable envs: %s", ids.size, ids[:8])
            self._reset_default(ids)
            counts = self._warning_counts()
        self._seen[...] = counts
        self.num_unstable += int(bad.sum())
        return bad

    def state(self) -> SimState:
        lay = self.layout
        pos = np.array(self._xpos[:, lay.bodies])
        cvel = self._cvel[:, lay.bodies]
        vel, angvel = body_velocity_w(cvel, pos, self._com[:, lay.root_bodies])
        force = np.array(self._sensordata[:, lay.sensordata])
        return SimState(
            body_pos=pos, body_quat=np.array(self._xquat[:, lay.bodies]),
            body_vel=vel, body_angvel=angvel,
            dof_pos=np.array(self._qpos[:, lay.dof_qpos]),
            dof_vel=np.array(self._qvel[:, lay.dof_qvel]),
            contact_force=force.reshape(self.num_envs, -1, 3),
            qpos=np.array(self._qpos), qvel=np.array(self._qvel),
            sensordata=np.array(self._sensordata), time=np.array(self._time))

    def asleep(self) -> np.ndarray:
        """[N, ntree] bool: the kinematic trees MuJoCo has put to sleep in each env (none
        without ``sleep``; the actuated humanoid never sleeps)."""
        if self._tree_asleep is None:
            return np.zeros((self.num_envs, self._ntree), bool)
        return np.asarray(self._tree_asleep) >= 0

    def close(self) -> None:
        self._batch = None

    # -- helpers ----------------------------------------------------------------------------

    def _call(self, fn, ids, **kwargs) -> np.ndarray:
        """Run a Batch call; return the ids of envs in which MuJoCo raised (they kept their
        state from before the call, the others ran to completion)."""
        try:
            fn(ids, **kwargs)
        except SimulationError as err:
            log.warning("MuJoCo error in %d envs: %s", len(err.ids), err)
            return np.asarray(err.ids, dtype=np.int64)
        return np.zeros(0, np.int64)

    def _warning_counts(self) -> np.ndarray:
        """[N, W] how often each unstable warning fired since each env's last reset."""
        return self._batch.warning[:, UNSTABLE_WARNINGS, 1]

    def _bad_state(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """[K] per row of qpos [K, nq], qvel [K, nv]: NaN/Inf, or |qvel| > max_qvel."""
        return ~np.isfinite(qpos).all(axis=1) | ~(np.abs(qvel) <= self.max_qvel).all(axis=1)

    def _reset_default(self, ids: np.ndarray) -> None:
        """Envs ``ids`` to the model's default state (qpos0, zero velocity, time 0), PD
        targets kept, derived quantities recomputed."""
        ids32 = np.asarray(ids, dtype=np.int32)
        targets = self._ctrl[ids32].copy()
        self._call(self._batch.reset, ids32, stage=_NONE)
        self._ctrl[ids32] = targets
        self._call(self._batch.forward, ids32)
