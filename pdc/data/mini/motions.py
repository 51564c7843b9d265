"""The AMASS-like body motions of the mini dataset, composed on the humanoid.

Every clip is built in a canonical frame (facing +x, starting at the origin), put on the floor
(``grounding.ground_and_pin``), then turned to a random heading and shifted a little
(``pose.yaw_transform``). Durations are nominal seconds times ``scale``; all randomness (speeds,
amplitudes, phases, targets, headings) comes from the generator passed in.
"""

from __future__ import annotations

import numpy as np

from pdc.data import rotations as rot
from pdc.data.mini import arms, hands
from pdc.data.mini.gait import GaitParams, apply_gait
from pdc.data.mini.grounding import ground_and_pin
from pdc.data.mini.pose import (BODY, Motion, Rig, axis_rot, flat_feet, frame_times, hinge_rot,
                                identity_track, keyframes, ramp, yaw_transform)

SPINE = ("Torso", "Spine", "Chest")


def standing_track(num: int, fingers: bool) -> np.ndarray:
    """[num, 52, 3, 3]: standing, arms relaxed at the sides, hands relaxed (or flat)."""
    local = identity_track(num)
    for side in ("L", "R"):
        arms.set_arm_rest(local, side)
        if fingers:
            hands.set_fingers(local, side, np.full((num, 5), hands.RELAXED))
    return local


def bend_trunk(local: np.ndarray, lean: np.ndarray | float = 0.0, side: np.ndarray | float = 0.0,
               twist: np.ndarray | float = 0.0) -> None:
    """Spread a trunk bend over Torso, Spine and Chest (in place): ``lean`` forward (rad, +y),
    ``side`` toward the left (rad), ``twist`` to the left (rad, +z)."""
    num = local.shape[0]
    for name in SPINE:
        mat = hinge_rot(name, y=np.broadcast_to(lean, (num,)) / 3.0,
                        x=-np.broadcast_to(side, (num,)) / 3.0,
                        z=np.broadcast_to(twist, (num,)) / 3.0)
        local[:, BODY[name]] = local[:, BODY[name]] @ mat


def hip_hinge(local: np.ndarray, pitch: np.ndarray | float) -> None:
    """Tip the pelvis forward by ``pitch`` rad (+y) over legs that keep their world orientation
    (in place): bending at the hips, the way people lean over a table."""
    num = local.shape[0]
    tip = axis_rot("y", np.broadcast_to(pitch, (num,)))
    local[:, 0] = local[:, 0] @ tip
    for side in ("L", "R"):
        hip = BODY[f"{side}_Hip"]
        local[:, hip] = np.swapaxes(tip, -1, -2) @ local[:, hip]


def lean_over(local: np.ndarray, lean: np.ndarray | float, side: np.ndarray | float = 0.0,
              twist: np.ndarray | float = 0.0) -> None:
    """Lean forward by ``lean`` rad in all, 60% at the hips and 40% in the spine (in place)."""
    hip_hinge(local, 0.6 * np.asarray(lean))
    bend_trunk(local, lean=0.4 * np.asarray(lean), side=side, twist=twist)


def knee_dip(local: np.ndarray, thigh: np.ndarray | float, shank: np.ndarray | float) -> None:
    """Bend the knees (in place): each thigh turns forward by ``thigh`` rad and each shank by
    ``shank`` rad from the vertical, so the hips sink and move back over the feet (as in
    ``crouch``; ``pose.flat_feet`` levels the feet afterwards)."""
    num = local.shape[0]
    thigh, shank = np.broadcast_to(thigh, (num,)), np.broadcast_to(shank, (num,))
    for side in ("L", "R"):
        hip, knee = BODY[f"{side}_Hip"], BODY[f"{side}_Knee"]
        local[:, hip] = local[:, hip] @ hinge_rot(f"{side}_Hip", y=-thigh)
        local[:, knee] = local[:, knee] @ hinge_rot(f"{side}_Knee", y=thigh + shank)


