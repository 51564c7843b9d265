"""pdc.vision: overlays on hand-made arrays with hand-computed values; RenderPool on a tiny
scene (a floor, a red free box 1.8 m in front of a fixed camera, a goal arrow) and on the
humanoid's stereo head cameras. Render tests skip when no OpenGL backend can be created."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pdc.vision import overlays as ov  # noqa: E402
from pdc.vision.view import agent_view, encode_depth  # noqa: E402

SCENE = """<mujoco><visual><map znear="0.01" zfar="50"/></visual><worldbody>
<light pos="0 0 3" dir="0 0 -1" castshadow="false"/>
<geom name="floor" type="plane" size="5 5 .1" rgba=".8 .8 .8 1"/>
<camera name="cam" pos="0 -2 0.5" xyaxes="1 0 0 0 0 1" fovy="45"/>
<camera name="cam2" pos="0.1 -2 0.5" xyaxes="1 0 0 0 0 1" fovy="45"/>
<body name="box" pos="0 0 0.5"><freejoint/>
  <geom name="box" type="box" size=".2 .2 .2" rgba="1 0 0 1"/></body>
</worldbody></mujoco>"""
W, H = 48, 40


# ---------------------------------------------------------------- overlays (pure functions)
def test_blend_mask_exact_numbers():
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 100, 101, 255
    mask = np.zeros((4, 4), bool)
    mask[0, 0] = mask[3, 2] = True
    out = ov.blend_mask(rgb, mask, alpha=0.5)
    # 0.5 * 100 + 0 = 50; 0.5 * 101 + 127.5 = 178; 0.5 * 255 + 0 = 127.5 -> 128
    np.testing.assert_array_equal(out[0, 0], [50, 178, 128])
    np.testing.assert_array_equal(out[3, 2], [50, 178, 128])
    untouched = ~mask
    np.testing.assert_array_equal(out[untouched], rgb[untouched])
    assert out.dtype == np.uint8 and rgb[0, 0, 0] == 100  # a new array
    np.testing.assert_array_equal(ov.blend_mask(rgb, mask, alpha=1.0)[0, 0], [0, 255, 0])
    with pytest.raises(ValueError, match="mask shape"):
        ov.blend_mask(rgb, mask[:2])


def test_target_mask_padding_and_ragged():
    seg = np.array([[[-1, 3], [4, 5]],
                    [[-1, 3], [4, 5]]])  # [N=2, H=2, W=2]
    ids = np.array([[3, -1], [4, 5]])  # env 0: {3} (padded), env 1: {4, 5}
    want = np.array([[[0, 1], [0, 0]], [[0, 0], [1, 1]]], bool)
    np.testing.assert_array_equal(ov.target_mask(seg, ids), want)  # -1 padding never matches
    np.testing.assert_array_equal(ov.target_mask(seg, [[3], [4, 5]]), want)
    np.testing.assert_array_equal(ov.target_mask(seg[:, None], ids)[:, 0], want)  # [N, C, H, W]
    np.testing.assert_array_equal(ov.target_mask(seg, np.array([5, 3])),
                                  [[[0, 0], [0, 1]], [[0, 1], [0, 0]]])
    with pytest.raises(ValueError, match="envs"):
        ov.target_mask(seg, [[3]])


def test_hand_squares_corners_and_centre():
    rgb = np.full((3, 2, 10, 10, 3), 7, np.uint8)  # [N, C, H, W, 3]
    out = ov.draw_hand_squares(rgb, left=np.array([0, 1, 2]), right=np.array([2, 0, 1]))
    assert ov.square_size(10) == 3 and ov.square_size(64) == 6
    for i, (l, r) in enumerate([(0, 2), (1, 0), (2, 1)]):
        for c in range(2):
            np.testing.assert_array_equal(out[i, c, 0, 0], ov.HAND_COLORS[l])
            np.testing.assert_array_equal(out[i, c, 2, 2], ov.HAND_COLORS[l])
            np.testing.assert_array_equal(out[i, c, 0, 9], ov.HAND_COLORS[r])
            np.testing.assert_array_equal(out[i, c, 2, 7], ov.HAND_COLORS[r])
            np.testing.assert_array_equal(out[i, c, 3, 0], [7, 7, 7])  # just below the square
            np.testing.assert_array_equal(out[i, c, 0, 3], [7, 7, 7])  # just right of it
            np.testing.assert_array_equal(out[i, c, 5, 5], [7, 7, 7])  # centre
    np.testing.assert_array_equal(ov.HAND_COLORS, [[255, 255, 255], [160, 32, 240], [0, 0, 255]])
    assert (rgb == 7).all()
    with pytest.raises(ValueError, match="hand states"):
        ov.draw_hand_squares(rgb, np.array([0, 1, 3]), np.array([0, 0, 0]))


def test_encode_depth_and_agent_view_layouts():
    np.testing.assert_array_equal(encode_depth(np.array([-1.0, 0.0, 2.0, 4.0, 9.0])),
                                  [0, 0, 128, 255, 255])  # 2 m: 127.5 -> 128
    n, h, w = 2, 10, 10
    out = {"rgb": np.zeros((n, 2, h, w, 3), np.uint8), "seg": np.full((n, 2, h, w), -1),
           "depth": np.full((n, 2, h, w), 2.0, np.float32)}
    out["seg"][0, :, 5, 5] = 8
    hands = np.zeros(n, int)
    rgb = agent_view(out, [[8], [8]], hands, hands, "rgb")
    assert rgb.shape == (n, h, w, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[0, 5, 5], [0, 128, 0])  # green blend of black
    np.testing.assert_array_equal(rgb[1, 5, 5], [0, 0, 0])
    np.testing.assert_array_equal(rgb[0, 0, 0], [255, 255, 255])  # idle hand square
    rgbd = agent_view(out, None, hands, hands, "rgbd")
    assert rgbd.shape == (n, h, w, 4) and (rgbd[..., 3] == 128).all()
    assert agent_view(out, [[8], [8]], hands, hands, "stereo").shape == (n, 2, h, w, 3)
    with pytest.raises(ValueError, match="segmentation=True"):
        agent_view({"rgb": out["rgb"]}, [[8], [8]], hands, hands, "rgb")
    with pytest.raises(ValueError, match="unknown modality"):
        agent_view(out, None, hands, hands, "lidar")


def test_goal_marker_tip_at_body_origin():
    spec = mujoco.MjSpec.from_string(SCENE)
    name = ov.add_goal_marker(spec, length=0.2, radius=0.01)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.mocap_pos[ov.marker_mocap_id(model, name)] = [0.1, 0.2, 0.3]
    mujoco.mj_kinematics(model, data)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{name}_head")
    mesh = model.geom_dataid[g]
    adr, num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    verts_w = model.mesh_vert[adr:adr + num] @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    np.testing.assert_allclose(verts_w.min(0), [0.075, 0.175, 0.3], atol=1e-6)  # tip, r=0.025
    np.testing.assert_allclose(verts_w.max(0)[2], 0.3 + 0.06, atol=1e-6)  # head 0.3 * length
    s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{name}_shaft")
    np.testing.assert_allclose(data.geom_xpos[s][2] + model.geom_size[s][1], 0.5, atol=1e-9)
    ids = [g, s]
    assert (model.geom_contype[ids] == 0).all() and (model.geom_conaffinity[ids] == 0).all()
    assert (model.geom_group[ids] == 2).all()
    with pytest.raises(ValueError, match="no body"):
        ov.marker_mocap_id(model, "nope")


# ---------------------------------------------------------------- RenderPool
def _pool(model, cams=("cam",), **kw):
    from pdc.vision.render import RenderPool
    try:
        return RenderPool(model, cams, W, H, **kw)
    except (ImportError, RuntimeError, AttributeError, OSError) as e:
        pytest.skip(f"no OpenGL backend ({os.environ.get('MUJOCO_GL')}): {e}")


@pytest.fixture(scope="module")
def scene():
    spec = mujoco.MjSpec.from_string(SCENE)
    ov.add_goal_marker(spec)
    spec.body("goal_marker").pos = [3.0, 3.0, 3.0]  # out of view by default
    model = spec.compile()
    pool = _pool(model, ("cam", "cam2"), depth=True, segmentation=True)
    yield model, pool
    pool.close()


def test_render_shapes_seg_depth(scene):
    model, pool = scene
    out = pool.render(np.tile(model.qpos0, (3, 1)))
    assert out["rgb"].shape == (3, 2, H, W, 3) and out["rgb"].dtype == np.uint8
    assert out["depth"].shape == (3, 2, H, W) and out["depth"].dtype == np.float32
    assert out["seg"].shape == (3, 2, H, W) and out["seg"].dtype == np.int32
    box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "box")
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    c = (H // 2, W // 2)
    assert out["seg"][0, 0][c] == box
    assert out["seg"][0, 0, 0, 0] == -1  # sky: the top row looks above the horizon
    assert out["seg"][0, 0, -1, W // 2] == floor  # bottom row: the floor (image top row first)
    assert abs(out["depth"][0, 0][c] - 1.8) < 0.01  # camera y=-2, box face y=-0.2
    r, g, b = out["rgb"][0, 0][c].astype(int)
    assert r > 100 and r > 2 * g and r > 2 * b  # the red box
    assert out["seg"][0, 1][c] == box and not np.array_equal(out["rgb"][0, 0], out["rgb"][0, 1])


def test_render_qpos_mocap_and_determinism(scene):
    model, pool = scene
    q = np.tile(model.qpos0, (2, 1))
    q[1, 0] = 0.4  # the box slides 40 cm to the right in env 1
    out = pool.render(q)
    assert not np.array_equal(out["rgb"][0], out["rgb"][1])
    again = pool.render(q)
    assert all(np.array_equal(out[k], again[k]) for k in out)  # same input, same bytes
    one = pool.render(q[:1])  # N changes between calls
    np.testing.assert_array_equal(one["rgb"][0], out["rgb"][0])
    mid = ov.marker_mocap_id(model)
    mpos = np.tile(model.body_pos[model.body_mocapid == mid][:1], (2, 1, 1))
    mpos[1, mid] = [0.0, -0.5, 0.6]  # in front of the box
    mquat = np.tile([1.0, 0, 0, 0], (2, model.nmocap, 1))
    moved = pool.render(q[[0, 0]], mpos, mquat)
    np.testing.assert_array_equal(moved["rgb"][0], out["rgb"][0])
    assert not np.array_equal(moved["rgb"][1], out["rgb"][0])
    head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "goal_marker_head")
    shaft = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "goal_marker_shaft")
    assert np.isin([head, shaft], moved["seg"][1]).all()
    assert np.array_equal(pool.render(q)["rgb"], out["rgb"])  # mocap back to the defaults


def test_render_two_workers_match_one(scene):
    model, pool = scene
    rng = np.random.default_rng(0)
    q = np.tile(model.qpos0, (5, 1))
    q[:, :3] += rng.uniform(-0.3, 0.3, (5, 3))
    with _pool(model, ("cam", "cam2"), depth=True, segmentation=True, workers=2) as two:
        a, b = pool.render(q), two.render(q)
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_render_errors(scene):
    model, pool = scene
    with pytest.raises(ValueError, match="the model has"):
        _pool(model, ("nope",))
    with pytest.raises(ValueError, match="qpos must be"):
        pool.render(np.zeros((2, model.nq + 1)))
    with pytest.raises(ValueError, match="mocap_pos"):
        pool.render(np.tile(model.qpos0, (2, 1)), np.zeros((1, 1, 3)))
    before = (model.vis.global_.offwidth, model.vis.quality.offsamples)
    p = _pool(model)
    assert (model.vis.global_.offwidth, model.vis.quality.offsamples) == before  # restored
    p.close()
    p.close()  # idempotent
    with pytest.raises(RuntimeError, match="after close"):
        p.render(np.tile(model.qpos0, (1, 1)))


def test_paint_geoms_turns_floor_red():
    model = mujoco.MjModel.from_xml_string(SCENE)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    np.testing.assert_array_equal(ov.handle_geoms(model, group=0), np.arange(model.ngeom))
    with _pool(model) as pool:
        q = np.tile(model.qpos0, (1, 1))
        before = pool.render(q)["rgb"][0, 0, -1, W // 2].astype(int)
        ov.paint_geoms(model, [floor])
        after = pool.render(q)["rgb"][0, 0, -1, W // 2].astype(int)
    assert abs(before[0] - before[1]) < 10  # grey
    assert after[0] > 100 and after[1] < 30 and after[2] < 30
    np.testing.assert_array_equal(model.geom_rgba[floor], ov.RED)


def test_humanoid_stereo_pair_differs():
    from pdc.humanoid.builder import HumanoidConfig, build_model
    from pdc.vision.view import MODALITIES
    from pdc.vision.render import RenderPool
    model = build_model(HumanoidConfig())
    try:
        pool = RenderPool(model, MODALITIES["stereo"], 80, 80, segmentation=True)
    except (ImportError, RuntimeError, AttributeError, OSError) as e:
        pytest.skip(f"no OpenGL backend: {e}")
    with pool:
        out = pool.render(np.tile(model.qpos0, (2, 1)))
    assert out["rgb"].shape == (2, 2, 80, 80, 3)
    assert not np.array_equal(out["rgb"][:, 0], out["rgb"][:, 1])  # 6 cm baseline
    hands = np.array([ov.HAND_READY, ov.HAND_GRASP])
    view = agent_view(out, None, hands, hands, "stereo")
    assert view.shape == (2, 2, 80, 80, 3)
    np.testing.assert_array_equal(view[1, 1, 0, 0], ov.HAND_COLORS[ov.HAND_GRASP])


def test_humanoid_head_camera_looks_forward():
    """The egocentric view: -z of the head cameras is the humanoid's forward (+x) at rest."""
    from pdc.humanoid.builder import HumanoidConfig, build_model
    model = build_model(HumanoidConfig())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    view_w = -data.cam_xmat[model.camera("head_cam").id].reshape(3, 3)[:, 2]
    np.testing.assert_allclose(view_w, [1, 0, 0], atol=1e-6)  # forward: +x at the rest pose


