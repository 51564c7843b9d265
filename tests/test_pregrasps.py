"""Pre-grasps from GRAB (pdc/data/grab.py, pregrasp*.py): the reader on the real format and on
bad input, the contact and hand rules, and a hand placed at a stored pre-grasp."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import pickle
import shutil
import zipfile

import mujoco
import numpy as np
import pytest
import trimesh
from test_objects import REPO, stage  # noqa: F401  (the shared stage run, built once)

from pdc.assets.mjcf import add_object
from pdc.data import rotations as rot
from pdc.data.grab import (MANO_WRIST_REST_S, find_grab_sequences, object_world_pose,
                           read_grab_sequence)
from pdc.data.mini import grab as mini_grab
from pdc.data.npz import save_npz
from pdc.data.pregrasp import (FINGER_DOF_INDEX, HAND_BODY_INDEX, SIDES, PregraspRules,
                               extract_pregrasp, place_hand_qpos)
from pdc.data.pregrasp_build import extract_pregrasps
from pdc.data.safe_npz import UnsafePickleError, load_npz
from pdc.humanoid import skeleton as sk
from pdc.humanoid.builder import HumanoidConfig, build_model, build_spec

# the mini set's grasps (pdc/data/mini/grab.py SEQUENCES): which hands hold each object
MINI_HANDS = {"s1/cylindersmall_lift": "R", "s1/cubesmall_lift": "R",
              "s2/cylindermedium_lift": "L", "s2/torusmedium_lift": "L",
              "s3/spheremedium_lift": "LR"}


@pytest.fixture(scope="module")
def pregrasps(stage):  # noqa: F811
    return dict(np.load(stage["pregrasps"] / "pregrasps.npz", allow_pickle=False))


def test_reader_reads_the_grab_format(stage):  # noqa: F811
    path = stage["grab"] / "s1" / "cubesmall_lift.npz"
    seq = read_grab_sequence(path, stage["grab"])
    assert seq.name == "s1/cubesmall_lift" and seq.obj_name == "cubesmall" and seq.fps == 120.0
    assert seq.fullpose.shape == (seq.num_frames, 165) and seq.fullpose.dtype == np.float64
    assert seq.obj_mesh.is_file() and seq.table_mesh.is_file() and not seq.warnings
    assert set(seq.hand_transl) == {"L", "R"}
    assert seq.contact_object.shape[0] == seq.num_frames
    # GRAB's ObjectModel: world vertices = v @ R(global_orient) + transl
    verts = trimesh.load(seq.obj_mesh, force="mesh").vertices
    t = seq.num_frames // 2
    grab_world = verts @ rot.axis_angle_to_matrix(seq.obj_orient[t]) + seq.obj_transl[t]
    pos, quat = object_world_pose(seq.obj_orient[t], seq.obj_transl[t])
    ours = rot.quat_rotate(quat[None], verts) + pos
    assert np.abs(ours - grab_world).max() < 1e-6
    found = [str(p.relative_to(stage["grab"])) for p in find_grab_sequences(stage["grab"])]
    assert found == sorted(f"{name}.npz" for name in MINI_HANDS)


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def _evil_copy(src, dst):
    """A copy of a GRAB file whose ``object`` entry is a pickle that would run a shell command."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, np.lib.format.header_data_from_array_1_0(np.empty((), dtype=object)))
    pickle.dump(_Evil(), buf, protocol=3)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for member in zin.namelist():
            data = buf.getvalue() if member == "object.npy" else zin.read(member)
            zout.writestr(member, data)
    return dst


def test_reader_refuses_a_crafted_pickle(stage, tmp_path):  # noqa: F811
    evil = _evil_copy(stage["grab"] / "s1" / "cubesmall_lift.npz", tmp_path / "evil.npz")
    with pytest.raises(UnsafePickleError, match="posix.system|os.system"):
        read_grab_sequence(evil, tmp_path)
    with pytest.raises(UnsafePickleError):
        load_npz(evil, ["object"])


