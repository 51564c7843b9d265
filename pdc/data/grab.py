"""Reading GRAB sequences (pickled dicts in ``.npz``) through the restricted unpickler.

A GRAB sequence holds ``body``, ``lhand``, ``rhand``, ``object``, ``table`` and ``contact``, each a
0-d object array holding a dict, beside scalars (``framerate``, ``n_frames``, ``obj_name``, ...).
``safe_npz.load_npz`` reads them without letting a crafted file run code.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pdc.data import rotations as rot
from pdc.data.safe_npz import UnsafePickleError, load_npz
from pdc.humanoid import skeleton as sk

log = logging.getLogger(__name__)

# Our 30 hand bodies (skeleton.HAND_BODY_IDS order) in GRAB's SMPL-X ``fullpose`` joint list.
_HAND_JOINTS = sk.SMPLX_JOINT_INDEX[sk.HAND_BODY_IDS]


@dataclass
class HandClip:
    """Finger motion of one GRAB sequence: ``hands_aa`` [T, 30, 3] axis-angle, SMPL axes, in
    ``skeleton.HAND_BODY_IDS`` order (15 left then 15 right)."""

    name: str
    fps: float
    hands_aa: np.ndarray


def read_grab(path: str | Path, keys: list[str] | None = None) -> dict:
    """A GRAB sequence as a dict (dict entries unwrapped); ``ValueError`` naming the file."""
    path = Path(path)
    seq = load_npz(path, keys)
    for key in keys or ("body", "framerate"):
        if key not in seq:
            raise ValueError(f"{path}: not a GRAB sequence, missing '{key}'")
    return seq


def read_hand_clip(path: str | Path, root: str | Path | None = None) -> HandClip:
    """The hand part of ``body['params']['fullpose']`` of one GRAB sequence."""
    path = Path(path)
    seq = read_grab(path, ["body", "framerate"])
    body = seq["body"]
    try:
        fullpose = np.asarray(body["params"]["fullpose"], dtype=np.float64)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: body['params']['fullpose'] missing") from exc
    if fullpose.ndim != 2 or fullpose.shape[1] != 165 or fullpose.shape[0] < 2:
        raise ValueError(f"{path}: fullpose has shape {fullpose.shape}, expected (T>=2, 165)")
    if not np.isfinite(fullpose).all():
        raise ValueError(f"{path}: NaN in fullpose")
    fps = float(np.asarray(seq["framerate"]).item())
    name = str(path.relative_to(root)) if root is not None else path.name
    return HandClip(name=name, fps=fps,
                    hands_aa=fullpose.reshape(-1, 55, 3)[:, _HAND_JOINTS].copy())


def load_hand_clips(root: str | Path) -> list[HandClip]:
    """Every readable GRAB sequence under ``root`` (recursively, sorted); unreadable files are
    skipped with a warning naming the file, unsafe pickles refused the same way."""
    root = Path(root)
    clips = []
    for path in sorted(root.rglob("*.npz")):
        try:
            clips.append(read_hand_clip(path, root))
        except (UnsafePickleError, ValueError) as exc:
            log.warning("skipping hand motion %s", exc)
    return clips


# --- Whole sequences: body, hands, object, table and contacts (the pre-grasp extractor) -------

# MANO's wrist joint in its rest pose (SMPL axes, m), approximate (MANO mean shape): a GRAB hand
# dict's ``transl`` plus this is the wrist's world position.
MANO_WRIST_REST_S = {"L": np.array([-0.0957, 0.0064, 0.0062]),
                     "R": np.array([0.0957, 0.0064, 0.0062])}
_SEQUENCE_KEYS = ["framerate", "obj_name", "sbj_id", "motion_intent", "body", "lhand", "rhand",
                  "object", "table", "contact"]


@dataclass
class GrabSequence:
    """One GRAB sequence, float64 arrays at ``fps`` (GRAB's conventions, SMPL axes, z-up world).

    ``fullpose`` [T, 165] SMPL-X axis-angle, ``transl`` [T, 3] body model translation;
    ``hand_transl`` / ``hand_orient`` {'L', 'R': [T, 3]} MANO translation and wrist world
    orientation (SMPL axes), absent where unreadable; ``obj_transl`` / ``obj_orient`` [T, 3] and
    ``table_transl`` / ``table_orient`` in GRAB's ``ObjectModel`` convention (world vertices =
    ``v @ R(orient) + transl``: see ``object_world_pose``); ``obj_mesh`` / ``table_mesh``
    resolved paths; ``contact_object`` [T, V] int8 GRAB part ids (None if unreadable);
    ``warnings``: what could not be read, each naming the file and key."""

    path: Path
    name: str
    fps: float
    obj_name: str
    subject: str
    intent: str
    fullpose: np.ndarray
    transl: np.ndarray
    obj_transl: np.ndarray
    obj_orient: np.ndarray
    obj_mesh: Path
    hand_transl: dict
    hand_orient: dict
    table_transl: np.ndarray | None = None
    table_orient: np.ndarray | None = None
    table_mesh: Path | None = None
    contact_object: np.ndarray | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def num_frames(self) -> int:
        return self.fullpose.shape[0]


def find_grab_sequences(root: str | Path) -> list[Path]:
    """Every ``.npz`` under ``root`` (recursively, sorted), leaving out GRAB's ``tools/``."""
    root = Path(root)
    return [p for p in sorted(root.rglob("*.npz"))
            if "tools" not in p.relative_to(root).parts[:-1]]


