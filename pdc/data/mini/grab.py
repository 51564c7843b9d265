"""GRAB-like grasp sequences: reach a primitive on a table, close the fingers, lift it, put it
back, let go; written in GRAB's own ``.npz`` layout.

Composition happens in a canonical frame (subject at the origin facing +x); the whole scene
(body, object, table) is then turned to a random heading. Object contacts come from the hand
surface points of ``grasp`` (our fingers' capsules and palm), labelled with GRAB's part ids.

File format notes (GRAB's conventions, kept on purpose):
* every entry is a 0-d array; ``body``, ``lhand``, ``rhand``, ``object``, ``table`` and
  ``contact`` hold dicts (``np.load(path, allow_pickle=True)[key].item()``);
* object and table vertices in the world are ``v @ R(global_orient) + transl`` (GRAB's
  ``ObjectModel``), so ``global_orient`` is the axis-angle of the *transpose* of the world
  rotation;
* ``left_hand_pose`` / ``right_hand_pose`` / ``hand_pose`` should be 24 MANO PCA coefficients;
  without MANO's licensed basis they hold the first 24 numbers of the 45-D hand pose
  (a stand-in; ``fullpose`` carries the real hand pose).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pdc.data import rotations as rot
from pdc.data.mini import arms, grasp, hands
from pdc.data.mini.amass_format import C, full_pose, to_smpl
from pdc.data.mini.grounding import ground_and_pin
from pdc.data.mini.motions import hand_frame, lean_over, standing_track
from pdc.data.mini.objects import OBJECTS, TABLE_TOP, Primitive
from pdc.data.mini.pose import (BODY, Motion, Rig, axis_rot, flat_feet, frame_times,
                                keyframes, yaw_transform)
from pdc.data.npz import save_npz

MESH_DIR = "tools/object_meshes/contact_meshes"  # relative to the dataset root
TABLE_NAME = "table"
GRAB_FPS = 120.0
N_COMPS = 24
# MANO's wrist joint in its rest pose (SMPL axes, m), approximate: a hand dict's ``transl`` is
# the wrist position minus this (MANO adds ``transl`` to the rest-pose joints, like SMPL).
MANO_WRIST_REST = {"L": np.array([-0.0957, 0.0064, 0.0062]),
                   "R": np.array([0.0957, 0.0064, 0.0062])}
# the seconds of one sequence (times ``scale``): rest, reach, approach, close, lift, hold,
# put down, open, retreat, rest
PHASES = (0.5, 1.3, 0.5, 0.5, 1.0, 0.5, 1.0, 0.5, 0.5, 1.2)
OBJECT_X = 0.36  # m in front of the pelvis (canonical frame)
EDGE_TO_OBJECT = 0.1  # m from the table's near edge to the object
REACH = 0.93  # fraction of the arm (shoulder to wrist) used at the grasp


@dataclass(frozen=True)
class GraspSpec:
    """One sequence: subject folder, object, hands ('R', 'L' or 'LR'), grasp style ('side': palm
    toward the object's side, thumb up; 'top': palm down on it), ``shift``: how far past the
    palm centre, along the fingers, the object's centre sits (m), and ``rise``: how far the palm
    centre sits above it toward the thumb (m); ``pitch``: how far the fingers point down."""

    subject: str
    obj: str
    hands: str
    style: str
    shift: float
    gender: str
    rise: float = 0.0
    pitch: float = 0.15  # rad the fingers point below horizontal
    intent: str = "lift"

    @property
    def relpath(self) -> str:
        return f"{self.subject}/{self.obj}_{self.intent}.npz"


SEQUENCES: tuple[GraspSpec, ...] = (
    GraspSpec("s1", "cylindersmall", "R", "side", 0.012, "male", rise=0.015, pitch=0.25),
    GraspSpec("s1", "cubesmall", "R", "top", 0.04, "male", pitch=0.05),
    GraspSpec("s2", "cylindermedium", "L", "side", 0.012, "female", rise=0.02, pitch=0.25),
    GraspSpec("s2", "torusmedium", "L", "top", 0.09 + 0.035, "female", pitch=0.05),
    GraspSpec("s3", "spheremedium", "LR", "side", 0.01, "male", rise=0.02, pitch=0.0),
)


def grasp_frame(side: str, style: str, pitch: float) -> np.ndarray:
    """World wrist rotation [3, 3] of a grasp (canonical frame: facing +x), fingers ``pitch``
    rad below horizontal and turned a little toward the midline."""
    inward = -arms.SIDE_SIGN[side]  # toward the body's midline
    fingers = [1.0, 0.2 * inward, -np.tan(pitch)]
    if style == "side":
        return hand_frame(side, fingers, [0.0, inward, 0.0])
    return hand_frame(side, fingers, [0.0, 0.0, -1.0])


def object_in_wrist(rig: Rig, side: str, prim: Primitive, hand_rot: np.ndarray, shift: float,
                    rise: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(centre [3], rotation [3, 3]) of an upright object in the wrist frame: resting against the
    flat hand, its centre ``shift`` past the palm centre along the fingers and ``rise`` below it
    (against the thumb)."""
    rot_wr = hand_rot.T  # the object is upright in the world
    return grasp.rest_against_palm(rig, side, prim, rot_wr, shift, rise), rot_wr


def _reachable_lean(rig: Rig, spec: GraspSpec, prim: Primitive, table_height: float,
                    offsets: dict, y_c: float) -> float:
    """The smallest trunk lean (rad) at which every grasping hand reaches the object at
    ``OBJECT_X`` within ``REACH`` of its arm length (the largest lean tried if none does)."""
    centre = np.array([OBJECT_X, y_c, table_height + prim.half_height])
    arm = (np.linalg.norm(rig.offsets[BODY["L_Elbow"]])
           + np.linalg.norm(rig.offsets[BODY["L_Wrist"]]))
    leans = np.linspace(0.0, 0.9, 19)
    for lean in leans:
        local = standing_track(1, False)
        lean_over(local, lean)
        flat_feet(local)
        pos, _ = rig.fk(local, ground_and_pin(rig, local, pin=False))
        dists = [np.linalg.norm(centre - offsets[s] - pos[0, BODY[f"{s}_Shoulder"]])
                 for s in spec.hands]
        if max(dists) <= REACH * arm:
            return float(lean)
    return float(leans[-1])


@dataclass
class GraspScene:
    """A composed sequence in the world: body motion, object and table poses (world rotation
    [T, 3, 3] and position [T, 3]), contacts [T, V] (GRAB ids, object vertices) and the spec."""

    spec: GraspSpec
    motion: Motion
    obj_rot: np.ndarray
    obj_pos: np.ndarray
    table_rot: np.ndarray
    table_pos: np.ndarray
    contact_object: np.ndarray


def compose(rig: Rig, spec: GraspSpec, obj_verts: np.ndarray, table_height: float,
            scale: float, rng: np.random.Generator) -> GraspScene:
    """Build one grasp sequence (GRAB's rate, 120 Hz). ``obj_verts`` [V, 3]: mesh vertices."""
    prim = OBJECTS[spec.obj]
    bounds = np.cumsum((0.0,) + PHASES) * scale
    t = frame_times(bounds[-1], GRAB_FPS)
    num = len(t)
    frames = {side: grasp_frame(side, spec.style, spec.pitch) for side in spec.hands}
    in_wrist = {s: object_in_wrist(rig, s, prim, frames[s], spec.shift, spec.rise)
                for s in spec.hands}
    offsets = {s: frames[s] @ in_wrist[s][0] for s in spec.hands}  # wrist -> object centre
    y_c = {"R": -0.18, "L": 0.18, "LR": 0.0}[spec.hands] + float(rng.uniform(-0.03, 0.03))
    lean = _reachable_lean(rig, spec, prim, table_height, offsets, y_c)
    obj_x = OBJECT_X + float(rng.uniform(-0.02, 0.0))
    centre = np.array([obj_x, y_c, table_height + prim.half_height])

    # trunk: lean in while reaching, stay, straighten while retreating
    w_body = keyframes(t, [bounds[1], bounds[2], bounds[9], bounds[10]], [0, 1, 1, 0])
    local = standing_track(num, True)
    lean_over(local, lean * w_body, twist=0.1 * {"R": 1, "L": -1, "LR": 0}[spec.hands] * w_body)
    flat_feet(local)
    pelvis = ground_and_pin(rig, local)
    lift = np.array([-0.04, 0.0, float(rng.uniform(0.15, 0.22))])
    # wrist path of the task: pre-grasp -> grasp -> lifted -> grasp -> pre-grasp
    task_times = [bounds[2], bounds[3], bounds[4], bounds[5], bounds[6], bounds[7],
                  bounds[8], bounds[9]]
    open_curl = np.array(hands.OPEN)
    for side in spec.hands:
        hand_rot = frames[side]
        grasp_w = centre - offsets[side]
        back = -hand_rot[:, 1] * arms.SIDE_SIGN[side]  # against the fingers
        pre = grasp_w + 0.07 * back + np.array([0.0, 0.0, 0.04])
        task = keyframes(t, task_times, np.stack([pre, grasp_w, grasp_w, grasp_w + lift,
                                                  grasp_w + lift, grasp_w, grasp_w, pre]))
        rest_pos, rest_rot = arms.wrist_pose(rig, local, pelvis, side)
        w = keyframes(t, [bounds[1], bounds[2], bounds[9], bounds[10]], [0, 1, 1, 0])
        wrist_w = (1 - w[:, None]) * rest_pos + w[:, None] * task
        q_rest = rot.matrix_to_quat(rest_rot)
        q_goal = np.broadcast_to(rot.matrix_to_quat(hand_rot), q_rest.shape)
        wrist_rot = rot.quat_to_matrix(rot.quat_slerp(q_rest, q_goal, w))
        pole = np.array([-0.4, 0.8 * arms.SIDE_SIGN[side], -1.0])
        arms.arm_ik(rig, local, pelvis, side, wrist_w, wrist_rot, pole)
        closed = grasp.close_fingers(rig, side, prim, *in_wrist[side])
        curl = keyframes(t, [bounds[1], bounds[2], bounds[3], bounds[4], bounds[7], bounds[8],
                             bounds[9], bounds[10]],
                         np.stack([np.full(5, hands.RELAXED), open_curl, open_curl, closed,
                                   closed, open_curl, open_curl, np.full(5, hands.RELAXED)]))
        hands.set_fingers(local, side, curl)

    # the object rides with the (first) grasping hand while the fingers are closed
    lead = spec.hands[0] if spec.hands != "LR" else "R"
    pos, rots = rig.fk(local, pelvis)
    wrist = BODY[f"{lead}_Wrist"]
    c_wr, r_wr = in_wrist[lead]
    obj_pos = pos[:, wrist] + np.einsum("tij,j->ti", rots[:, wrist], c_wr)
    obj_rot = rots[:, wrist] @ r_wr
    held = (t >= bounds[4]) & (t <= bounds[7])
    first, last = np.argmax(held), len(held) - 1 - np.argmax(held[::-1])
    obj_pos[:first], obj_rot[:first] = obj_pos[first], obj_rot[first]
    obj_pos[last:], obj_rot[last:] = obj_pos[last], obj_rot[last]

    verts_w = obj_pos[:, None] + np.einsum("tij,vj->tvi", obj_rot, obj_verts)
    near = np.where((t >= bounds[3]) & (t <= bounds[8]))[0]
    surfaces = [grasp.hand_surface(rig, s) for s in spec.hands]
    contact = grasp.label_contacts(surfaces, pos, rots, verts_w, near)

    motion = Motion(spec.relpath, GRAB_FPS, local, pelvis, True)
    yaw = float(rng.uniform(-np.pi, np.pi))
    shift = rng.uniform(-0.3, 0.3, 2)
    turn = axis_rot("z", np.array(yaw))
    table_pos = np.array([obj_x + 0.5 * TABLE_TOP[0] - EDGE_TO_OBJECT, 0.0, 0.0]) @ turn.T
    table_pos[:2] += shift
    obj_pos = obj_pos @ turn.T
    obj_pos[:, :2] += shift
    return GraspScene(spec, yaw_transform(motion, yaw, shift), turn @ obj_rot, obj_pos,
                      np.broadcast_to(turn, (num, 3, 3)).copy(), np.tile(table_pos, (num, 1)),
                      contact)


def _as_object(value) -> np.ndarray:
    out = np.empty((), dtype=object)
    out[()] = value
    return out


def _grab_orient(world_rot: np.ndarray) -> np.ndarray:
    """GRAB ``global_orient`` of an object: axis-angle of the transposed world rotation."""
    return rot.quat_to_axis_angle(rot.matrix_to_quat(np.swapaxes(world_rot, -1, -2)))


def write_sequence(path: Path, rig: Rig, scene: GraspScene, dtype: type = np.float32) -> Path:
    """Write one GRAB sequence ``.npz`` (see the module notes for the layout)."""
    motion, spec = scene.motion, scene.spec
    num = motion.num_frames
    joints, trans = to_smpl(motion.local_h, motion.pelvis_w)
    fullpose = full_pose(joints, "smplx")
    f32 = lambda a: np.ascontiguousarray(a, dtype=dtype)  # noqa: E731
    body = {"params": {
        "transl": f32(trans), "global_orient": f32(fullpose[:, :3]),
        "body_pose": f32(fullpose[:, 3:66]), "jaw_pose": f32(fullpose[:, 66:69]),
        "leye_pose": f32(fullpose[:, 69:72]), "reye_pose": f32(fullpose[:, 72:75]),
        "left_hand_pose": f32(fullpose[:, 75:75 + N_COMPS]),
        "right_hand_pose": f32(fullpose[:, 120:120 + N_COMPS]),
        "expression": np.zeros((num, 10), dtype=dtype), "fullpose": f32(fullpose)}}
    pos, rots = rig.fk(motion.local_h, motion.pelvis_w)
    hand_dicts = {}
    for side, start in (("L", 75), ("R", 120)):
        wrist = BODY[f"{side}_Wrist"]
        orient = rot.quat_to_axis_angle(rot.matrix_to_quat(rots[:, wrist] @ C))
        pose45 = fullpose[:, start:start + 45]
        hand_dicts[side] = {"params": {
            "global_orient": f32(orient), "hand_pose": f32(pose45[:, :N_COMPS]),
            "transl": f32(pos[:, wrist] - MANO_WRIST_REST[side]), "fullpose": f32(pose45)}}
    obj = {"params": {"transl": f32(scene.obj_pos),
                      "global_orient": f32(_grab_orient(scene.obj_rot))},
           "object_mesh": f"{MESH_DIR}/{spec.obj}.ply"}
    table = {"params": {"transl": f32(scene.table_pos),
                        "global_orient": f32(_grab_orient(scene.table_rot))},
             "table_mesh": f"{MESH_DIR}/{TABLE_NAME}.ply"}
    contact = {"body": grasp.body_contacts(scene.contact_object),
               "object": scene.contact_object}
    return save_npz(
        path, allow_pickle=True, gender=np.array(spec.gender), sbj_id=np.array(spec.subject),
        obj_name=np.array(spec.obj), motion_intent=np.array(spec.intent),
        framerate=np.array(GRAB_FPS), n_frames=np.array(num), n_comps=np.array(N_COMPS),
        body=_as_object(body), lhand=_as_object(hand_dicts["L"]),
        rhand=_as_object(hand_dicts["R"]), object=_as_object(obj), table=_as_object(table),
        contact=_as_object(contact))
