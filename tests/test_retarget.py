"""The retarget stage on the real AMASS samples and on hand-made bad input."""

import json
import pickle
import zipfile

import numpy as np
import pytest

from pdc.data import rotations as rot
from pdc.data.amass import MotionFileError, read_amass
from pdc.data.build_library import RetargetError, build_motion_library
from pdc.data.motionlib import MotionLibrary
from pdc.data.retarget import RetargetConfig, lowest_sole_z, resample_indices, to_humanoid_axes
from pdc.data.safe_npz import UnsafePickleError, load_npz
from pdc.humanoid import skeleton as sk


@pytest.fixture(scope="module")
def library(amass_fixtures, tmp_path_factory):
    out = tmp_path_factory.mktemp("motions")
    stats = build_motion_library(amass_fixtures, None, out, RetargetConfig(), progress=False)
    return MotionLibrary.load(out / "motions.npz"), stats, out


def _clip(lib, name):
    return lib.clip(list(lib.clip_names).index(name))


def test_both_samples_convert(library):
    lib, stats, out = library
    assert stats["clips_read"] == 2 and stats["clips_kept"] == 2
    assert stats["formats"] == {"smplh": 1, "smplx": 1}
    assert set(lib.clip_names) == {"ACCAD_C3_Run_stageii_smplx", "amass_sample_smplh"}
    assert json.loads((out / "stats.json").read_text())["frames"] == lib.num_frames
    # 203 frames at 120 Hz -> (202 / 120) s at 30 Hz -> 51 frames
    assert lib.clip_length[list(lib.clip_names).index("ACCAD_C3_Run_stageii_smplx")] == 51
    for key, arr in lib.frames.items():
        assert np.isfinite(arr).all(), key


def test_running_speed_and_alternating_feet(library):
    clip = _clip(library[0], "ACCAD_C3_Run_stageii_smplx")
    speed = np.linalg.norm(clip["body_vel"][:, 0, :2], axis=-1).mean()
    assert 2.5 < speed < 7.0  # m/s: a run
    ids = {s: [sk.BODY_NAMES.index(f"{s}_Ankle"), sk.BODY_NAMES.index(f"{s}_Toe")] for s in "LR"}
    foot_z = {s: clip["body_pos"][:, ids[s], 2].min(axis=1) for s in "LR"}
    down = {s: foot_z[s] < 0.1 for s in "LR"}
    # each foot is down in some frames and up in others, and they are not down together much
    for s in "LR":
        assert 0.1 < down[s].mean() < 0.7
    changes = np.count_nonzero(np.diff(down["L"].astype(int)))
    assert changes >= 4
    assert (down["L"] & down["R"]).mean() < 0.2


def test_standing_sample_stays_in_place(library):
    clip = _clip(library[0], "amass_sample_smplh")
    drift = np.linalg.norm(clip["root_pos"][:, :2] - clip["root_pos"][0, :2], axis=-1)
    assert drift.max() < 0.15


def test_feet_never_below_floor_and_bones_rigid(library):
    lib = library[0]
    for c in range(lib.num_clips):
        clip = lib.clip(c)
        pos, quat = clip["body_pos"].astype(float), clip["body_quat"].astype(float)
        assert lowest_sole_z(pos, quat, lib.skeleton_offsets).min() > -0.02
        bones = np.linalg.norm(pos[:, 1:] - pos[:, list(sk.PARENTS[1:])], axis=-1)
        np.testing.assert_allclose(bones, np.broadcast_to(bones[0], bones.shape), atol=1e-4)
        # z-up world kept: the head is above the pelvis
        assert (pos[:, sk.BODY_NAMES.index("Head"), 2] > pos[:, 0, 2]).all()


def test_velocities_match_positions(library):
    clip = _clip(library[0], "ACCAD_C3_Run_stageii_smplx")
    # integrating the velocity (trapezoid) gives back the displacement of every body
    vel, pos = clip["body_vel"].astype(float), clip["body_pos"].astype(float)
    travelled = 0.5 * (vel[1:] + vel[:-1]).sum(axis=0) / 30
    np.testing.assert_allclose(travelled, pos[-1] - pos[0], atol=0.1)
    assert np.abs(pos[-1, 0] - pos[0, 0]).max() > 1.0  # it is a moving clip
    # the pelvis spins with the angular velocity that carries its orientation forward
    q, w = clip["body_quat"][:, 0].astype(float), clip["body_angvel"][:, 0].astype(float)
    step = rot.quat_mul(rot.axis_angle_to_quat(0.5 * (w[1:] + w[:-1]) / 30), q[:-1])
    assert np.median(np.abs(np.sum(step * q[1:], axis=-1))) > 0.999


