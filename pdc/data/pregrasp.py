"""Pre-grasps from GRAB sequences: the hand pose just before contact, in the object's frame.

Per sequence (docs/objects.md has the rules and their reasons):

* the body is converted to our humanoid exactly as the retargeter does (SMPL-X axis-angle ->
  humanoid axes -> hinge angles, finger angles clipped to their ranges -> MuJoCo FK);
* **contact frame**: the first frame whose ``contact['object']`` labels hold a hand part id;
  without labels, the first frame of the run of frames, with a hand joint within
  ``contact_distance`` of the object's surface, that leads up to the object's first motion;
* **hands used**: a hand is used if any of its 16 joints (wrist and 15 finger joints) is within
  ``hand_use_distance`` of the object's surface at the contact frame;
* **pre-grasp frame**: ``pregrasp_offset_s`` before contact (rounded to frames, at least 0);
* stored for both hands (flags say which are used): the wrist position and orientation and the
  16 hand joints' poses in the object's frame at the pre-grasp, and the 45 finger hinge angles.

Frames: ``_w`` GRAB's world (z up, metres), ``_o`` the object's frame at the pre-grasp (it is
resting then); quaternions (w, x, y, z); hand orientations are our bodies' frames (humanoid axes:
in the T-pose x forward, y left, z up).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from scipy.spatial import cKDTree

from pdc.data import rotations as rot
from pdc.data.grab import MANO_WRIST_REST_S, GrabSequence, object_world_pose
from pdc.data.grab_ids import HAND_IDS
from pdc.data.retarget import to_humanoid_axes
from pdc.humanoid import kinematics as kin
from pdc.humanoid import skeleton as sk

SIDES = sk.SIDES
MOVE_TOL = 0.005  # m: the object has moved once a bounding-box corner is this far from frame 0
# wrist first, then the 15 finger bodies in skeleton order
HAND_BODIES = sk.HAND_WITH_WRIST
HAND_BODY_INDEX = sk.HAND_WITH_WRIST_IDS
FINGER_DOF_INDEX = {s: np.concatenate([np.arange(3 * (b - 1), 3 * b)
                                       for b in HAND_BODY_INDEX[s][1:]]) for s in SIDES}
FINGER_DOF_NAMES = {s: tuple(f"{sk.BODY_NAMES[b]}_{a}" for b in HAND_BODY_INDEX[s][1:]
                             for a in sk.JOINT_AXES[b]) for s in SIDES}


@dataclass(frozen=True)
class PregraspRules:
    """The rules' numbers (``extract_pregrasps`` params)."""

    pregrasp_offset_s: float = 0.1
    hand_use_distance: float = 0.2
    contact_distance: float = 0.015
    wrist_source: str = "hand"  # 'hand': GRAB's MANO hand translation; 'body': humanoid FK


class SurfaceDistance:
    """Distance from points to an object's surface (object frame), to about the sampling
    spacing: a KD-tree over the vertices and ``samples`` area-weighted surface samples."""

    def __init__(self, mesh: trimesh.Trimesh, samples: int = 20000):
        pts = np.asarray(mesh.vertices)
        if len(mesh.faces):
            pts = np.concatenate([pts, trimesh.sample.sample_surface(mesh, samples, seed=0)[0]])
        self.tree = cKDTree(pts)
        self.points = np.asarray(mesh.vertices)

    def __call__(self, pts: np.ndarray) -> np.ndarray:
        """[...] distances (m) of points [..., 3]."""
        dist, _ = self.tree.query(pts.reshape(-1, 3))
        return dist.reshape(pts.shape[:-1])


@dataclass
class Pregrasp:
    """One sequence's pre-grasp. Hand arrays are [2, ...] in ``SIDES`` order (L, R)."""

    name: str
    obj_name: str
    contact_frame: int
    pregrasp_frame: int
    contact_source: str  # 'labels' or 'distance'
    hand_used: np.ndarray  # [2] bool
    label_hands: np.ndarray  # [2] bool: hands whose part ids appear in any contact label
    wrist_pos_o: np.ndarray  # [2, 3]
    wrist_quat_o: np.ndarray  # [2, 4]
    finger_dof: np.ndarray  # [2, 45] hinge angles (FINGER_DOF_NAMES order)
    hand_pos_o: np.ndarray  # [2, 16, 3] wrist + finger joints
    hand_quat_o: np.ndarray  # [2, 16, 4]
    hand_distance: np.ndarray  # [2] nearest hand joint to the surface at the pre-grasp, m
    contact_distance: np.ndarray  # [2] the same at the contact frame
    wrist_gap: float  # m, GRAB's hand wrist vs the humanoid FK wrist at the pre-grasp
    object_pos_w: np.ndarray  # [3] resting pose at the pre-grasp
    object_quat_w: np.ndarray  # [4]
    rest_height: float  # m, object origin above the lowest point of its mesh (resting pose)
    rest_motion: float  # m, how far any mesh vertex moves from frame 0 to the pre-grasp
    table_pos_w: np.ndarray  # [3] (NaN where the sequence has no table)
    table_quat_w: np.ndarray  # [4]
    table_top_z: float  # highest table vertex (NaN without a table mesh)


