"""Section `export`: the exoskeleton controller as the device bundle."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uniexo.typed_config import bounds


@dataclass
class ExportConfig:
    """Stage `export`: the exoskeleton controller as the device bundle (ONNX + sidecar), parity-checked, registered."""

    controller: Literal["coadapt", "predictor"] = "coadapt"  # paper: the co-adapted controller goes on the device
    parity_windows: int = field(default=2000, metadata=bounds(ge=1))  # test-clip windows onnxruntime must match
    register: bool = True  # a new version in the MLflow model registry (a tracking failure is one warning)
