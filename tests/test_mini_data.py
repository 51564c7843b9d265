"""The mini dataset generator: formats, determinism and physical plausibility (tiny settings)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from pdc.config import from_dict
from pdc.data import rotations as rot
from pdc.data.mini import MiniDataConfig, amass_format, generate_mini, grab, grasp
from pdc.data.mini.arms import arm_ik, set_arm_rest, wrist_pose
from pdc.data.mini import motions
from pdc.data.mini.generate import CLIPS, NON_WHOLE_RATE, clip_specs
from pdc.data.mini.grounding import stance_feet
from pdc.data.mini.pose import BODY, Rig, identity_track

REPO = Path(__file__).resolve().parents[1]
SCALE = 0.5  # clips at half their nominal length: walks still take several steps
REACHES = 2  # random reaching clips (params: 12)
TABLE_REACHES = 2  # reaches down to the table (params: 12)


@pytest.fixture(scope="module")
def mini(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mini")
    generate_mini(out, MiniDataConfig(seed=0, duration_scale=SCALE, random_reaches=REACHES,
                                      table_reaches=TABLE_REACHES))
    return out


@pytest.fixture(scope="module")
def rig() -> Rig:
    return Rig.default()


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _grab_seq(path: Path) -> dict:
    with np.load(path, allow_pickle=True) as f:
        return {k: f[k].item() for k in f.files}  # GRAB's own reading (tools/utils.parse_npz)


def test_file_tree(mini):
    specs = clip_specs(MiniDataConfig(random_reaches=REACHES, table_reaches=TABLE_REACHES))
    assert len(specs) == len(CLIPS) + REACHES + TABLE_REACHES
    expected = {f"amass/{c.relpath}" for c in specs} | {"amass/MiniSet/subject2/shape.npz"}
    expected |= {f"grab/{s.relpath}" for s in grab.SEQUENCES}
    expected |= {f"grab/{grab.MESH_DIR}/{n}.ply" for n in
                 ("cylindersmall", "cylindermedium", "torusmedium", "cubesmall", "spheremedium",
                  "table")}
    assert set(_hashes(mini)) == expected
    assert len(CLIPS) >= 8 and len(grab.SEQUENCES) >= 4


def test_smplx_stageii_layout(mini):
    genders = set()
    for clip in (c for c in CLIPS if c.layout == "smplx"):
        with np.load(mini / "amass" / clip.relpath) as f:
            num = f["poses"].shape[0]
            assert f["poses"].shape == (num, 165) and f["poses"].dtype == clip.dtype
            assert f["trans"].shape == (num, 3) and f["trans"].dtype == clip.dtype
            split = np.concatenate([f["root_orient"], f["pose_body"], f["pose_jaw"],
                                    f["pose_eye"], f["pose_hand"]], axis=1)
            np.testing.assert_array_equal(f["poses"], split)
            assert f["pose_hand"].shape == (num, 90) and f["pose_eye"].shape == (num, 6)
            assert f["betas"].shape == (16,) and int(f["num_betas"]) == 16
            assert str(f["surface_model_type"]) == "smplx"
            rate = f["mocap_frame_rate"]
            assert rate.shape == () and rate.dtype == np.float64 and float(rate) == clip.fps
            assert float(f["mocap_time_length"]) == pytest.approx(num / clip.fps)
            np.testing.assert_array_equal(f["pose_jaw"], 0.0)
            genders.add(type(f["gender"][()]))
    assert genders == {np.str_, np.bytes_}  # both encodings occur
    assert NON_WHOLE_RATE in {c.fps for c in CLIPS}


def test_smplh_layout(mini):
    smplh = [c for c in CLIPS if c.layout == "smplh"]
    assert smplh
    for clip in smplh:
        with np.load(mini / "amass" / clip.relpath) as f:
            num = f["poses"].shape[0]
            assert f["poses"].shape == (num, 156) and f["poses"].dtype == clip.dtype
            assert f["trans"].shape == (num, 3) and f["betas"].shape == (16,)
            assert float(f["mocap_framerate"]) == clip.fps and "mocap_frame_rate" not in f.files
            assert f["dmpls"].shape == (num, 8)
            assert str(f["gender"]) in ("male", "female")


def test_rates_dtypes_and_hands(mini):
    assert {c.fps for c in CLIPS} >= {120.0, 60.0}
    assert {c.dtype for c in CLIPS} == {np.float32, np.float64}
    for clip in CLIPS:
        with np.load(mini / "amass" / clip.relpath) as f:
            hands = f["poses"][:, -90:]
        assert (np.abs(hands).max() > 0.1) == clip.fingers, clip.relpath
    assert {c.fingers for c in CLIPS} == {True, False}


def test_grab_layout(mini):
    sides = set()
    for spec in grab.SEQUENCES:
        seq = _grab_seq(mini / "grab" / spec.relpath)
        assert {"body", "lhand", "rhand", "object", "table", "contact", "framerate", "n_frames",
                "obj_name", "sbj_id", "gender", "motion_intent"} <= set(seq)
        num = seq["n_frames"]
        assert seq["framerate"] == 120.0 and seq["obj_name"] == spec.obj
        body = seq["body"]["params"]
        assert body["fullpose"].shape == (num, 165)
        for key, width in (("transl", 3), ("global_orient", 3), ("body_pose", 63),
                           ("left_hand_pose", 24), ("right_hand_pose", 24)):
            assert body[key].shape == (num, width), key
        np.testing.assert_array_equal(body["left_hand_pose"], body["fullpose"][:, 75:99])
        np.testing.assert_array_equal(body["body_pose"], body["fullpose"][:, 3:66])
        for hand, start in (("lhand", 75), ("rhand", 120)):
            params = seq[hand]["params"]
            assert {"global_orient", "hand_pose", "transl", "fullpose"} <= set(params)
            np.testing.assert_array_equal(params["fullpose"], body["fullpose"][:, start:start + 45])
        for item, mesh_key in (("object", "object_mesh"), ("table", "table_mesh")):
            assert seq[item]["params"]["transl"].shape == (num, 3)
            assert seq[item]["params"]["global_orient"].shape == (num, 3)
            assert (mini / "grab" / seq[item][mesh_key]).is_file()
        contact = seq["contact"]
        assert contact["body"].shape == (num, grasp.NUM_SMPLX_VERTICES)
        assert contact["body"].dtype == np.int8 and contact["object"].dtype == np.int8
        ids = set(np.unique(contact["object"])) - {0}
        assert ids and ids <= set(grasp.LEFT_HAND_IDS) | set(grasp.RIGHT_HAND_IDS)
        assert set(np.unique(contact["body"])) - {0} == ids
        sides.add(("L" if ids & set(grasp.LEFT_HAND_IDS) else "")
                  + ("R" if ids & set(grasp.RIGHT_HAND_IDS) else ""))
    assert sides == {"L", "R", "LR"}


def test_grab_object_is_lifted_from_the_table(mini):
    for spec in grab.SEQUENCES:
        seq = _grab_seq(mini / "grab" / spec.relpath)
        mesh = trimesh.load(mini / "grab" / seq["object"]["object_mesh"], process=False)
        table = trimesh.load(mini / "grab" / seq["table"]["table_mesh"], process=False)
        obj, tab = seq["object"]["params"], seq["table"]["params"]
        # GRAB's ObjectModel: world vertices = v @ R(global_orient) + transl
        verts = (np.einsum("vj,tjk->tvk", mesh.vertices,
                           rot.axis_angle_to_matrix(obj["global_orient"].astype(np.float64)))
                 + obj["transl"][:, None])
        top = (table.vertices @ rot.axis_angle_to_matrix(tab["global_orient"][0].astype(float))
               + tab["transl"][0])[:, 2].max()
        bottom = verts[..., 2].min(axis=1)
        assert abs(bottom[0] - top) < 2e-3 and abs(bottom[-1] - top) < 2e-3
        assert bottom.max() - top > 0.1  # lifted
        touching = (seq["contact"]["object"] > 0).any(axis=1)
        assert touching[np.argmax(bottom)]  # held while up
        assert not touching[0] and not touching[-1]


def test_meshes_load_watertight(mini):
    for path in sorted((mini / "grab" / grab.MESH_DIR).glob("*.ply")):
        mesh = trimesh.load(path)
        assert mesh.is_watertight, path.name
        if path.stem != "table":
            seqs = [s for s in grab.SEQUENCES if s.obj == path.stem]
            seq = _grab_seq(mini / "grab" / seqs[0].relpath)
            assert seq["contact"]["object"].shape[1] == len(mesh.vertices)


def test_same_seed_same_bytes_other_seed_other_motion(mini, tmp_path):
    generate_mini(tmp_path / "again", MiniDataConfig(seed=0, duration_scale=SCALE,
                                                     random_reaches=REACHES,
                                                     table_reaches=TABLE_REACHES))
    assert _hashes(tmp_path / "again") == _hashes(mini)
    generate_mini(tmp_path / "other", MiniDataConfig(seed=1, duration_scale=SCALE, grab=False))
    walk = "amass/MiniSet/subject2/walk_straight_poses.npz"
    with np.load(mini / walk) as a, np.load(tmp_path / "other" / walk) as b:
        assert not np.allclose(a["trans"][:10], b["trans"][:10])


@pytest.mark.parametrize("relpath", ["MiniSet/subject2/walk_straight_poses.npz",
                                     "MiniSet/subject1/walk_curve_stageii.npz",
                                     "MiniSet/subject2/turn_in_place_poses.npz"])
def test_feet_on_ground_and_planted(mini, rig, relpath):
    local_h, pelvis_w, _ = amass_format.read_motion(mini / "amass" / relpath)
    feet = stance_feet(rig, local_h, pelvis_w)
    heights = np.stack([feet["L_height"], feet["R_height"]], axis=1)
    assert np.abs(heights.min(axis=1)).max() < 0.01  # lowest sole on the floor, every frame
    stance = np.argmin(heights, axis=1)
    pins = np.stack([feet["L_pin"], feet["R_pin"]], axis=1)
    slide, worst = 0.0, 0.0
    for t in range(1, len(stance)):
        if stance[t] != stance[t - 1]:
            slide = 0.0
            continue
        slide += np.linalg.norm(pins[t, stance[t]] - pins[t - 1, stance[t]])
        worst = max(worst, slide)
    assert worst < 0.03  # the stance foot stays put (float32 files: a little rounding)
    if "walk" in relpath:
        assert np.linalg.norm(pelvis_w[-1, :2] - pelvis_w[0, :2]) > 1.0


def test_smpl_conversion_round_trip():
    rng = np.random.default_rng(3)
    local_h = rot.axis_angle_to_matrix(rng.normal(size=(4, 52, 3)))
    pelvis = rng.normal(size=(4, 3))
    joints, trans = amass_format.to_smpl(local_h, pelvis)
    back, pelvis_back = amass_format.from_smpl(joints, trans)
    np.testing.assert_allclose(back, local_h, atol=1e-9)
    np.testing.assert_allclose(pelvis_back, pelvis, atol=1e-12)
    # a turn of the humanoid about its up axis (z) is a turn about SMPL's up axis (y)
    turn = np.zeros((1, 52, 3, 3)) + np.eye(3)
    turn[0, 1] = rot.axis_angle_to_matrix(np.array([0.0, 0.0, 0.5]))
    aa, _ = amass_format.to_smpl(turn, np.zeros((1, 3)))
    np.testing.assert_allclose(aa[0, 1], [0.0, 0.5, 0.0], atol=1e-12)


def test_arm_ik_reaches(rig):
    local = identity_track(3)
    set_arm_rest(local, "R")
    pelvis = np.tile([0.0, 0.0, 0.95], (3, 1))
    target = np.array([[0.35, -0.2, 1.1], [0.3, -0.4, 1.3], [0.1, -0.3, 0.95]])
    hand = rot.axis_angle_to_matrix(np.array([[0.0, 0.0, 0.3]] * 3))
    arm_ik(rig, local, pelvis, "R", target, hand, np.array([-0.3, -0.6, -1.0]))
    pos, wrist_rot = wrist_pose(rig, local, pelvis, "R")
    np.testing.assert_allclose(pos, target, atol=1e-9)
    np.testing.assert_allclose(wrist_rot, hand, atol=1e-9)


def test_random_reaches_go_to_different_points_in_front(rig):
    """Each random reach moves its own hand 0.25-0.6 m from the shoulder at the hold (45-62 %
    of the clip), the other hand stays down, and two generators give two different targets."""
    tips = []
    for seed, side in ((1, "L"), (2, "R"), (3, "L")):
        m = motions.reach_random(rig, 30.0, 0.5, np.random.default_rng(seed), side)
        pos, _ = rig.fk(m.local_h, m.pelvis_w)
        hold = int(0.55 * m.num_frames)
        b = {s: (BODY[f"{s}_Wrist"], BODY[f"{s}_Shoulder"]) for s in "LR"}
        reach = np.linalg.norm(pos[hold, b[side][0]] - pos[hold, b[side][1]])
        other = "R" if side == "L" else "L"
        moved = np.linalg.norm(pos[hold, b[side][0]] - pos[0, b[side][0]])
        still = np.linalg.norm(pos[hold, b[other][0]] - pos[0, b[other][0]])
        assert 0.25 <= reach <= 0.65 and moved > 0.15 and moved > 2 * still
        tips.append(pos[hold, b[side][0]] - pos[hold, 0])
    assert np.linalg.norm(tips[0] - tips[2]) > 0.02  # same hand, other target


def test_table_reaches_bring_the_hand_down_to_the_table(rig):
    """Each table reach holds its wrist within 0.25 m above the table top (the tabletop task's
    pre-grasp heights, 0.06-0.12 m above it, which the shoulder-relative random reaches stay
    0.3 m or more above) and 0.35-0.67 m from where the pelvis stood, with the feet on the
    floor; the other hand stays down; a farther, lower target bends the body further."""
    table = 0.75
    for seed, side in ((1, "L"), (2, "R"), (3, "L"), (4, "R")):
        m = motions.reach_table(rig, 30.0, 0.5, np.random.default_rng(seed), side,
                                table_height=table)
        pos, _ = rig.fk(m.local_h, m.pelvis_w)
        hold = int(0.55 * m.num_frames)
        wrist = pos[hold, BODY[f"{side}_Wrist"]]
        assert table + 0.03 <= wrist[2] <= table + 0.25, wrist
        assert 0.35 <= np.linalg.norm(wrist[:2] - pos[0, 0, :2]) <= 0.67
        other = BODY[f"{'R' if side == 'L' else 'L'}_Wrist"]
        assert np.linalg.norm(pos[hold, other] - pos[0, other]) < 0.2
        feet = stance_feet(rig, m.local_h, m.pelvis_w)
        heights = np.stack([feet["L_height"], feet["R_height"]], axis=1)
        assert np.abs(heights).max() < 0.02  # both soles on the floor, every frame
    far = np.array([0.6, 0.0, table + 0.05])
    near = np.array([0.35, 0.0, table + 0.2])
    assert motions.bend_over(rig, "L", far, 0.0, 0.0, True) > \
        motions.bend_over(rig, "L", near, 0.0, 0.0, True) + 0.1


def test_contact_ids():
    ids = grasp.GRAB_CONTACT_IDS
    assert len(ids) == 55 and ids["Body"] == 1 and ids["L_Hand"] == 21 and ids["R_Hand"] == 22
    assert ids["L_Index1"] == 26 and ids["L_Thumb3"] == 40 and ids["R_Index1"] == 41
    assert ids["R_Thumb3"] == 55
    assert len(grasp.LEFT_HAND_IDS) == len(grasp.RIGHT_HAND_IDS) == 16


def test_config_rejects_unknown_keys():
    assert from_dict(MiniDataConfig, {"seed": 3}).seed == 3
    with pytest.raises(ValueError, match="unknown key"):
        from_dict(MiniDataConfig, {"sed": 3})


def test_stage_help_and_run(mini, tmp_path):
    """``stages/mini_data.py`` runs by hand (``--help``) and writes, from its ``--params``
    section to ``--out``, the very bytes of the library call with those settings."""
    import yaml
    env = {**os.environ, "PYTHONPATH": str(REPO)}  # also without the editable install
    result = subprocess.run([sys.executable, "stages/mini_data.py", "--help"], cwd=REPO,
                            capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 0 and "--out" in result.stdout and "--params" in result.stdout
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"mini_data": {"seed": 0, "duration_scale": SCALE,
                                                    "random_reaches": REACHES,
                                                    "table_reaches": TABLE_REACHES}}))
    out = tmp_path / "raw"
    result = subprocess.run([sys.executable, "stages/mini_data.py", "--out", str(out),
                             "--params", str(params)], cwd=REPO, capture_output=True, text=True,
                            timeout=120, env=env)
    assert result.returncode == 0, result.stdout + result.stderr
    assert _hashes(out) == _hashes(mini)
    amass, grab_files = len(list((out / "amass").rglob("*.npz"))), len(grab.SEQUENCES) + 6
    assert f"mini_data: {amass} AMASS and {grab_files} GRAB files" in result.stdout
    assert amass == len(CLIPS) + REACHES + TABLE_REACHES + 1  # clips, reaches, shape.npz
