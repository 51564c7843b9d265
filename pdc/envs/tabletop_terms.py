"""The tabletop task's reward and termination terms (the paper's, after Omnigrasp), each a pure
function of the step's context ``ctx`` returning [N].

Context keys (N envs, hand axis [2] = L, R, J = 16 joints per hand: wrist + 15 finger bodies):

  before, carry, after   [N] bool   the schedule's phase (``schedule.phase_masks``)
  hand_used              [N, 2] bool  the hands the task asks for
  hand_pos, pre_pos      [N, 2, J, 3] hand joints now / at the pre-grasp (world, m)
  hand_quat, pre_quat    [N, 2, J, 4] their orientations (w, x, y, z)
  hand_vel               [N, 2, J, 3] their linear velocities (world, m/s)
  hand_dist, hand_dist_prev  [N, 2]  mean joint distance to the pre-grasp now / a step ago (m)
  obj_pos, target_pos    [N, 3]  object origin and the goal marker (world, m)
  obj_rise               [N]     the object's height above its start (m)
  obj_shift              [N, 3]  the object's displacement from its start (world, m)
  touch                  [N, 2] bool  the hand (wrist subtree) touches the object
  eye, gaze              [N, 3]  head camera position and unit viewing direction (world)
  head_z                 [N]     head height (m)
  touched                [N] bool  the used hands have all held the object at some step
  picked                 [N] bool  ... and lifted it ``lift_height`` above its start while
                                   carrying (the kitchen: drawers count as picked once touched)
  since_start            [N] int  steps since contact start (negative before it)
  since_end              [N] int  steps since contact end (negative before it)
  far_steps              [N] int  consecutive carrying steps with the object far from the marker

Rewards (weights and parameters come from params.yaml; ``docs/tabletop.md`` has the equations):
approach, pregrasp, hold, wrist, arrive, undisturbed, object, grasp, release, look_at, head_height.
Terminations: no_contact,
late_contact, far_from_marker, fallen.

Every term is written against the Python array API (``array_api_compat``): NumPy arrays (the C
backend, the NumPy results bit for bit) or torch tensors on any device (docs/gpu_backend.md).
"""

from __future__ import annotations

from array_api_compat import array_namespace

from pdc.data import rotations as rot


def _where(cond, x, y):
    """``where`` with Python scalars allowed on either side (NumPy and torch alike)."""
    xp = array_namespace(*(a for a in (cond, x, y) if not isinstance(a, (int, float))))
    return xp.where(cond, x, y)


def _as_float(mask, like):
    """A bool mask as 0.0 / 1.0 of ``like``'s dtype."""
    return array_namespace(mask).astype(mask, like.dtype)


def mean_used(values, used):
    """[N] mean of ``values`` [N, 2] over the used hands (0 where none is used)."""
    xp = array_namespace(values, used)
    n = xp.sum(used, axis=1)
    return xp.where(n > 0, xp.sum(values * used, axis=1) / xp.maximum(n, 1), 0.0)


def hand_distance(hand_pos, pre_pos):
    """[N, 2] mean distance (m) of each hand's J joints to their pre-grasp positions."""
    xp = array_namespace(hand_pos, pre_pos)
    return xp.mean(xp.linalg.vector_norm(hand_pos - pre_pos, axis=-1), axis=-1)


def _mean_square(v):
    """[N, 2] the mean over a hand's J joints of the squared norm of ``v`` [N, 2, J, 3]."""
    xp = array_namespace(v)
    return xp.mean(xp.sum(xp.square(v), axis=-1), axis=-1)


def _rotation_error(q_target, q):
    """[..., 3] the rotation vector (axis x angle, rad) from ``q`` to ``q_target`` [..., 4]."""
    return rot.quat_to_axis_angle(rot.quat_mul(q_target, rot.quat_conj(q)))


def _near_before_start(ctx: dict, value, radius: float):
    """[N]: a per-hand ``value`` [N, 2] averaged over the used hands within ``radius`` of their
    pre-grasps, before contact start (0 otherwise): the shape of ``pregrasp`` and ``hold``."""
    near = ctx["hand_dist"] <= radius
    return _where(ctx["before"], mean_used(value * near, ctx["hand_used"]), 0.0)


def approach(ctx: dict, radius: float = 0.2):
    """Progress toward the pre-grasp, ``d_{t-1} - d_t`` (m per step), for each used hand still
    farther than ``radius``; before contact start only."""
    progress = ctx["hand_dist_prev"] - ctx["hand_dist"]
    far = ctx["hand_dist"] > radius
    return _where(ctx["before"], mean_used(progress * far, ctx["hand_used"]), 0.0)