def resolve_grab_path(rel: str, seq_path: Path, root: Path) -> Path:
    """A mesh path from a GRAB file (relative to the data set root): tried against ``root``,
    then each folder above the sequence (GRAB's own code joins it to ``grab/..``)."""
    rel_path = Path(rel)
    if rel_path.is_absolute():
        return rel_path
    for base in [root, *seq_path.parents]:
        if (base / rel_path).is_file():
            return base / rel_path
    return root / rel_path


def _track(d, keys: tuple[str, ...], num: int | None, where: str) -> np.ndarray:
    """``d[k0][k1]...`` as float64 [T, width]; ``ValueError`` naming ``where`` and the key."""
    value = d
    for k in keys:
        if not isinstance(value, dict) or k not in value:
            raise ValueError(f"{where}: missing {'/'.join(keys)}")
        value = value[k]
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or (num is not None and arr.shape[0] != num) or not np.isfinite(arr).all():
        raise ValueError(f"{where}: {'/'.join(keys)} has shape {arr.shape} or NaN "
                         f"(expected {num} frames)")
    return arr


def read_grab_sequence(path: str | Path, root: str | Path) -> GrabSequence:
    """A whole GRAB sequence. Fatal (``ValueError`` / ``UnsafePickleError`` naming the file and
    key): no body ``fullpose``/``transl``, no object motion or mesh path. Optional parts (hand
    dicts, table, contacts) that cannot be read are left out with a warning naming file and
    key, also kept in ``warnings``."""
    path, root = Path(path), Path(root)
    seq = read_grab(path, ["body", "object", "framerate"])
    seq.update(load_npz(path, [k for k in _SEQUENCE_KEYS if k not in seq]))
    where = str(path)
    fullpose = _track(seq["body"], ("params", "fullpose"), None, f"{where}:body")
    num = fullpose.shape[0]
    if fullpose.shape[1] != 165 or num < 2:
        raise ValueError(f"{where}:body: fullpose has shape {fullpose.shape}, expected (T>=2, 165)")
    transl = _track(seq["body"], ("params", "transl"), num, f"{where}:body")
    obj_transl = _track(seq["object"], ("params", "transl"), num, f"{where}:object")
    obj_orient = _track(seq["object"], ("params", "global_orient"), num, f"{where}:object")
    mesh_rel = seq["object"].get("object_mesh") if isinstance(seq["object"], dict) else None
    if mesh_rel is None or not str(mesh_rel):
        raise ValueError(f"{where}:object: missing object_mesh")
    warnings: list[str] = []

    def optional(fn, key):
        try:
            return fn()
        except (ValueError, TypeError, KeyError, AttributeError) as exc:
            msg = str(exc) if str(exc).startswith(where) else f"{where}:{key}: {exc}"
            warnings.append(msg)
            log.warning("%s", msg)
            return None

    hand_transl, hand_orient = {}, {}
    for side, key in (("L", "lhand"), ("R", "rhand")):
        d = seq.get(key)
        t = optional(lambda: _track(d, ("params", "transl"), num, f"{where}:{key}"), key)
        o = optional(lambda: _track(d, ("params", "global_orient"), num, f"{where}:{key}"), key)
        if t is not None and o is not None:
            hand_transl[side], hand_orient[side] = t, o
    table = seq.get("table")
    table_transl = optional(lambda: _track(table, ("params", "transl"), num, f"{where}:table"),
                            "table")
    table_orient = optional(
        lambda: _track(table, ("params", "global_orient"), num, f"{where}:table"), "table")
    table_mesh = None
    if isinstance(table, dict) and table.get("table_mesh"):
        table_mesh = resolve_grab_path(str(table["table_mesh"]), path, root)

    def contacts():
        if not isinstance(seq.get("contact"), dict) or "object" not in seq["contact"]:
            raise ValueError(f"{where}:contact: missing object (per-vertex contact labels)")
        c = np.asarray(seq["contact"]["object"])
        if c.ndim != 2 or c.shape[0] != num:
            raise ValueError(f"{where}:contact: object has shape {c.shape}, expected ({num}, V)")
        return c.astype(np.int8)

    contact_object = optional(contacts, "contact")
    scalar = lambda k, default: str(np.asarray(seq[k]).item()) if k in seq else default  # noqa
    obj_name = scalar("obj_name", Path(str(mesh_rel)).stem)
    fps = float(np.asarray(seq["framerate"]).item())
    return GrabSequence(
        path=path, name=str(path.relative_to(root).with_suffix("")) if path.is_relative_to(root)
        else path.stem, fps=fps, obj_name=obj_name, subject=scalar("sbj_id", path.parent.name),
        intent=scalar("motion_intent", ""), fullpose=fullpose, transl=transl,
        obj_transl=obj_transl, obj_orient=obj_orient,
        obj_mesh=resolve_grab_path(str(mesh_rel), path, root), hand_transl=hand_transl,
        hand_orient=hand_orient, table_transl=table_transl, table_orient=table_orient,
        table_mesh=table_mesh, contact_object=contact_object, warnings=warnings)


def object_world_pose(orient: np.ndarray, transl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position [..., 3] and orientation [..., 4] (w, x, y, z) of a GRAB object or table
    from its ``global_orient`` / ``transl`` [..., 3]: GRAB's ``ObjectModel`` computes world
    vertices as ``v @ R(orient) + transl``, so the world rotation is ``R(orient)^T``."""
    return np.asarray(transl, dtype=np.float64), rot.quat_conj(rot.axis_angle_to_quat(orient))
