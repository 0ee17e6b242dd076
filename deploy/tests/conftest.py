"""Makes `pi_testkit` and the uninstalled `uniexo_pi` (deploy/src) importable however pytest runs."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
_SRC = str(Path(__file__).resolve().parents[1] / "src")
if _SRC not in sys.path:
    sys.path.insert(0, _SRC)

from pi_testkit import Rig, mlp_weights, write_bundle  # noqa: E402


@pytest.fixture
def weights():
    return mlp_weights(0)


@pytest.fixture
def bundle_dir(tmp_path, weights):
    return write_bundle(tmp_path / "bundle", weights)


@pytest.fixture
def rig_factory(bundle_dir, tmp_path):
    """Rigs (simulated IMUs + virtual CAN motors around the runtime) on the test bundle, closed after the test."""
    rigs = []

    def make(**kw):
        rig = Rig(bundle_dir, log_path=tmp_path / f"log{len(rigs)}.parquet", **kw)
        rigs.append(rig)
        return rig

    yield make
    for r in rigs:
        r.close()
