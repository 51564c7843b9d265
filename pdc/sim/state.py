"""The batched simulator state that tasks read: plain arrays, no backend objects (NumPy from
``Simulator.state``, torch tensors on the simulation device from ``Simulator.torch_state``)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class SimState:
    """State of N envs after a ``reset`` or ``step``. Arrays are copies owned by the caller (a
    later step does not change them): float64 NumPy arrays, or torch tensors (``torch_state``). N = num_envs, B = 52 humanoid bodies in
    ``skeleton.BODY_NAMES`` order, D = 153 hinges (actuator order), quaternions (w, x, y, z).

    Positions, orientations and velocities describe the state at ``time`` (after the last
    physics substep). ``contact_force`` comes from the constraint solve of the last substep
    (MuJoCo's ``mj_step`` convention: 1/120 s before ``time`` after a step; at ``time`` after a
    reset).
    """

    body_pos: np.ndarray  # [N, B, 3] body frame origins, world, m
    body_quat: np.ndarray  # [N, B, 4] body frame orientations, world
    body_vel: np.ndarray  # [N, B, 3] linear velocity of each body origin, world, m/s
    body_angvel: np.ndarray  # [N, B, 3] angular velocity, world axes, rad/s
    dof_pos: np.ndarray  # [N, D] hinge angles, rad
    dof_vel: np.ndarray  # [N, D] hinge velocities, rad/s
    contact_force: np.ndarray  # [N, 30, 3] net contact force on each hand body, world, N
    qpos: np.ndarray  # [N, nq] MuJoCo's full generalised positions (all bodies of the model)
    qvel: np.ndarray  # [N, nv] MuJoCo's generalised velocities (free joints: see docs/sim.md)
    sensordata: np.ndarray  # [N, nsensordata] every sensor of the model (a task's own sensors)
    time: np.ndarray  # [N] simulated seconds since each env's last reset

    @property
    def num_envs(self) -> int:
        return self.time.shape[0]

    def rows(self, env_ids: np.ndarray) -> "SimState":
        """The state of envs ``env_ids`` only (every array indexed on its first axis)."""
        return SimState(**{f.name: getattr(self, f.name)[env_ids] for f in fields(self)})