def pregrasp(ctx: dict, radius: float = 0.2, w_pos: float = 0.5, w_rot: float = 0.3,
             k_pos: float = 100.0, k_rot: float = 100.0):
    """Within ``radius`` of the pre-grasp, before contact start, per used hand:
    ``w_pos exp(-k_pos e_p) + w_rot exp(-k_rot e_r)`` with ``e_p`` the mean squared joint
    position error (m^2) and ``e_r`` the mean squared joint rotation error (rad^2)."""
    xp = array_namespace(ctx["hand_pos"])
    e_pos = _mean_square(ctx["hand_pos"] - ctx["pre_pos"])
    angle = _rotation_error(ctx["pre_quat"], ctx["hand_quat"])
    e_rot = xp.mean(xp.square(xp.linalg.vector_norm(angle, axis=-1)), axis=-1)  # [N, 2]
    value = w_pos * xp.exp(-k_pos * e_pos) + w_rot * xp.exp(-k_rot * e_rot)
    return _near_before_start(ctx, value, radius)


def hold(ctx: dict, radius: float = 0.2, k_pos: float = 100.0, k_vel: float = 10.0):
    """Being at the pre-grasp *and still*, before contact start, per used hand within
    ``radius``: ``exp(-k_pos e_p) exp(-k_vel e_v)``, ``e_p`` as in ``pregrasp`` and ``e_v`` the
    mean squared joint speed (m^2/s^2). ``pregrasp`` pays a hand sweeping through its
    pre-grasp as much as one stopped there; this pays only the stop (the oracle found its
    pre-grasps and did not hold them until contact start: docs/prior.md)."""
    xp = array_namespace(ctx["hand_pos"])
    e_pos = _mean_square(ctx["hand_pos"] - ctx["pre_pos"])
    e_vel = _mean_square(ctx["hand_vel"])
    return _near_before_start(ctx, xp.exp(-k_pos * e_pos) * xp.exp(-k_vel * e_vel), radius)


def wrist(ctx: dict, radius: float = 0.5, w_pos: float = 0.5, w_rot: float = 0.5,
          k_pos: float = 100.0, k_rot: float = 2.0):
    """The wrist alone at its pre-grasp, before contact start, per used hand within ``radius``
    (the hand's mean joint distance): ``w_pos exp(-k_pos |p_w - p^_w|^2) + w_rot exp(-k_rot
    theta_w^2)``, ``p_w`` the wrist's position (m) and ``theta_w`` its rotation error (rad).
    ``pregrasp`` averages all 16 joints, so fingers pointing at the target lower its error with
    the wrist still 13 cm off, and its rotation part (k_rot 100 on the mean over 16 joints)
    pays nothing beyond ~0.2 rad: the oracle's long run stopped there with the wrist 0.7-1.4
    rad off (docs/experiments/wrist-and-grasp-terms.md)."""
    xp = array_namespace(ctx["hand_pos"])
    e_pos = xp.sum(xp.square(ctx["hand_pos"][:, :, 0] - ctx["pre_pos"][:, :, 0]), axis=-1)
    angle = _rotation_error(ctx["pre_quat"][:, :, 0], ctx["hand_quat"][:, :, 0])
    e_rot = xp.sum(xp.square(angle), axis=-1)  # [N, 2]
    value = w_pos * xp.exp(-k_pos * e_pos) + w_rot * xp.exp(-k_rot * e_rot)
    return _near_before_start(ctx, value, radius)


def arrive(ctx: dict, k_pos: float = 100.0):
    """At the contact-start step only, once per episode: ``exp(-k_pos d^2)``, ``d`` the used
    hands' mean joint distance to their pre-grasps (m), the figure the oracle is measured by
    (``pregrasp_distance_m``). The terms before it pay every step on the way; this pays where
    the hands are when the grasp is due (0.37 at 0.1 m, 0.78 at 0.05 m at ``k_pos`` 100)."""
    d = mean_used(ctx["hand_dist"], ctx["hand_used"])
    xp = array_namespace(d)
    return _where(ctx["since_start"] == 0, xp.exp(-k_pos * d * d), 0.0)


def undisturbed(ctx: dict, k_pos: float = 100.0):
    """Before contact start: ``exp(-k_pos |p_obj - p_obj,0|^2)``, the object still where it
    was put (0.37 at 0.1 m at ``k_pos`` 100). A hand that reaches its pre-grasp early and
    lingers there pushes or tips the object, and the pre-grasp goes with it
    (docs/experiments/correlated-exploration.md)."""
    xp = array_namespace(ctx["obj_shift"])
    value = xp.exp(-k_pos * xp.sum(xp.square(ctx["obj_shift"]), axis=-1))
    return _where(ctx["before"], value, 0.0)


def correct_touch(touch, hand_used):
    """[N] bool: every used hand touches the object (and at least one hand is used)."""
    xp = array_namespace(touch, hand_used)
    return xp.all(touch | ~hand_used, axis=1) & xp.any(hand_used, axis=1)


def picked_up(carry, held, rise, lift_height: float):
    """[N] bool, this step: carrying, every used hand on the object (``correct_touch``) and the
    object ``rise`` m above its start, more than ``lift_height`` (the episode results' pick-up
    and the context's ``picked``, which the release term reads)."""
    return carry & held & (rise > lift_height)