def _place(rig: Rig, name: str, fps: float, local: np.ndarray, rng: np.random.Generator,
           fingers: bool, pelvis: np.ndarray | None = None) -> Motion:
    if pelvis is None:
        flat_feet(local)
        pelvis = ground_and_pin(rig, local)
    motion = Motion(name, fps, local, pelvis, fingers)
    return yaw_transform(motion, float(rng.uniform(-np.pi, np.pi)), rng.uniform(-0.3, 0.3, 2))


def idle(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
         fingers: bool = False) -> Motion:
    """Standing with a slow sway: weight shifts side to side, breathing, looking around."""
    t = frame_times(6.0 * scale, fps)
    local = standing_track(len(t), fingers)
    ph = rng.uniform(0, 2 * np.pi, 4)
    shift = 0.035 * np.sin(2 * np.pi * t / 4.3 + ph[0])  # rad of leg tilt: ~3 cm pelvis sway
    for side in ("L", "R"):
        local[:, BODY[f"{side}_Hip"]] = hinge_rot(f"{side}_Hip", x=shift, y=-0.02)
        local[:, BODY[f"{side}_Knee"]] = hinge_rot(f"{side}_Knee", y=0.04 + 0.02 * np.sin(
            2 * np.pi * t / 3.1 + ph[1]))
    bend_trunk(local, lean=0.03 * np.sin(2 * np.pi * t / 3.7 + ph[2]), side=-0.6 * shift,
               twist=0.05 * np.sin(2 * np.pi * t / 5.3 + ph[3]))
    local[:, BODY["Head"]] = hinge_rot("Head", z=0.35 * np.sin(2 * np.pi * t / 5.9 + ph[3]),
                                       y=0.06 * np.sin(2 * np.pi * t / 4.1 + ph[1]))
    breath = 0.04 * np.sin(2 * np.pi * t / 3.9 + ph[0])
    for side in ("L", "R"):
        arms.set_arm_rest(local, side, lower=arms.ARM_DOWN + breath, elbow=arms.ELBOW_REST + breath)
    return _place(rig, "idle", fps, local, rng, fingers)


def _walk(rig: Rig, name: str, fps: float, duration: float, rng: np.random.Generator,
          params: GaitParams, turn_total: float, fingers: bool) -> Motion:
    """A gait that ramps up from standing, runs, and ramps down, while the heading turns by
    ``turn_total`` rad in proportion to the gait amplitude."""
    t = frame_times(duration, fps)
    dt = 1.0 / fps
    end = t[-1]
    ramp_s = min(1.2, 0.3 * end)
    amp = ramp(t, 0.0, ramp_s) * (1.0 - ramp(t, end - ramp_s, end))
    phase = np.cumsum(np.full(len(t), dt / params.cycle_s)) - dt / params.cycle_s
    heading = turn_total * np.cumsum(amp) / max(np.sum(amp), 1e-9)
    local = standing_track(len(t), fingers)
    bend_trunk(local, lean=0.05 * amp)
    apply_gait(rig, local, phase, amp, heading, params, fps)
    return _place(rig, name, fps, local, rng, fingers, ground_and_pin(rig, local))


def walk_straight(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
                  fingers: bool = False) -> Motion:
    params = GaitParams(cycle_s=float(rng.uniform(0.95, 1.1)), step=float(rng.uniform(0.5, 0.6)))
    return _walk(rig, "walk_straight", fps, 7.0 * scale, rng, params, 0.0, fingers)


def walk_curve(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
               fingers: bool = False) -> Motion:
    params = GaitParams(cycle_s=float(rng.uniform(1.0, 1.15)), step=float(rng.uniform(0.45, 0.55)))
    turn = float(rng.choice([-1.0, 1.0]) * rng.uniform(1.4, 2.2))
    return _walk(rig, "walk_curve", fps, 8.0 * scale, rng, params, turn, fingers)


