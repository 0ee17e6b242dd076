"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_MOCAP = REPO.parent / "shared" / "mocap"


@pytest.fixture(scope="session")
def shared_mocap() -> Path:
    if not SHARED_MOCAP.is_dir():
        pytest.skip(f"real mocap folder {SHARED_MOCAP} is absent (it lives beside the repository in the dev setup)")
    return SHARED_MOCAP