class NoContact(ValueError):
    """No hand ever reaches the object (by labels or by distance)."""


def humanoid_pose(seq: GrabSequence, model: mujoco.MjModel, skeleton: sk.Skeleton,
                  frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body positions [F, 52, 3], orientations [F, 52, 4] (world) and hinge angles [F, 153]
    of the humanoid at ``frames`` of a GRAB sequence, by the retargeter's conversion (GRAB's
    body is SMPL-X; finger angles clipped to their ranges, as the retargeter does)."""
    aa = seq.fullpose[frames].reshape(len(frames), 55, 3)[:, sk.SMPLX_JOINT_INDEX]
    q_h = to_humanoid_axes(rot.axis_angle_to_quat(aa))
    dof = np.clip(kin.local_quat_to_dof(q_h), sk.DOF_LOWER, sk.DOF_UPPER)
    root_pos = seq.transl[frames] + skeleton.pelvis_rest_s
    pos, quat = kin.forward_kinematics(model, root_pos, q_h[:, 0], dof)
    return pos, quat, dof


def _to_object(pos_w, quat_w, obj_pos, obj_quat):
    """World poses [..., 3] / [..., 4] -> the object's frame (pose ``obj_pos`` [3], [4])."""
    inv = rot.quat_conj(obj_quat)
    return (rot.quat_rotate(np.broadcast_to(inv, pos_w.shape[:-1] + (4,)), pos_w - obj_pos),
            rot.quat_mul(np.broadcast_to(inv, quat_w.shape), quat_w))


def _joints_in_object(body_pos, seq: GrabSequence, frames: np.ndarray) -> np.ndarray:
    """Hand joints [F, 2, 16, 3] in the object's frame at each frame."""
    obj_pos, obj_quat = object_world_pose(seq.obj_orient[frames], seq.obj_transl[frames])
    joints = np.stack([body_pos[:, HAND_BODY_INDEX[s]] for s in SIDES], axis=1)
    inv = np.broadcast_to(rot.quat_conj(obj_quat)[:, None, None], joints.shape[:-1] + (4,))
    return rot.quat_rotate(inv, joints - obj_pos[:, None, None])


def object_motion(seq: GrabSequence, mesh: trimesh.Trimesh) -> np.ndarray:
    """[T] how far (m) the object's bounding-box corners have moved from frame 0."""
    corners = trimesh.bounds.corners(mesh.bounds)  # [8, 3], object frame
    pos, quat = object_world_pose(seq.obj_orient, seq.obj_transl)
    world = rot.quat_rotate(quat[:, None], corners[None]) + pos[:, None]
    return np.linalg.norm(world - world[:1], axis=-1).max(axis=1)


def find_contact(seq: GrabSequence, mesh: trimesh.Trimesh, model, skeleton,
                 surface: SurfaceDistance, rules: PregraspRules) -> tuple[int, str]:
    """(contact frame, 'labels' | 'distance'); ``NoContact`` if there is none.

    By distance: the start of the run of frames, with a hand joint within
    ``contact_distance`` of the surface, that leads up to the first frame the object moves
    (by ``MOVE_TOL``), so a hand passing close by earlier does not count; if no hand is close
    then, the first close frame at all."""
    if seq.contact_object is not None:
        hand_ids = np.array(HAND_IDS["L"] + HAND_IDS["R"])
        touching = np.isin(seq.contact_object, hand_ids).any(axis=1)
        if touching.any():
            return int(np.argmax(touching)), "labels"
    frames = np.arange(seq.num_frames)
    pos, _, _ = humanoid_pose(seq, model, skeleton, frames)
    dist = surface(_joints_in_object(pos, seq, frames)).min(axis=(1, 2))  # [T]
    close = dist <= rules.contact_distance
    if not close.any():
        raise NoContact(f"{seq.path}: no hand within {rules.contact_distance} m of the object "
                        f"(closest {dist.min():.3f} m) and no hand contact labels")
    moved = object_motion(seq, mesh) > MOVE_TOL
    lift = int(np.argmax(moved)) if moved.any() else seq.num_frames - 1
    if not close[lift]:
        return int(np.argmax(close)), "distance"
    start = lift
    while start > 0 and close[start - 1]:
        start -= 1
    return start, "distance"


