"""PHC's imitation reward, term by term, and the imitation termination.

    r = 0.5 exp(-100 |dp|^2) + 0.3 exp(-10 |dtheta|^2) + 0.1 exp(-0.1 |dv|^2)
        + 0.1 exp(-0.1 |domega|^2) - w_power * sum |tau * qdot|

As in PHC, each squared difference is averaged over bodies and (for vectors) over the three
components; dtheta is each body's rotation angle from its reference. Context keys (world
frame): ``body_pos``/``ref_pos`` [N, B, 3], ``body_quat``/``ref_quat`` [N, B, 4],
``body_vel``/``ref_vel``, ``body_angvel``/``ref_angvel`` [N, B, 3], ``torque``/``dof_vel``
[N, D].
"""

from __future__ import annotations

import numpy as np


def body_angle_error(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Rotation angle between each body and its reference [N, B], radians."""
    dot = np.abs(np.sum(q * q_ref, axis=-1))
    return 2.0 * np.arccos(np.minimum(dot, 1.0))


def body_pos(ctx, k: float = 100.0) -> np.ndarray:
    return np.exp(-k * np.mean((ctx["ref_pos"] - ctx["body_pos"]) ** 2, axis=(-1, -2)))


def body_rot(ctx, k: float = 10.0) -> np.ndarray:
    return np.exp(-k * np.mean(body_angle_error(ctx["body_quat"], ctx["ref_quat"]) ** 2, -1))


def body_vel(ctx, k: float = 0.1) -> np.ndarray:
    return np.exp(-k * np.mean((ctx["ref_vel"] - ctx["body_vel"]) ** 2, axis=(-1, -2)))


def body_angvel(ctx, k: float = 0.1) -> np.ndarray:
    return np.exp(-k * np.mean((ctx["ref_angvel"] - ctx["body_angvel"]) ** 2, axis=(-1, -2)))


def power(ctx) -> np.ndarray:
    """Mechanical power spent by the actuators, W (weight it negatively)."""
    return np.sum(np.abs(ctx["torque"] * ctx["dof_vel"]), axis=-1)


REWARD_TERMS = {"body_pos": body_pos, "body_rot": body_rot, "body_vel": body_vel,
                "body_angvel": body_angvel, "power": power}


def max_body_distance(body_pos_w: np.ndarray, ref_pos_w: np.ndarray) -> np.ndarray:
    """Largest distance of any body from its reference [N], metres (terminate above 0.25)."""
    return np.linalg.norm(body_pos_w - ref_pos_w, axis=-1).max(axis=-1)
