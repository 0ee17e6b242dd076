"""Section `data` of params.yaml: where clips come from and how they are split."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uniexo.motion.synthetic.config import SyntheticConfig
from uniexo.typed_config import bounds


@dataclass
class DataConfig:
    """Stage `data`: where clips come from and how they are split."""

    source: str = "synthetic"  # "synthetic" or a folder of real clips (BVH / SMPL .npz / MyoSkeleton .npz)
    manifest: str = "MANIFEST.tsv"  # skill labels for real data: a file inside `source` (columns file, skill)
    on_bad_clip: Literal["error", "skip"] = "error"
    # 1/11: train:validation:test = 9:1:1, Table I's ~9:1 train:test with the validation split on top
    test_fraction: float = field(default=0.0909, metadata=bounds(gt=0, lt=1))
    validation_fraction: float = field(default=0.1, metadata=bounds(gt=0, lt=1))  # of the training clips, per skill
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)