# ---------------------------------------------------------------- the mask without a seg pass
def test_target_mask_from_depth_equals_segmentation_and_blends(scene):
    """``render(targets=)``: the target's pixels (its depth drawn alone equals the scene's)
    are exactly the segmentation pass's, also behind an occluder (the goal arrow in front of
    the box in env 1); the agent's view blends them by ``blend_mask`` and leaves the arrow."""
    model, pool = scene
    box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "box")
    arrow = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"goal_marker_{p}")
             for p in ("head", "shaft")]
    q = np.tile(model.qpos0, (3, 1))
    q[2, 0] = 5.0  # env 2: the box out of view
    mpos = np.tile(model.body_pos[model.body_mocapid >= 0][None], (3, 1, 1))
    mpos[1, ov.marker_mocap_id(model)] = [0.0, -0.8, 0.42]  # in front of the box, env 1
    out = pool.render(q, mpos, targets=[[box], [box], [box]], segmentation=True)
    want = out["seg"] == box
    assert out["mask"].dtype == bool and out["mask"].shape == (3, 2, H, W)
    np.testing.assert_array_equal(out["mask"], want)
    assert want[0].sum() > 100 and not want[2].any()
    assert np.isin(arrow, out["seg"][1]).any() and want[1].sum() < want[0].sum()  # occluded
    alone = pool.render(q, mpos, targets=[[box], [box], [box]], segmentation=False)
    assert "seg" not in alone and set(alone) == {"rgb", "depth", "mask"}
    np.testing.assert_array_equal(alone["mask"], want)
    np.testing.assert_array_equal(alone["rgb"], out["rgb"])  # passes do not disturb colour
    hands = np.array([ov.HAND_IDLE, ov.HAND_READY, ov.HAND_GRASP])
    view = agent_view(alone, [[box]] * 3, hands, hands, "stereo")
    ref = ov.draw_hand_squares(ov.blend_mask(out["rgb"], want), hands, hands)
    np.testing.assert_array_equal(view, ref)  # the blend rule on exactly the target pixels
    on_arrow = np.isin(out["seg"], arrow)
    on_arrow[..., :ov.square_size(W), :] = False  # the squares' rows
    np.testing.assert_array_equal(view[on_arrow], out["rgb"][on_arrow])  # arrow unchanged
    s = ov.square_size(W)
    for i, h in enumerate(hands):
        assert (view[i, :, :s, :s] == ov.HAND_COLORS[h]).all()
        assert (view[i, :, :s, -s:] == ov.HAND_COLORS[h]).all()
    none = pool.render(q, mpos, targets=np.full((3, 2), -1))  # padding only: no mask
    assert not none["mask"].any()


