"""Object assets (pdc/assets): every mini object compiles and rests on a table, the convex hull
fallback, the decomposition cache, BPS codes, scenes with several objects."""

from __future__ import annotations

import functools
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from pdc.assets import decompose as dec_mod
from pdc.assets.bps import bps_basis, bps_code
from pdc.assets.build import build_objects, load_bps
from pdc.assets.config import ObjectAssetConfig
from pdc.assets.mesh import simplify_for_rendering
from pdc.assets.mjcf import ObjectAsset, add_object
from pdc.config import from_dict, load_params
from pdc.data.mini import MiniDataConfig, generate_mini
from pdc.data.pregrasp_build import ExtractPregraspsConfig, extract_pregrasps

REPO = Path(__file__).resolve().parents[1]
MINI_OBJECTS = ("cubesmall", "cylindermedium", "cylindersmall", "spheremedium", "torusmedium")


@functools.lru_cache(maxsize=None)
def mini_stage(root: Path) -> dict:
    """The extract_pregrasps stage on a freshly generated mini GRAB set (short clips), run once
    per test session (both test modules share it)."""
    generate_mini(root / "raw", MiniDataConfig(duration_scale=0.5, amass=False))
    cfg = from_dict(ExtractPregraspsConfig, load_params(REPO / "params.yaml")["extract_pregrasps"])
    stats = extract_pregrasps(root / "raw" / "grab", root / "objects", root / "pregrasps",
                              root / "cache", cfg)
    return {"root": root, "grab": root / "raw" / "grab", "objects": root / "objects",
            "pregrasps": root / "pregrasps", "cache": root / "cache", "stats": stats, "cfg": cfg}


@pytest.fixture(scope="session")
def stage(tmp_path_factory) -> dict:
    return mini_stage(tmp_path_factory.getbasetemp() / "extract_pregrasps")


def _table_scene(asset: ObjectAsset, quat) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.option.timestep = 1.0 / 120.0  # the humanoid's physics rate
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.6, 0.02],
                            pos=[0.0, 0.0, 0.88])
    add_object(spec, asset, pos=[0.0, 0.0, 0.9 + asset.rest_height(quat) + 0.002], quat=quat)
    return spec.compile()


@pytest.mark.parametrize("name", MINI_OBJECTS)
def test_object_compiles_and_rests_on_a_table(stage, name):
    asset = ObjectAsset.load(stage["objects"] / name)
    pg = np.load(stage["pregrasps"] / "pregrasps.npz")
    quat = pg["object_quat_w"][list(pg["objects"]).index(name)].astype(np.float64)
    model = _table_scene(asset, quat / np.linalg.norm(quat))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = data.qpos[:7].copy()
    while data.time < 2.0:
        mujoco.mj_step(model, data)
    drift = np.linalg.norm(data.qpos[:3] - start[:3])
    turn = 2 * np.arccos(min(1.0, abs(float(np.dot(data.qpos[3:7], start[3:7])))))
    assert drift < 0.005, f"{name} moved {drift * 1000:.1f} mm"
    assert np.degrees(turn) < 3.0
    assert np.abs(data.qvel[:3]).max() < 0.01 and np.abs(data.qvel[3:6]).max() < 0.3
    assert data.ncon > 0 and np.isfinite(data.qpos).all()
    assert model.body(f"{name}/object").mass[0] == pytest.approx(asset.info["mass"])


def test_assets_follow_the_rules(stage):
    summary = stage["stats"]
    assert summary["object_fallbacks"] == {} and summary["objects_failed"] == {}
    for name in MINI_OBJECTS:
        info = ObjectAsset.load(stage["objects"] / name).info
        assert info["watertight"] and info["preprocess"] == "off"  # watertight: no preprocess
        assert info["method"] == "coacd" and info["mass_from"] == "mesh"
        assert 1 <= info["hulls"] <= stage["cfg"].objects.max_hulls
    # convex primitives stay one hull; the torus is split (its hole must stay open)
    assert summary["object_hulls"]["cubesmall"] == 1
    assert summary["object_hulls"]["torusmedium"] >= 6
    # mass from the density: a 5 cm cube of 1000 kg/m^3
    assert ObjectAsset.load(stage["objects"] / "cubesmall").info["mass"] == pytest.approx(0.125,
                                                                                        rel=1e-4)


def test_several_objects_in_one_scene(stage):
    spec = mujoco.MjSpec()
    add_object(spec, stage["objects"] / "torusmedium", pos=[0, 0, 1], prefix="a/")
    add_object(spec, stage["objects"] / "torusmedium", pos=[0.5, 0, 1], prefix="b/")
    add_object(spec, stage["objects"] / "cubesmall", pos=[1, 0, 1], free=False)
    model = spec.compile()
    assert model.njnt == 2 and model.body("a/object").id != model.body("b/object").id
    assert model.joint("b/root").type == mujoco.mjtJoint.mjJNT_FREE
    assert model.body("cubesmall/object").jntnum == 0
    visual = model.geom("a/visual")
    assert visual.contype == 0 and visual.group == 2


