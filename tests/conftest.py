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