def test_tiled_batch_equals_each_env_alone(scene):
    """Each env's tiles land in its own images: rendered in a batch of 7 (2 workers too) or
    alone, the colours and masks are the same bytes."""
    model, pool = scene
    box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "box")
    rng = np.random.default_rng(1)
    q = np.tile(model.qpos0, (7, 1))
    q[:, :3] += rng.uniform(-0.4, 0.4, (7, 3))
    batch = pool.render(q, targets=np.full(7, box))
    for i in range(7):
        one = pool.render(q[i:i + 1], targets=[box])
        np.testing.assert_array_equal(one["rgb"][0], batch["rgb"][i])
        np.testing.assert_array_equal(one["mask"][0], batch["mask"][i])
    assert len({batch["rgb"][i].tobytes() for i in range(7)}) == 7


def test_low_poly_quality_is_restored_and_close():
    from pdc.humanoid.builder import HumanoidConfig, build_model
    from pdc.vision.render import RenderPool
    from pdc.vision.view import MODALITIES
    model = build_model(HumanoidConfig())
    before = (model.vis.quality.numslices, model.vis.quality.numstacks)
    q = np.tile(model.qpos0, (2, 1))
    q[1, 2] -= 0.3
    try:
        ref = RenderPool(model, MODALITIES["stereo"], 80, 80)
    except (ImportError, RuntimeError, AttributeError, OSError) as e:
        pytest.skip(f"no OpenGL backend: {e}")
    with ref, RenderPool(model, MODALITIES["stereo"], 80, 80, quality=(8, 4)) as low:
        a, b = ref.render(q)["rgb"].astype(int), low.render(q)["rgb"].astype(int)
    assert (model.vis.quality.numslices, model.vis.quality.numstacks) == before
    assert np.abs(a - b).mean() < 0.5 and (np.abs(a - b) > 8).mean() < 0.01