def test_cache_hit_on_rerun(stage, tmp_path, monkeypatch):
    mesh = stage["grab"] / "tools/object_meshes/contact_meshes/torusmedium.ply"
    cfg = ObjectAssetConfig(workers=0)
    # the stage's run filled the cache; CoACD must not run again
    monkeypatch.setattr(dec_mod, "run_coacd", lambda *a, **k: pytest.fail("CoACD ran"))
    summary = build_objects({"torusmedium": mesh}, tmp_path, stage["cache"], cfg)
    assert summary["run"]["torusmedium"]["cache_hit"]
    for f in ["object.xml", "hull_000.obj", "info.json"]:
        assert (tmp_path / "torusmedium" / f).read_bytes() == \
            (stage["objects"] / "torusmedium" / f).read_bytes()


def _truncated_box_ply(path: Path) -> Path:
    """An ASCII PLY whose face list stops after 3 of its 12 triangles: an open, broken mesh."""
    lines = trimesh.creation.box(extents=[0.06, 0.06, 0.06]).export(
        file_type="ply", encoding="ascii").decode().splitlines()
    end = lines.index("end_header")
    path.write_text("\n".join(lines[:end + 1 + 8 + 3]) + "\n")
    return path


def test_broken_meshes_fall_back_to_the_convex_hull(tmp_path, monkeypatch, caplog):
    cube = tmp_path / "cube.ply"
    cube.write_bytes(trimesh.creation.box(extents=[0.05, 0.05, 0.05]).export(file_type="ply"))
    (tmp_path / "garbage.ply").write_bytes(b"ply\nformat nonsense\n\x00\x01")
    meshes = {"broken": _truncated_box_ply(tmp_path / "broken.ply"), "cube": cube,
              "garbage": tmp_path / "garbage.ply"}

    def failing(*args, **kwargs):
        raise RuntimeError("simulated CoACD crash")

    monkeypatch.setattr(dec_mod, "run_coacd", failing)
    summary = build_objects(meshes, tmp_path / "out", None, ObjectAssetConfig(workers=0))
    assert set(summary["fallbacks"]) == {"broken", "cube"}
    assert "broken mesh" in summary["fallbacks"]["broken"]
    assert "CoACD failed" in summary["fallbacks"]["cube"]
    assert "garbage" in summary["failed"] and not (tmp_path / "out" / "garbage").exists()
    broken = ObjectAsset.load(tmp_path / "out" / "broken")
    assert broken.info["method"] == "convex_hull" and broken.info["hulls"] == 1
    # the hull of all 8 vertices (5 referenced by the 3 faces left) is the whole 6 cm box
    assert broken.info["volume"] == pytest.approx(0.06 ** 3, rel=1e-6)
    mujoco.MjModel.from_xml_path(str(broken.xml))
    assert any("broken" in r.message and "convex hull" in r.message for r in caplog.records)


def test_bps_is_deterministic_and_measures_distance(tmp_path):
    basis = bps_basis(512, 0.2, seed=0)
    assert basis.shape == (512, 3) and np.linalg.norm(basis, axis=1).max() <= 0.2
    assert np.array_equal(basis, bps_basis(512, 0.2, seed=0))
    assert not np.array_equal(basis, bps_basis(512, 0.2, seed=1))
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    code = bps_code(sphere, basis)
    assert np.array_equal(code, bps_code(sphere, basis)) and code.dtype == np.float32
    exact = np.abs(np.linalg.norm(basis, axis=1) - 0.05)
    assert np.abs(code - exact).max() < 5e-4  # the icosphere's facets sit inside the sphere


def test_bps_codes_written_per_object(stage):
    codes = load_bps(stage["objects"])
    assert set(codes) == set(MINI_OBJECTS)
    assert all(c.shape == (512,) for c in codes.values())
    assert not np.allclose(codes["cubesmall"], codes["spheremedium"])


def test_simplify_for_rendering():
    sphere = trimesh.creation.icosphere(subdivisions=4)  # 5120 faces
    small, method = simplify_for_rendering(sphere, 1000)
    assert 0 < len(small.faces) <= 1000 and method in ("quadric", "clustering")
    same, method = simplify_for_rendering(sphere, 10000)
    assert same is sphere and method == ""


def test_params_section_is_typed():
    cfg = from_dict(ExtractPregraspsConfig, load_params(REPO / "params.yaml")["extract_pregrasps"])
    assert cfg.split("torusmedium") == "train" and cfg.split("mug") == "test"
    assert cfg.split("spheremedium") == "test" and cfg.split("teapot") == "other"
    with pytest.raises(ValueError, match="unknown key.*thresh"):
        from_dict(ExtractPregraspsConfig, {"objects": {"thresh": 0.1}}, "x")
    with pytest.raises(ValueError, match="both train and test"):
        ExtractPregraspsConfig(train_objects=("mug",), test_objects=("mug",))
