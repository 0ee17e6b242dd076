"""Section `train_expert`: PPO from scratch on one skill (paper Sec. III-A)."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.rl.config import TrainConfig
from uniexo.typed_config import bounds


@dataclass
class TrainExpertConfig(TrainConfig):
    """Stage `train_expert@<skill>`: PPO from scratch on one skill's training clips (paper Sec. III-A)."""

    eval_episodes_per_clip: int = field(default=1, metadata=bounds(ge=1))  # deterministic: 1 is enough
    # held-out check every N iterations (None: at the end only): a learning curve of the coverage
    eval_every: int | None = field(default=None, metadata=bounds(ge=1))
    # the clip label the expert trains and is checked on (None: its own skill); the CPU ladder's stand rung
    # trains the walk item on standing clips (docs/learning.md)
    train_on: str | None = None