def test_coarse_plane_grid_is_restored_reaches_the_context_and_is_close():
    """``plane_grid``: the render context draws the floor as that grid (the same bytes as a
    pool made on a model whose plane has that spacing), the caller's model keeps its own, and
    at 0.5 m (the envs' view) the humanoid's stereo images stay within the low-poly bounds."""
    from pdc.envs.tabletop_view import RENDER_PLANE_GRID
    from pdc.humanoid.builder import HumanoidConfig, build_model
    from pdc.vision.render import RenderPool
    from pdc.vision.view import MODALITIES
    model = build_model(HumanoidConfig())
    floor = model.geom("floor").id
    before = model.geom_size[floor].copy()
    q = np.tile(model.qpos0, (2, 1))
    q[1, 2] -= 0.3
    cams = MODALITIES["stereo"]
    try:
        ref = RenderPool(model, cams, 80, 80)
    except (ImportError, RuntimeError, AttributeError, OSError) as e:
        pytest.skip(f"no OpenGL backend: {e}")
    with ref, RenderPool(model, cams, 80, 80, plane_grid=RENDER_PLANE_GRID) as coarse, \
            RenderPool(model, cams, 80, 80, plane_grid=20.0) as one_quad:
        a = ref.render(q)["rgb"].astype(int)
        b = coarse.render(q)["rgb"].astype(int)
        c = one_quad.render(q)["rgb"].astype(int)
    np.testing.assert_array_equal(model.geom_size[floor], before)  # restored
    other = build_model(HumanoidConfig())
    other.geom_size[other.geom("floor").id, 2] = RENDER_PLANE_GRID
    with RenderPool(other, cams, 80, 80) as same:
        np.testing.assert_array_equal(same.render(q)["rgb"], b)
    assert np.abs(a - b).mean() < 0.5 and (np.abs(a - b) > 8).mean() < 0.01
    assert np.abs(a - c).mean() > np.abs(a - b).mean()  # the grid reaches the lighting
    with pytest.raises(ValueError, match="plane_grid"):
        RenderPool(model, cams, 80, 80, plane_grid=0.0)


def test_stereo_eyes_six_cm_apart():
    from pdc.humanoid.builder import HumanoidConfig, build_model
    model = build_model(HumanoidConfig())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    left, right = (data.cam_xpos[model.camera(c).id] for c in ("head_cam_left", "head_cam_right"))
    assert abs(np.linalg.norm(left - right) - 0.06) < 1e-9
    np.testing.assert_allclose(data.cam_xmat[model.camera("head_cam_left").id],
                               data.cam_xmat[model.camera("head_cam_right").id])  # parallel
