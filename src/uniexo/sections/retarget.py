"""Section `retarget`: IK settings and workers."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uniexo.motion.retarget.config import RetargetConfig
from uniexo.typed_config import bounds


@dataclass
class RetargetStageConfig:
    """Stage `retarget`: IK settings and workers."""

    workers: int = field(default=2, metadata=bounds(ge=1))
    on_bad_clip: Literal["error", "skip"] = "error"
    ik: RetargetConfig = field(default_factory=RetargetConfig)