def test_crafted_and_incomplete_files_are_named_and_skipped(stage, tmp_path, caplog):  # noqa: F811
    root = tmp_path / "grab"
    shutil.copytree(stage["grab"] / "tools", root / "tools")
    (root / "s1").mkdir()
    shutil.copy(stage["grab"] / "s1" / "cubesmall_lift.npz", root / "s1")
    _evil_copy(stage["grab"] / "s1" / "cylindersmall_lift.npz", root / "s1" / "evil.npz")
    # a file without contact labels or hand dicts: read with warnings, contact by distance
    full = load_npz(stage["grab"] / "s2" / "torusmedium_lift.npz")
    for key in ("contact", "lhand", "rhand"):
        del full[key]
    save_npz(root / "s1" / "nolabels.npz", allow_pickle=True,
             **{k: np.array(v, dtype=object) if isinstance(v, dict) else v
                for k, v in full.items()})
    cfg = dataclasses.replace(stage["cfg"],
                              objects=dataclasses.replace(stage["cfg"].objects, workers=0))
    stats = extract_pregrasps(root, tmp_path / "objects", tmp_path / "pregrasps",
                              stage["cache"], cfg)
    assert stats["sequences"] == 2 and stats["dropped"] == {"unreadable": 1}
    assert "evil.npz" in stats["dropped_sequences"][0]["detail"]
    assert stats["contact_source"] == {"distance": 1, "labels": 1}
    named = [w for w in stats["read_warnings"] if "nolabels.npz" in w]
    assert any(":contact" in w for w in named) and any(":lhand" in w for w in named)
    assert any("nolabels.npz" in r.message for r in caplog.records)
    pg = np.load(tmp_path / "pregrasps" / "pregrasps.npz")
    i = list(pg["names"]).index("s1/nolabels")
    ref = np.load(stage["pregrasps"] / "pregrasps.npz")
    j = list(ref["names"]).index("s2/torusmedium_lift")
    # by distance the contact comes a little before the labelled one (joint centres within
    # 1.5 cm, before the fingers touch), and the same hand is used
    label = int(ref["contact_frame"][j])
    assert label - 15 <= int(pg["contact_frame"][i]) <= label
    assert list(pg["hand_used"][i]) == list(ref["hand_used"][j])


def test_contact_frames_and_hands_used(stage, pregrasps):  # noqa: F811
    assert sorted(pregrasps["names"]) == sorted(MINI_HANDS)
    offset = int(round(0.1 * 120))
    for i, name in enumerate(pregrasps["names"]):
        seq = read_grab_sequence(stage["grab"] / f"{name}.npz", stage["grab"])
        touching = np.flatnonzero((seq.contact_object > 0).any(axis=1))
        assert pregrasps["contact_frame"][i] == touching[0]
        assert pregrasps["pregrasp_frame"][i] == touching[0] - offset
        used = "".join(s for s, u in zip(SIDES, pregrasps["hand_used"][i]) if u)
        assert used == MINI_HANDS[name], name
        assert list(pregrasps["label_hands"][i]) == list(pregrasps["hand_used"][i])
    use = stage["stats"]["hand_use"]["all"]
    assert (use["right"], use["left"], use["both"]) == (2, 2, 1)
    assert stage["stats"]["sequences_by_split"] == {"train": 4, "test": 1}


def test_pregrasp_arrays(pregrasps):
    num = len(pregrasps["names"])
    shapes = {"wrist_pos_o": (num, 2, 3), "wrist_quat_o": (num, 2, 4),
              "finger_dof": (num, 2, 45), "hand_pos_o": (num, 2, 16, 3),
              "hand_quat_o": (num, 2, 16, 4), "hand_used": (num, 2),
              "object_pos_w": (num, 3), "object_quat_w": (num, 4), "rest_height": (num,),
              "finger_dof_names": (2, 45), "hand_body_names": (2, 16)}
    for key, shape in shapes.items():
        assert pregrasps[key].shape == shape, key
    for key in ("wrist_quat_o", "hand_quat_o", "object_quat_w"):
        assert np.allclose(np.linalg.norm(pregrasps[key], axis=-1), 1.0, atol=1e-5)
    assert np.allclose(pregrasps["wrist_pos_o"], pregrasps["hand_pos_o"][:, :, 0])
    for k, side in enumerate(SIDES):
        idx = FINGER_DOF_INDEX[side]
        assert list(pregrasps["finger_dof_names"][k]) == [sk.DOF_NAMES[i] for i in idx]
        assert np.all(pregrasps["finger_dof"][:, k] >= sk.DOF_LOWER[idx] - 1e-5)
        assert np.all(pregrasps["finger_dof"][:, k] <= sk.DOF_UPPER[idx] + 1e-5)
    # mini objects stand on the table: the origin's height above the support, and the top
    assert np.allclose(pregrasps["object_pos_w"][:, 2] - pregrasps["rest_height"],
                       pregrasps["table_top_z"], atol=1e-4)


def test_mano_wrist_rest_matches_the_mini_writer():
    for side in SIDES:
        assert np.array_equal(MANO_WRIST_REST_S[side], mini_grab.MANO_WRIST_REST[side])


