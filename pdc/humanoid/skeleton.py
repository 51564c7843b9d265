"""The SMPL-X kinematic tree of our humanoid: names, order, offsets, joint axes and ranges.

Frames: the humanoid is built in a T-pose with every joint frame aligned to the world axes,
x forward, y left, z up (``_h`` in names: humanoid axes). The SMPL family of body models uses
x left, y up, z forward (``_s``: SMPL axes); ``SMPL_TO_HUMANOID`` is the one fixed change of basis
between them, so a joint-local rotation ``R_s`` from AMASS becomes ``C @ R_s @ C.T`` here.

Body order is MuJoCo's depth-first order (body 0 of the humanoid is the pelvis; MuJoCo's world
body comes before it in a compiled model). Every non-root body has three hinges whose order
(``JOINT_AXES``) is chosen per body so that the middle axis is the one with the smallest range of
motion, keeping the Euler decomposition away from gimbal lock (see docs/humanoid.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FINGERS = ("Index", "Middle", "Pinky", "Ring", "Thumb")


def _arm(side: str) -> list[str]:
    names = [f"{side}_Thorax", f"{side}_Shoulder", f"{side}_Elbow", f"{side}_Wrist"]
    for finger in FINGERS:
        names += [f"{side}_{finger}{k}" for k in (1, 2, 3)]
    return names


BODY_NAMES: tuple[str, ...] = tuple(
    ["Pelvis", "L_Hip", "L_Knee", "L_Ankle", "L_Toe", "R_Hip", "R_Knee", "R_Ankle", "R_Toe",
     "Torso", "Spine", "Chest", "Neck", "Head"] + _arm("L") + _arm("R")
)
NUM_BODIES = len(BODY_NAMES)  # 52
NUM_DOFS = 3 * (NUM_BODIES - 1)  # 153


def _parent_name(name: str) -> str | None:
    fixed = {"Pelvis": None, "L_Hip": "Pelvis", "R_Hip": "Pelvis", "Torso": "Pelvis",
             "Spine": "Torso", "Chest": "Spine", "Neck": "Chest", "Head": "Neck",
             "L_Thorax": "Chest", "R_Thorax": "Chest"}
    if name in fixed:
        return fixed[name]
    side, part = name[:1], name[2:]
    chain = {"Knee": "Hip", "Ankle": "Knee", "Toe": "Ankle", "Shoulder": "Thorax",
             "Elbow": "Shoulder", "Wrist": "Elbow"}
    if part in chain:
        return f"{side}_{chain[part]}"
    k = int(part[-1])
    return f"{side}_Wrist" if k == 1 else f"{side}_{part[:-1]}{k - 1}"


PARENTS: tuple[int, ...] = tuple(
    -1 if _parent_name(n) is None else BODY_NAMES.index(_parent_name(n)) for n in BODY_NAMES
)

# Index of each of our bodies in the SMPL-X joint list (55 joints: 22 body, jaw, 2 eyes,
# 15 left-hand and 15 right-hand joints). SMPL-H has the same body joints and its hands at 22/37.
_SMPL_BODY = {"Pelvis": 0, "L_Hip": 1, "R_Hip": 2, "Torso": 3, "L_Knee": 4, "R_Knee": 5,
              "Spine": 6, "L_Ankle": 7, "R_Ankle": 8, "Chest": 9, "L_Toe": 10, "R_Toe": 11,
              "Neck": 12, "L_Thorax": 13, "R_Thorax": 14, "Head": 15, "L_Shoulder": 16,
              "R_Shoulder": 17, "L_Elbow": 18, "R_Elbow": 19, "L_Wrist": 20, "R_Wrist": 21}
_HAND_ORDER = [f"{f}{k}" for f in FINGERS for k in (1, 2, 3)]  # MANO joint order


def _smpl_index(name: str, left_hand_start: int, right_hand_start: int) -> int:
    if name in _SMPL_BODY:
        return _SMPL_BODY[name]
    start = left_hand_start if name.startswith("L_") else right_hand_start
    return start + _HAND_ORDER.index(name[2:])


SMPLX_JOINT_INDEX = np.array([_smpl_index(n, 25, 40) for n in BODY_NAMES])
SMPLH_JOINT_INDEX = np.array([_smpl_index(n, 22, 37) for n in BODY_NAMES])
HAND_BODIES_L = tuple(n for n in BODY_NAMES if n.startswith("L_") and n[2:] in _HAND_ORDER)
HAND_BODIES_R = tuple(n for n in BODY_NAMES if n.startswith("R_") and n[2:] in _HAND_ORDER)
HAND_BODY_IDS = np.array([BODY_NAMES.index(n) for n in HAND_BODIES_L + HAND_BODIES_R])  # 30
# Body pairs (not parent and child, which MuJoCo filters itself) whose capsules overlap in
# ordinary poses: the upper arms sink into the chest and spine capsules whenever the arms are
# down or reach across (in ~90 % of the mini reference frames, up to 64 mm), and the thumb's
# middle segment touches the wrist capsule in a closed grip. They never collide.
SELF_COLLISION_EXCLUDES = tuple(
    [(trunk, f"{s}_Shoulder") for s in ("L", "R") for trunk in ("Torso", "Spine", "Chest")]
    + [(f"{s}_Wrist", f"{s}_Thumb{k}") for s in ("L", "R") for k in (2, 3)])
# PHC-X's termination bodies: every body but the toes and the finger segments (a finger or a
# toe off its reference is no fall; PHC's reset bodies leave the toes out too).
TERMINATION_BODIES = tuple(n for n in BODY_NAMES
                           if not n.endswith("Toe") and n not in HAND_BODIES_L + HAND_BODIES_R)
SIDES = ("L", "R")  # the hand axis of every [..., 2, ...] hand array
# each hand as 16 bodies: its wrist, then its 15 finger bodies in skeleton order
HAND_WITH_WRIST = {"L": ("L_Wrist",) + HAND_BODIES_L, "R": ("R_Wrist",) + HAND_BODIES_R}
HAND_WITH_WRIST_IDS = {s: np.array([BODY_NAMES.index(n) for n in HAND_WITH_WRIST[s]])
                       for s in SIDES}

# x forward, y left, z up  <-  x left, y up, z forward
SMPL_TO_HUMANOID = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

# Default offsets of each body from its parent in the T-pose, humanoid axes, metres: a mean-shape
# adult about 1.72 m tall, from anthropometric segment lengths (left side; the right mirrors y).
_LEFT_OFFSETS = {
    "Hip": (0.0, 0.085, -0.09), "Knee": (0.0, 0.005, -0.38), "Ankle": (-0.04, -0.005, -0.40),
    "Toe": (0.119, 0.02, -0.056),
    "Thorax": (-0.035, 0.075, 0.12), "Shoulder": (-0.01, 0.10, 0.03), "Elbow": (-0.02, 0.26, 0.0),
    "Wrist": (0.0, 0.25, 0.0),
    "Index1": (0.03, 0.09, 0.0), "Index2": (0.0, 0.038, 0.0), "Index3": (0.0, 0.024, 0.0),
    "Middle1": (0.008, 0.095, 0.0), "Middle2": (0.0, 0.042, 0.0), "Middle3": (0.0, 0.027, 0.0),
    "Pinky1": (-0.036, 0.075, -0.005), "Pinky2": (0.0, 0.028, 0.0), "Pinky3": (0.0, 0.018, 0.0),
    "Ring1": (-0.014, 0.088, -0.002), "Ring2": (0.0, 0.038, 0.0), "Ring3": (0.0, 0.026, 0.0),
    "Thumb1": (0.028, 0.022, -0.018), "Thumb2": (0.022, 0.024, -0.004),
    "Thumb3": (0.018, 0.02, 0.0),
}
_CENTRE_OFFSETS = {"Pelvis": (0.0, 0.0, 0.0), "Torso": (-0.025, 0.0, 0.105),
                   "Spine": (0.0, 0.0, 0.135), "Chest": (0.025, 0.0, 0.055),
                   "Neck": (-0.04, 0.0, 0.215), "Head": (0.05, 0.0, 0.065)}
# Length of the last finger segment past its joint (fingertip), metres.
FINGERTIP = {"Index": 0.022, "Middle": 0.024, "Pinky": 0.019, "Ring": 0.022, "Thumb": 0.025}
# The body model's pelvis joint in its own rest pose (SMPL axes, metres): AMASS's `trans` is the
# model origin, and the pelvis sits at trans + this. Approximate SMPL-X neutral mean shape.
DEFAULT_PELVIS_REST_S = (0.003, -0.351, 0.012)


def default_offsets() -> np.ndarray:
    """[52, 3] offsets of each body from its parent, humanoid axes, metres (pelvis row: zero)."""
    out = np.zeros((NUM_BODIES, 3))
    for i, name in enumerate(BODY_NAMES):
        if name in _CENTRE_OFFSETS:
            out[i] = _CENTRE_OFFSETS[name]
        else:
            x, y, z = _LEFT_OFFSETS[name[2:]]
            out[i] = (x, y if name[0] == "L" else -y, z)
    return out


def joint_axes(name: str) -> str:
    """Hinge order of a body ('xyz' = hinge about x nearest the parent, then y, then z).

    The middle hinge is the one whose range is smallest, so the Euler decomposition stays away
    from gimbal lock: legs and spine flex about y (middle x: ab/adduction, lateral bend); the
    shoulder lowers the arm about x and swings it about z (middle y: humeral twist); the elbow
    flexes about z and twists about y (middle x); the wrist flexes about x and twists about y
    (middle z: deviation); fingers flex about x (middle y: twist).
    """
    part = name[2:] if name[1] == "_" else name
    if part in ("Hip", "Knee", "Ankle", "Toe", "Torso", "Spine", "Chest", "Neck", "Head"):
        return "yxz"
    if part == "Elbow":
        return "zxy"
    if part == "Wrist":
        return "xzy"
    return "xyz"  # pelvis (unused: free joint), thorax, shoulder, fingers


JOINT_AXES: tuple[str, ...] = tuple(joint_axes(n) for n in BODY_NAMES)
DOF_NAMES: tuple[str, ...] = tuple(
    f"{n}_{a}" for n, axes in zip(BODY_NAMES[1:], JOINT_AXES[1:]) for a in axes
)

# PD gains per body (PHC's starting point): (kp, kd)
def pd_gains(name: str) -> tuple[float, float]:
    part = name[2:] if name[1] == "_" else name
    if part in ("Hip", "Knee", "Ankle"):
        return 800.0, 80.0
    if part == "Toe":
        return 500.0, 50.0
    if part in ("Torso", "Spine", "Chest"):
        return 1000.0, 100.0
    if part in ("Neck", "Head", "Thorax", "Shoulder", "Elbow"):
        return 500.0, 50.0
    if part == "Wrist":
        return 300.0, 30.0
    return 100.0, 10.0  # fingers


def joint_range(name: str, axis: str) -> tuple[float, float]:
    """Hinge range in radians. Body joints: +-pi (no anatomical limit: the reference motion is kept
    as captured). Fingers: an anatomical envelope, flexion toward the palm with a little
    hyper-extension, spread and twist wide enough for captured MANO hand poses (whose Euler
    decomposition puts up to ~0.9 rad into the twist of the pinky); thumbs wide on every axis."""
    part = name[2:] if name[1] == "_" else name
    if part[:-1] not in FINGERS:
        return -np.pi, np.pi
    if part.startswith("Thumb"):
        return -2.2, 2.2
    if axis == "x":  # flexion: the left hand curls about -x, the right about +x
        lo, hi = (-1.9, 0.6) if part.endswith("1") else (-2.0, 0.7)
        return (lo, hi) if name[0] == "L" else (-hi, -lo)
    if axis == "z":  # spread in the palm's plane
        return -0.7, 0.7
    return -1.0, 1.0  # twist about the finger


@dataclass(frozen=True)
class Skeleton:
    """Bone offsets of one body shape. ``offsets_h`` [52, 3]; ``pelvis_rest_s`` [3]."""

    offsets_h: np.ndarray
    pelvis_rest_s: np.ndarray

    @staticmethod
    def default() -> "Skeleton":
        return Skeleton(default_offsets(), np.array(DEFAULT_PELVIS_REST_S))

    @staticmethod
    def from_smplx(path: str) -> "Skeleton":
        """Offsets from a user's SMPL-X model file (``v_template``, ``J_regressor``,
        ``kintree_table``): exact mean-shape joints of that model."""
        from pdc.humanoid.smplx_model import skeleton_from_smplx

        return skeleton_from_smplx(path)


DOF_LOWER = np.array([joint_range(n, a)[0] for n, ax in zip(BODY_NAMES[1:], JOINT_AXES[1:])
                      for a in ax])
DOF_UPPER = np.array([joint_range(n, a)[1] for n, ax in zip(BODY_NAMES[1:], JOINT_AXES[1:])
                      for a in ax])