def turn_in_place(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
                  fingers: bool = False) -> Motion:
    """Stepping in place (feet lifted straight up) while the heading turns 90-180 degrees."""
    params = GaitParams(cycle_s=float(rng.uniform(0.9, 1.1)), step=0.0, clearance=0.05,
                        arm_swing=0.05, pelvis_yaw=0.02, pelvis_roll=0.02)
    turn = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5 * np.pi, np.pi))
    return _walk(rig, "turn_in_place", fps, 5.0 * scale, rng, params, turn, fingers)


def crouch(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
           fingers: bool = False) -> Motion:
    """Squat down (thighs toward horizontal, heels down, trunk leaning), hold, stand back up;
    the arms come forward for balance."""
    duration = 6.0 * scale
    t = frame_times(duration, fps)
    depth = float(rng.uniform(0.8, 1.0))
    times = [0.12 * duration, 0.4 * duration, 0.6 * duration, 0.88 * duration]
    w = keyframes(t, times, np.array([0.0, depth, depth, 0.0]))
    thigh, shank, pitch = 1.25 * w, 0.55 * w, 0.55 * w  # rad: thigh forward, shank, pelvis
    local = standing_track(len(t), fingers)
    local[:, 0] = axis_rot("y", pitch)
    for side in ("L", "R"):
        local[:, BODY[f"{side}_Hip"]] = hinge_rot(f"{side}_Hip", y=-thigh - pitch)
        local[:, BODY[f"{side}_Knee"]] = hinge_rot(f"{side}_Knee", y=thigh + shank)
    bend_trunk(local, lean=-0.25 * w)
    for side in ("L", "R"):
        sh = BODY[f"{side}_Shoulder"]
        local[:, sh] = hinge_rot(f"{side}_Shoulder", y=-1.1 * w) @ local[:, sh]
    return _place(rig, "crouch", fps, local, rng, fingers)


def hand_frame(side: str, fingers: np.ndarray, palm: np.ndarray) -> np.ndarray:
    """World rotation [3, 3] of a wrist whose fingers point along ``fingers`` and whose palm faces
    ``palm`` (orthogonalised). In the wrist frame the fingers run along +y (left) or -y (right),
    the palm faces -z and the thumb points +x."""
    f = np.asarray(fingers, float) / np.linalg.norm(fingers)
    n = np.asarray(palm, float) - np.dot(palm, f) * f
    n /= np.linalg.norm(n)
    y_axis = f if side == "L" else -f
    z_axis = -n
    x_axis = np.cross(y_axis, z_axis)
    return np.stack([x_axis, y_axis, z_axis], axis=1)


def reach(rig: Rig, fps: float, scale: float, rng: np.random.Generator, side: str,
          direction: str, fingers: bool = True) -> Motion:
    """Reach with one hand (``direction``: 'forward', 'left' or 'right'), close the fingers as if
    grasping, hold, and come back; the trunk leans and turns toward the target."""
    sign = arms.SIDE_SIGN[side]
    jitter = rng.uniform(-0.05, 0.05, 3)
    if direction == "forward":
        offset, lean, bend, twist = np.array([0.48, 0.05 * sign, -0.12]), 0.2, 0.0, 0.1 * sign
        frame = hand_frame(side, [1.0, 0.0, -0.15], [0.0, -sign, 0.0])
    else:
        out = 1.0 if direction == "left" else -1.0
        offset, lean, bend, twist = np.array([0.12, 0.45 * out, -0.05]), 0.05, 0.15 * out, \
            0.2 * out
        frame = hand_frame(side, [0.1, out, -0.1], [1.0, 0.0, 0.0])
    return reach_to(rig, fps, scale, rng, side, offset + jitter, (lean, bend, twist), frame,
                    f"reach_{direction}_{side.lower()}hand", fingers)