def test_resample_indices():
    i0, a = resample_indices(121, 120.0, 30.0)  # 1 s
    assert len(i0) == 31 and i0[-1] == 119 and a[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(i0[:3], [0, 4, 8])
    i0, a = resample_indices(61, 60.00004, 30.0)  # a rate that is not whole
    assert len(i0) == 31


def test_change_of_basis_keeps_world_and_heading():
    """A body standing in AMASS (root rotated +90 deg about x: model y-up -> world z-up) and
    facing +y_world... keeps facing the same world direction on our humanoid."""
    aa = np.zeros((1, 52, 3))
    aa[0, 0] = [np.pi / 2, 0, 0]  # SMPL y (up) -> world z; SMPL z (forward) -> world -y
    q_h = to_humanoid_axes(rot.axis_angle_to_quat(aa))
    up = rot.quat_rotate(q_h[0, 0], np.array([0.0, 0, 1]))
    fwd = rot.quat_rotate(q_h[0, 0], np.array([1.0, 0, 0]))
    np.testing.assert_allclose(up, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(fwd, [0, -1, 0], atol=1e-12)


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


def test_bad_files_are_skipped_with_reasons(amass_fixtures, tmp_path, caplog):
    src = tmp_path / "amass"
    (src / "sub").mkdir(parents=True)
    good = np.load(amass_fixtures / "amass_sample_smplh.npz")
    keep = {k: good[k] for k in ("poses", "trans", "betas", "gender", "mocap_framerate")}
    _write(src / "sub" / "good.npz", **keep)
    (src / "truncated.npz").write_bytes((amass_fixtures / "amass_sample_smplh.npz")
                                        .read_bytes()[:5000])
    _write(src / "nokeys.npz", betas=np.zeros(16))
    nan = dict(keep, poses=keep["poses"].copy())
    nan["poses"][3, 5] = np.nan
    _write(src / "nan.npz", **nan)
    _write(src / "empty.npz", **dict(keep, poses=keep["poses"][:0], trans=keep["trans"][:0]))
    _write(src / "short.npz", **dict(keep, poses=keep["poses"][:30], trans=keep["trans"][:30]))
    yup = dict(keep, poses=keep["poses"].copy())
    yup["poses"][:, :3] = 0.0  # no root rotation: the body lies in a y-up world
    _write(src / "yup.npz", **yup)
    out = tmp_path / "out"
    stats = build_motion_library(src, None, out, RetargetConfig(), progress=False)
    assert stats["clips_kept"] == 1
    assert stats["dropped"] == {"unreadable": 4, "too_short": 1, "not_upright": 1}
    reasons = {d["clip"]: d["detail"] for d in stats["dropped_clips"]}
    assert "NaN" in reasons["nan"] and "zero frames" in reasons["empty"]
    assert "missing keys" in reasons["nokeys"] and "corrupt" in reasons["truncated"]
    assert any("truncated.npz" in r.message for r in caplog.records)


def test_nothing_usable_fails_clearly(tmp_path):
    with pytest.raises(RetargetError, match="AMASS folder not found"):
        build_motion_library(tmp_path / "nope", None, tmp_path / "out", RetargetConfig())
    (tmp_path / "a").mkdir()
    _write(tmp_path / "a" / "x.npz", betas=np.zeros(3))
    with pytest.raises(RetargetError, match="none of the 1 files"):
        build_motion_library(tmp_path / "a", None, tmp_path / "out", RetargetConfig())
    assert not (tmp_path / "out" / "motions.npz").exists()


def test_split_key_smplx_and_bytes_gender(amass_fixtures, tmp_path):
    f = np.load(amass_fixtures / "ACCAD_C3_Run_stageii_smplx.npz", allow_pickle=False)
    path = _write(tmp_path / "split.npz", trans=f["trans"].astype(np.float32),
                  root_orient=f["root_orient"], pose_body=f["pose_body"],
                  pose_hand=f["pose_hand"], gender=np.array(b"female"),
                  mocap_frame_rate=np.array(120.00004))
    motion = read_amass(path)
    whole = read_amass(amass_fixtures / "ACCAD_C3_Run_stageii_smplx.npz")
    np.testing.assert_allclose(motion.joints_aa, whole.joints_aa, atol=1e-6)
    assert motion.gender == "female" and motion.model == "smplx"
    with pytest.raises(MotionFileError, match="expected"):
        read_amass(_write(tmp_path / "w.npz", poses=np.zeros((5, 100)), trans=np.zeros((5, 3)),
                          mocap_framerate=30.0))


class _Evil:
    def __reduce__(self):
        import os
        return (os.system, ("echo pwned > /dev/null",))


def test_restricted_unpickler_reads_dicts_and_refuses_code(tmp_path):
    good = tmp_path / "seq.npz"
    np.savez(good, body=np.array({"params": {"fullpose": np.ones((3, 165))}, "n": [1, "a"]},
                                 dtype=object), framerate=np.array(120))
    data = load_npz(good)
    assert data["body"]["params"]["fullpose"].shape == (3, 165)
    assert data["body"]["n"] == [1, "a"] and int(data["framerate"]) == 120
    evil = tmp_path / "evil.npz"
    with zipfile.ZipFile(evil, "w") as zf:
        header = np.lib.format.header_data_from_array_1_0(np.empty((), dtype=object))
        import io
        buf = io.BytesIO()
        np.lib.format.write_array_header_1_0(buf, header)
        pickle.dump(_Evil(), buf, protocol=3)
        zf.writestr("body.npy", buf.getvalue())
    with pytest.raises(UnsafePickleError, match="posix.system|os.system"):
        load_npz(evil)