def object_(ctx: dict, k: float = 5.0):
    """``exp(-k |target - object|) x [the correct hand(s) in contact]`` while carrying."""
    xp = array_namespace(ctx["obj_pos"])
    dist = xp.linalg.vector_norm(ctx["target_pos"] - ctx["obj_pos"], axis=-1)
    held = correct_touch(ctx["touch"], ctx["hand_used"])
    return _where(ctx["carry"], xp.exp(-k * dist) * held, 0.0)


def grasp(ctx: dict, lift_height: float = 0.05, w_hold: float = 0.5, w_lift: float = 0.5):
    """While carrying, the correct hand(s) on the object (``correct_touch``), more the higher
    it is lifted: ``[held] (w_hold + w_lift min(rise / lift_height, 1))``, ``rise`` the object's
    height above its start (m). ``object`` pays holding by the distance to the marker
    (``exp(-5 d)``, about 0.2 at the start of the carry); this pays the hold and the lift
    themselves (the oracle's long run touched its object in 56 % of its episodes and lifted it
    in none: docs/experiments/wrist-and-grasp-terms.md)."""
    xp = array_namespace(ctx["obj_pos"])
    held = _as_float(correct_touch(ctx["touch"], ctx["hand_used"]), ctx["obj_pos"])
    lift = xp.clip(ctx["obj_rise"] / lift_height, 0.0, 1.0)
    return _where(ctx["carry"], held * (w_hold + w_lift * lift), 0.0)


def release(ctx: dict):
    """``1 - [any hand in contact]`` after contact end, in episodes whose object was picked
    up (``picked``). Paid for any touch, it was a loophole: touch the object once with the
    commanded hands, anyhow, and the episode ran on to collect 1 per step for letting go (on
    the smallest tabletop task it became the largest term, 0.18 per step, with nothing lifted;
    docs/experiments/smallest-task-and-spawn.md)."""
    xp = array_namespace(ctx["touch"])
    touching = _as_float(xp.any(ctx["touch"], axis=1), ctx["obj_pos"])
    return _where(ctx["after"] & ctx["picked"], 1.0 - touching, 0.0)


def look_at(ctx: dict):
    """``1 - sqrt(1 - gaze . e)``, e the unit vector from the eye to the object before contact
    start and to the marker after: 1 looking straight at it, 0 at 90 degrees."""
    xp = array_namespace(ctx["eye"])
    target = xp.where(ctx["before"][:, None], ctx["obj_pos"], ctx["target_pos"])
    e = target - ctx["eye"]
    e = e / xp.maximum(xp.linalg.vector_norm(e, axis=-1, keepdims=True), 1e-9)
    cos = xp.clip(xp.sum(ctx["gaze"] * e, axis=-1), -1.0, 1.0)
    return 1.0 - xp.sqrt(1.0 - cos)


def head_height(ctx: dict, low: float = 0.9, high: float = 1.3):
    """Standing up: the head's height between ``low`` (0) and ``high`` (1), clipped (m). The
    fallen termination ends an episode at 0.6 m; a body bent over the table far enough to fall
    a moment later costs nothing before it."""
    xp = array_namespace(ctx["head_z"])
    return xp.clip((ctx["head_z"] - low) / (high - low), 0.0, 1.0)


REWARD_TERMS = {"approach": approach, "pregrasp": pregrasp, "hold": hold, "wrist": wrist,
                "arrive": arrive, "undisturbed": undisturbed, "object": object_, "grasp": grasp,
                "release": release, "look_at": look_at, "head_height": head_height}


# -- terminations: [N] bool ---------------------------------------------------------------------
def no_contact(ctx: dict, grace_steps: int = 15):
    """The used hands have not held the object by ``grace_steps`` after contact start."""
    return (ctx["since_start"] >= grace_steps) & ~ctx["touched"]


def late_contact(ctx: dict, grace_steps: int = 15):
    """A hand still touches the object ``grace_steps`` after contact end."""
    return (ctx["since_end"] >= grace_steps) & array_namespace(ctx["touch"]).any(ctx["touch"],
                                                                                  axis=1)


def far_from_marker(ctx: dict, max_steps: int = 60):
    """The object has been farther than the limit from the marker for ``max_steps`` steps
    in a row while carrying (the env counts ``far_steps``)."""
    return ctx["far_steps"] > max_steps


def fallen(ctx: dict, min_head_height: float = 0.6):
    return ctx["head_z"] < min_head_height


TERMINATIONS = {"no_contact": no_contact, "late_contact": late_contact,
                "far_from_marker": far_from_marker, "fallen": fallen}


def terminations(config: dict[str, dict], ctx: dict) -> dict:
    """Each configured termination's [N] bool (``config``: name -> parameters)."""
    unknown = sorted(set(config) - set(TERMINATIONS))
    if unknown:
        raise ValueError(f"unknown termination(s) {', '.join(unknown)}; "
                         f"known: {', '.join(sorted(TERMINATIONS))}")
    return {name: TERMINATIONS[name](ctx, **params) for name, params in config.items()}