def extract_pregrasp(seq: GrabSequence, mesh: trimesh.Trimesh, model: mujoco.MjModel,
                     skeleton: sk.Skeleton, rules: PregraspRules,
                     surface: SurfaceDistance | None = None,
                     table_mesh: trimesh.Trimesh | None = None) -> Pregrasp:
    """The pre-grasp of one sequence; ``mesh`` is the object's canonical mesh (its frame)."""
    surface = surface or SurfaceDistance(mesh)
    contact, source = find_contact(seq, mesh, model, skeleton, surface, rules)
    pre = max(0, contact - int(round(rules.pregrasp_offset_s * seq.fps)))
    frames = np.array([pre, contact])
    pos, quat, dof = humanoid_pose(seq, model, skeleton, frames)
    joints_o = _joints_in_object(pos, seq, frames)  # [2 frames, 2 sides, 16, 3]
    near = surface(joints_o).min(axis=-1)  # [2 frames, 2 sides]
    hand_used = near[1] <= rules.hand_use_distance

    obj_pos, obj_quat = object_world_pose(seq.obj_orient[pre], seq.obj_transl[pre])
    wrist_gap = 0.0
    hand_pos_w = np.stack([pos[0, HAND_BODY_INDEX[s]] for s in SIDES])  # [2, 16, 3]
    for i, s in enumerate(SIDES):
        if rules.wrist_source == "hand" and s in seq.hand_transl:
            wrist = seq.hand_transl[s][pre] + MANO_WRIST_REST_S[s]
            shift = wrist - hand_pos_w[i, 0]
            wrist_gap = max(wrist_gap, float(np.linalg.norm(shift)))
            hand_pos_w[i] += shift  # the whole hand moves with its wrist
    hand_quat_w = np.stack([quat[0, HAND_BODY_INDEX[s]] for s in SIDES])
    hand_pos_o, hand_quat_o = _to_object(hand_pos_w, hand_quat_w, obj_pos, obj_quat)
    hand_quat_o = rot.quat_normalize(hand_quat_o)

    rest_rot = rot.quat_to_matrix(obj_quat)
    verts_w = mesh.vertices @ rest_rot.T
    first_pos, first_quat = object_world_pose(seq.obj_orient[0], seq.obj_transl[0])
    first_w = mesh.vertices @ rot.quat_to_matrix(first_quat).T + first_pos
    rest_motion = float(np.linalg.norm(first_w - (verts_w + obj_pos), axis=1).max())

    table_pos = np.full(3, np.nan)
    table_quat = np.full(4, np.nan)
    table_top = np.nan
    if seq.table_transl is not None and seq.table_orient is not None:
        table_pos, table_quat = object_world_pose(seq.table_orient[pre], seq.table_transl[pre])
        if table_mesh is not None:
            top = table_mesh.vertices @ rot.quat_to_matrix(table_quat).T + table_pos
            table_top = float(top[:, 2].max())
    return Pregrasp(
        name=seq.name, obj_name=seq.obj_name, contact_frame=contact, pregrasp_frame=pre,
        contact_source=source, hand_used=hand_used, label_hands=label_hands(seq),
        wrist_pos_o=hand_pos_o[:, 0], wrist_quat_o=hand_quat_o[:, 0],
        finger_dof=np.stack([dof[0, FINGER_DOF_INDEX[s]] for s in SIDES]),
        hand_pos_o=hand_pos_o, hand_quat_o=hand_quat_o,
        hand_distance=surface(hand_pos_o).min(axis=-1), contact_distance=near[1],
        wrist_gap=wrist_gap, object_pos_w=obj_pos, object_quat_w=obj_quat,
        rest_height=float(-verts_w[:, 2].min()), rest_motion=rest_motion,
        table_pos_w=table_pos, table_quat_w=table_quat, table_top_z=table_top)


def label_hands(seq: GrabSequence) -> np.ndarray:
    """[2] bool: which hands' part ids appear anywhere in the object contact labels."""
    if seq.contact_object is None:
        return np.zeros(2, dtype=bool)
    present = np.unique(seq.contact_object)
    return np.array([np.isin(present, HAND_IDS[s]).any() for s in SIDES])


def place_hand_qpos(model: mujoco.MjModel, side: str, wrist_pos_w: np.ndarray,
                    wrist_quat_w: np.ndarray, finger_dof: np.ndarray,
                    dof_pos: np.ndarray | None = None) -> np.ndarray:
    """qpos [7 + 153] of the free-root humanoid ``model`` that puts its ``side`` wrist exactly
    at ``wrist_pos_w`` / ``wrist_quat_w`` with finger hinge angles ``finger_dof`` [45]: the
    rest of the body (``dof_pos`` [153], default the T-pose) is moved rigidly with the root."""
    dof = np.zeros(sk.NUM_DOFS) if dof_pos is None else np.array(dof_pos, dtype=np.float64)
    dof[FINGER_DOF_INDEX[side]] = finger_dof
    pos, quat = kin.forward_kinematics(model, np.zeros((1, 3)),
                                       np.array([[1.0, 0.0, 0.0, 0.0]]), dof[None])
    wrist = sk.BODY_NAMES.index(f"{side}_Wrist")
    root_quat = rot.quat_normalize(rot.quat_mul(np.asarray(wrist_quat_w, dtype=np.float64),
                                                rot.quat_conj(quat[0, wrist])))
    root_pos = wrist_pos_w - rot.quat_rotate(root_quat, pos[0, wrist])
    return np.concatenate([root_pos, root_quat, dof])
