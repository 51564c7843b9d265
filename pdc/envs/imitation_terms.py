"""PHC's imitation reward, term by term, and the imitation termination.

    r = 0.5 exp(-100 |dp|^2) + 0.3 exp(-10 |dtheta|^2) + 0.1 exp(-0.1 |dv|^2)
        + 0.1 exp(-0.1 |domega|^2) - w_power * sum |tau * qdot|

As in PHC, each squared difference is averaged over bodies and (for vectors) over the three
components; dtheta is each body's rotation angle from its reference. Context keys (world
frame): ``body_pos``/``ref_pos`` [N, B, 3], ``body_quat``/``ref_quat`` [N, B, 4],
``body_vel``/``ref_vel``, ``body_angvel``/``ref_angvel`` [N, B, 3], ``torque``/``dof_vel``
[N, D].

Written against the Python array API (``array_api_compat``): NumPy arrays (the C backend, the
NumPy results bit for bit) or torch tensors on any device (docs/gpu_backend.md).
"""

from __future__ import annotations

from array_api_compat import array_namespace


def body_angle_error(q, q_ref):
    """Rotation angle between each body and its reference [N, B], radians."""
    xp = array_namespace(q, q_ref)
    dot = xp.abs(xp.sum(q * q_ref, axis=-1))
    return 2.0 * xp.acos(xp.minimum(dot, 1.0))


def _mean_sq(ctx, key: str, ref: str):
    """The squared difference of ``ctx[key]`` from ``ctx[ref]`` [N, B, 3], averaged [N]."""
    xp = array_namespace(ctx[key])
    return xp.mean((ctx[ref] - ctx[key]) ** 2, axis=(-1, -2))


def body_pos(ctx, k: float = 100.0):
    return array_namespace(ctx["body_pos"]).exp(-k * _mean_sq(ctx, "body_pos", "ref_pos"))


def body_rot(ctx, k: float = 10.0):
    xp = array_namespace(ctx["body_quat"])
    return xp.exp(-k * xp.mean(body_angle_error(ctx["body_quat"], ctx["ref_quat"]) ** 2,
                               axis=-1))


def body_vel(ctx, k: float = 0.1):
    return array_namespace(ctx["body_vel"]).exp(-k * _mean_sq(ctx, "body_vel", "ref_vel"))


def body_angvel(ctx, k: float = 0.1):
    return array_namespace(ctx["body_angvel"]).exp(-k * _mean_sq(ctx, "body_angvel",
                                                                  "ref_angvel"))


def power(ctx):
    """Mechanical power spent by the actuators, W (weight it negatively)."""
    xp = array_namespace(ctx["torque"], ctx["dof_vel"])
    return xp.sum(xp.abs(ctx["torque"] * ctx["dof_vel"]), axis=-1)


REWARD_TERMS = {"body_pos": body_pos, "body_rot": body_rot, "body_vel": body_vel,
                "body_angvel": body_angvel, "power": power}


def max_body_distance(body_pos_w, ref_pos_w):
    """Largest distance of any body from its reference [N], metres (terminate above 0.25)."""
    xp = array_namespace(body_pos_w, ref_pos_w)
    return xp.max(xp.linalg.vector_norm(body_pos_w - ref_pos_w, axis=-1), axis=-1)