def reach_random(rig: Rig, fps: float, scale: float, rng: np.random.Generator, side: str,
                 fingers: bool = True) -> Motion:
    """Reach with one hand to a random point in front (the tabletop's workspace: 0.25-0.5 m
    ahead of the shoulder, up to 0.35 m to either side, 0.05 m above to 0.45 m below it), the
    trunk leaning and turning toward it, the palm facing down or inward at random."""
    sign = arms.SIDE_SIGN[side]
    offset = np.array([rng.uniform(0.25, 0.5), rng.uniform(-0.35, 0.35),
                       rng.uniform(-0.45, 0.05)])
    lean = 0.1 + 0.6 * max(-offset[2], 0.0)          # lower targets: lean further
    bend, twist = 0.3 * offset[1], 0.5 * offset[1] + 0.05 * sign
    fingers_dir = [1.0, 0.3 * offset[1], -0.3 + offset[2]]
    palm = [0.0, -sign, 0.0] if rng.random() < 0.5 else [0.0, 0.0, -1.0]
    frame = hand_frame(side, fingers_dir, palm)
    return reach_to(rig, fps, scale, rng, side, offset, (lean, bend, twist), frame,
                    f"reach_random_{side.lower()}hand", fingers)


def reach_table(rig: Rig, fps: float, scale: float, rng: np.random.Generator, side: str,
                fingers: bool = True, table_height: float = 0.75) -> Motion:
    """Reach one hand down to a point just above a table in front, bending over (trunk lean and
    knee dip) as far as that needs: the tabletop task's pre-grasp workspace (the wrist 0.35-0.6
    m ahead of the standing pelvis, up to 0.3 m to either side, 0.05-0.2 m above a top at
    ``table_height``), which the shoulder-relative ``reach_random`` targets stay above."""
    sign = arms.SIDE_SIGN[side]
    target = np.array([rng.uniform(0.35, 0.6), rng.uniform(-0.3, 0.3),
                       table_height + rng.uniform(0.05, 0.2)])
    bend, twist = 0.3 * target[1], 0.5 * target[1] + 0.05 * sign
    u = bend_over(rig, side, target, bend, twist, fingers)
    fingers_dir = [1.0, 0.3 * target[1], -0.6]
    palm = [0.0, -sign, 0.0] if rng.random() < 0.5 else [0.0, 0.0, -1.0]
    frame = hand_frame(side, fingers_dir, palm)
    return reach_to(rig, fps, scale, rng, side, None, (BEND_LEAN * u, bend, twist), frame,
                    f"reach_table_{side.lower()}hand", fingers, target_w=target,
                    knees=(BEND_THIGH * u, BEND_SHANK * u))


TABLE_REACH = 0.97  # the largest wrist-to-shoulder distance, as a fraction of the arm's length
BEND_LEAN, BEND_THIGH, BEND_SHANK = 0.8, 0.6, 0.35  # rad at a full bend (u = 1): trunk, knees


def bend_over(rig: Rig, side: str, target_w: np.ndarray, bend: float, twist: float,
              fingers: bool) -> float:
    """The smallest bend ``u`` (0-1 in steps of 0.05: trunk lean ``BEND_LEAN * u``, thighs
    ``BEND_THIGH * u`` and shanks ``BEND_SHANK * u`` forward) at which the ``side`` shoulder of
    the body, feet pinned, is within ``TABLE_REACH`` of its arm's length of ``target_w``
    (canonical frame, pelvis at the origin standing); 1 if none is."""
    arm = (np.linalg.norm(rig.offsets[BODY[f"{side}_Elbow"]])
           + np.linalg.norm(rig.offsets[BODY[f"{side}_Wrist"]]))
    for u in np.linspace(0.0, 1.0, 21):
        # frame 0 standing, frame 1 bent: the feet pinned as in the clip
        local, pelvis = bent_track(rig, np.array([0.0, 1.0]), fingers, (BEND_LEAN * u, bend, twist),
                                   (BEND_THIGH * u, BEND_SHANK * u))
        pos, _ = rig.fk(local, pelvis)
        if np.linalg.norm(target_w - pos[1, BODY[f"{side}_Shoulder"]]) <= TABLE_REACH * arm:
            return float(u)
    return 1.0