def test_wrist_source_agrees_on_the_mini_set(stage):  # noqa: F811
    """The mini writer derives the hand dicts from the same FK: both wrist sources agree."""
    seq = read_grab_sequence(stage["grab"] / "s1" / "cubesmall_lift.npz", stage["grab"])
    mesh = trimesh.load(seq.obj_mesh, force="mesh")
    skeleton = sk.Skeleton.default()
    model = build_model(HumanoidConfig(floor=False), skeleton)
    by_hand = extract_pregrasp(seq, mesh, model, skeleton, PregraspRules(wrist_source="hand"))
    by_body = extract_pregrasp(seq, mesh, model, skeleton, PregraspRules(wrist_source="body"))
    assert np.abs(by_hand.hand_pos_o - by_body.hand_pos_o).max() < 1e-5
    assert by_hand.wrist_gap < 1e-5


def test_hand_placed_at_the_pregrasp_is_near_the_surface(stage, pregrasps):  # noqa: F811
    """Each used hand, placed by FK at its stored pre-grasp (wrist pose + finger angles), is
    within 2 cm of the object's collision surface, and not deep inside it."""
    humanoid = build_model(HumanoidConfig(floor=False))
    for i, name in enumerate(pregrasps["names"]):
        obj = str(pregrasps["objects"][i])
        obj_pos = pregrasps["object_pos_w"][i].astype(np.float64)
        obj_quat = rot.quat_normalize(pregrasps["object_quat_w"][i].astype(np.float64))
        spec = build_spec(HumanoidConfig(floor=False))
        add_object(spec, stage["objects"] / obj, pos=obj_pos, quat=obj_quat, free=False)
        model = spec.compile()
        data = mujoco.MjData(model)
        obj_geoms = [g for g in range(model.ngeom)
                     if model.geom_bodyid[g] == model.body(f"{obj}/object").id
                     and model.geom_contype[g]]
        for k, side in enumerate(SIDES):
            if not pregrasps["hand_used"][i, k]:
                continue
            wrist_pos = obj_pos + rot.quat_rotate(obj_quat, pregrasps["wrist_pos_o"][i, k])
            wrist_quat = rot.quat_mul(obj_quat, pregrasps["wrist_quat_o"][i, k].astype(float))
            data.qpos[:] = place_hand_qpos(humanoid, side, wrist_pos, wrist_quat,
                                           pregrasps["finger_dof"][i, k])
            mujoco.mj_kinematics(model, data)
            wrist = model.body(f"{side}_Wrist").id
            assert np.allclose(data.xpos[wrist], wrist_pos, atol=1e-9)
            hand = {model.body(sk.BODY_NAMES[b]).id for b in HAND_BODY_INDEX[side]}
            hand_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in hand]
            gap = min(mujoco.mj_geomDistance(model, data, g1, g2, 0.5, None)
                      for g1 in hand_geoms for g2 in obj_geoms)
            assert -0.01 < gap <= 0.02, f"{name} {side}: {gap * 100:.1f} cm"


def test_stage_script_runs_by_hand(stage, tmp_path, capsys):  # noqa: F811
    import importlib.util

    import yaml
    params = yaml.safe_load((REPO / "params.yaml").read_text())
    params["extract_pregrasps"]["objects"]["workers"] = 0
    (tmp_path / "params.yaml").write_text(yaml.safe_dump(params))
    spec = importlib.util.spec_from_file_location("stage", REPO / "stages/extract_pregrasps.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rc = module.main(["--grab", str(stage["grab"]), "--objects-out", str(tmp_path / "o"),
                      "--pregrasps-out", str(tmp_path / "p"), "--cache", str(stage["cache"]),
                      "--metrics", str(tmp_path / "m.json"),
                      "--params", str(tmp_path / "params.yaml")])
    out = capsys.readouterr().out
    assert rc == 0 and "5 pre-grasps (2 right, 2 left, 1 both)" in out and "5 from the cache" in out
    assert json.loads((tmp_path / "m.json").read_text()) == {"kept": 5}  # the headline row
    assert (tmp_path / "p" / "pregrasps.npz").read_bytes() == \
        (stage["pregrasps"] / "pregrasps.npz").read_bytes()
    assert module.main(["--grab", str(tmp_path / "nothing"), "--objects-out", str(tmp_path / "o"),
                        "--pregrasps-out", str(tmp_path / "p"), "--cache", "",
                        "--params", str(tmp_path / "params.yaml")]) == 1
