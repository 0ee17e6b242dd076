"""Section `train_expert`: PPO from scratch on one skill (paper Sec. III-A)."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.rl.config import TrainConfig
from uniexo.typed_config import bounds


@dataclass
class TrainExpertConfig(TrainConfig):
    """Stage `train_expert@<skill>`: PPO from scratch on one skill's training clips (paper Sec. III-A)."""

    eval_episodes_per_clip: int = field(default=1, metadata=bounds(ge=1))  # deterministic: 1 is enough