def bent_track(rig: Rig, w: np.ndarray, fingers: bool, trunk: tuple[float, float, float],
               knees: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """A standing track bent by ``w`` [T] (0-1) times ``trunk`` = (lean, side, twist) rad and
    ``knees`` = (thigh, shank) rad (``knee_dip``), feet flat and pinned: (local [T, 52, 3, 3],
    pelvis [T, 3])."""
    lean, bend, twist = trunk
    local = standing_track(len(w), fingers)
    lean_over(local, lean * w, side=bend * w, twist=twist * w)
    if any(knees):
        knee_dip(local, knees[0] * w, knees[1] * w)
    flat_feet(local)
    return local, ground_and_pin(rig, local)


def reach_to(rig: Rig, fps: float, scale: float, rng: np.random.Generator, side: str,
             offset: np.ndarray | None, trunk: tuple[float, float, float], frame: np.ndarray,
             name: str, fingers: bool = True, target_w: np.ndarray | None = None,
             knees: tuple[float, float] = (0.0, 0.0)) -> Motion:
    """Reach the wrist to ``offset`` (m, from the shoulder, canonical frame), or to the fixed
    point ``target_w`` (canonical frame, the standing pelvis at the origin), with world
    rotation ``frame`` [3, 3], the trunk bent by ``trunk`` = (lean, side, twist) rad at the
    target, and the knees by ``knees`` = (thigh, shank) rad (``knee_dip``); close the fingers,
    hold, come back. Keyframes at 12, 45, 62 and 95 % of the 5 s (x ``scale``)."""
    duration = 5.0 * scale
    t = frame_times(duration, fps)
    times = [0.12 * duration, 0.45 * duration, 0.62 * duration, 0.95 * duration]
    w = keyframes(t, times, np.array([0.0, 1.0, 1.0, 0.0]))
    sign = arms.SIDE_SIGN[side]
    local, pelvis = bent_track(rig, w, fingers, trunk, knees)
    # targets: from the resting wrist to the reach target (relative to the shoulder) and back
    rest_pos, rest_rot = arms.wrist_pose(rig, local, pelvis, side)
    pos, _ = rig.fk(local, pelvis)
    target = (pos[:, BODY[f"{side}_Shoulder"]] + offset if target_w is None
              else np.broadcast_to(np.asarray(target_w, float), rest_pos.shape))
    wrist_w = (1.0 - w[:, None]) * rest_pos + w[:, None] * target
    q_rest = rot.matrix_to_quat(rest_rot)
    q_goal = np.broadcast_to(rot.matrix_to_quat(frame), q_rest.shape)
    hand_rot = rot.quat_to_matrix(rot.quat_slerp(q_rest, q_goal, w))
    arms.arm_ik(rig, local, pelvis, side, wrist_w, hand_rot, np.array([-0.3, 0.6 * sign, -1.0]))
    if fingers:
        closed = np.array([0.8, 0.85, 0.9, 0.88, 0.7])
        curl = hands.curl_track(t, [times[1] - 0.05 * duration, times[1] + 0.08 * duration,
                                    times[2] + 0.05 * duration, times[3]], closed)
        hands.set_fingers(local, side, curl)
    return _place(rig, name, fps, local, rng, fingers, pelvis)


def reach_forward_right(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
                        fingers: bool = True) -> Motion:
    return reach(rig, fps, scale, rng, "R", "forward", fingers)


def reach_left_left(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
                    fingers: bool = True) -> Motion:
    return reach(rig, fps, scale, rng, "L", "left", fingers)


def reach_right_right(rig: Rig, fps: float, scale: float, rng: np.random.Generator,
                      fingers: bool = True) -> Motion:
    return reach(rig, fps, scale, rng, "R", "right", fingers)
