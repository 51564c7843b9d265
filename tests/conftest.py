"""Shared fixtures. Real AMASS samples live in ../shared/fixtures (never in the repo); tests that
need them skip when that folder is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO.parent / "shared" / "fixtures"


@pytest.fixture(scope="session")
def amass_fixtures() -> Path:
    path = FIXTURES / "amass"
    if not (path / "ACCAD_C3_Run_stageii_smplx.npz").is_file():
        pytest.skip("../shared/fixtures/amass not present")
    return path


@pytest.fixture(scope="session")
def mini_library(tmp_path_factory) -> Path:
    """A motion library retargeted from the generated mini data set (short clips), on disk."""
    from pdc.data.build_library import build_motion_library
    from pdc.data.mini import MiniDataConfig, generate_mini
    from pdc.data.retarget import RetargetConfig

    root = tmp_path_factory.mktemp("mini")
    generate_mini(root / "raw", MiniDataConfig(duration_scale=0.5))
    build_motion_library(root / "raw" / "amass", root / "raw" / "grab", root / "motions",
                         RetargetConfig(), progress=False)
    return root / "motions" / "motions.npz"
