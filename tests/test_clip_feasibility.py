"""The clip-feasibility measure (pdc.tools.clip_feasibility) on hand-checkable clips: a standing
frame held still, lifted, dropped, slid; and the command over the generated mini library."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pdc.data.motionlib import MotionLibrary
from pdc.humanoid import skeleton as sk
from pdc.tools import clip_feasibility as cf

FPS, FRAMES = 30.0, 7


@pytest.fixture(scope="module")
def standing(mini_library):
    """(FeasibilityModel, qpos [nq]) of the idle clip's first frame: both feet flat on z = 0."""
    lib = MotionLibrary.load(mini_library)
    names = [cf.short_name(n) for n in lib.clip_names]
    fm = cf.FeasibilityModel(sk.Skeleton(lib.skeleton_offsets.astype(np.float64),
                                         lib.pelvis_rest_s.astype(np.float64)))
    return fm, cf.clip_qpos(lib.clip(names.index("idle")))[0]


def held(qpos: np.ndarray, root: np.ndarray | None = None) -> np.ndarray:
    """``qpos`` repeated FRAMES times, the root position plus ``root`` [FRAMES, 3] if given."""
    out = np.repeat(qpos[None], FRAMES, axis=0)
    if root is not None:
        out[:, :3] += root
    return out


def test_standing_still_the_floor_carries_body_weight(standing):
    """Breaks if the contacts' forces were not fitted (MuJoCo's soft contacts give no force at
    zero depth) or the pyramid edges pointed the wrong way."""
    fm, q = standing
    out = cf.trajectory_feasibility(fm, held(q), FPS)
    np.testing.assert_allclose(out["contact"][:, 2], 1.0, atol=0.01)
    assert out["force"].max() < 0.01 and out["torque"].max() < 0.01
    assert out["cop_out"].max() < 0.005
    assert out["slide"].size == 4 * (FRAMES - 2) and out["slide"].max() < 1e-4


def test_in_the_air_the_residual_is_body_weight(standing):
    """10 cm above the floor no contact helps: the pelvis needs m g (breaks if contacts were
    counted at any distance or the weight were wrong)."""
    fm, q = standing
    out = cf.trajectory_feasibility(fm, held(q, np.array([0.0, 0.0, 0.1])), FPS)
    np.testing.assert_allclose(out["force"], 1.0, atol=0.01)
    np.testing.assert_allclose(out["need_z"], 1.0, atol=0.01)
    assert np.abs(out["contact"]).max() == 0.0 and out["slide"].size == 0
    assert np.isinf(out["cop_out"]).all()


def test_free_fall_needs_nothing(standing):
    """Falling at g from 30 cm up: zero residual (breaks if qacc had the wrong sign or scale)."""
    fm, q = standing
    t = np.arange(FRAMES) / FPS
    drop = np.stack([0 * t, 0 * t, 0.3 - 0.5 * fm.gravity * t**2], axis=1)
    out = cf.trajectory_feasibility(fm, held(q, drop), FPS)
    assert out["force"].max() < 0.01 and out["torque"].max() < 0.01


def test_gliding_feet_slide_at_the_glide_speed(standing):
    """The standing pose carried at 0.3 m/s: no force needed (constant velocity), every planted
    foot slides at 0.3 m/s."""
    fm, q = standing
    t = np.arange(FRAMES) / FPS
    glide = np.stack([0.3 * t, 0 * t, 0 * t], axis=1)
    out = cf.trajectory_feasibility(fm, held(q, glide), FPS)
    np.testing.assert_allclose(out["slide"], 0.3, atol=1e-3)
    assert out["force"].max() < 0.01


def test_command_reports_every_clip(mini_library, capsys):
    """One table row and one JSON entry per clip; a standing clip needs no help."""
    assert cf.main(["--motions", str(mini_library)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    report = json.loads(lines[-1])
    names = [cf.short_name(n) for n in MotionLibrary.load(mini_library).clip_names]
    assert list(report["clips"]) == names
    assert sum(line.startswith(("| idle ", "| walk_")) for line in lines) == 3
    idle = report["clips"]["idle"]
    assert idle["force_p95"] < 0.01 and idle["slide_max"] < 0.01
    for figures in report["clips"].values():
        assert all(np.isfinite(v) for v in figures.values())
