"""Makes `pi_testkit` importable however pytest is configured (rootdir, import mode)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from pi_testkit import mlp_weights, write_bundle  # noqa: E402


@pytest.fixture
def weights():
    return mlp_weights(0)


@pytest.fixture
def bundle_dir(tmp_path, weights):
    return write_bundle(tmp_path / "bundle", weights)
