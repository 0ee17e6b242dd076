"""Export tests also exercise the device side: make the deploy/ package importable."""

import sys
from pathlib import Path

import pytest
import torch

DEPLOY_SRC = Path(__file__).resolve().parents[2] / "deploy" / "src"
if str(DEPLOY_SRC) not in sys.path:
    sys.path.insert(0, str(DEPLOY_SRC))


@pytest.fixture
def checkpoint(tmp_path):
    from uniexo.export.bundle import synthetic_parity_windows
    from uniexo.policies.exo_controller import ExoController, save_checkpoint

    torch.manual_seed(0)
    model = ExoController()
    model.set_normalizer(synthetic_parity_windows(model))
    path = tmp_path / "exo.pt"
    save_checkpoint(path, model, meta={"stage": "coadapt", "mlflow_run_id": "run-abc"})
    return path
