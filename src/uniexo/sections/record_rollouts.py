"""Section `record_rollouts`: the unified policy rolled out for the predictor's data."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.typed_config import bounds


@dataclass
class RecordRolloutsConfig:
    """Stage `record_rollouts`: the fine-tuned unified policy rolled out on every clip and transition sequence."""

    num_envs: int = field(default=1024, metadata=bounds(ge=1))  # envs per batch (more items run in later batches)
    max_seconds: float | None = field(default=None, metadata=bounds(gt=0))  # None: every item to its end
    min_swing_s: float = field(default=0.1, metadata=bounds(gt=0))  # a touchdown needs this long off the ground
    inverse_dynamics_rollouts: int = field(default=64, metadata=bounds(ge=0))  # rollouts compared with mj_inverse
