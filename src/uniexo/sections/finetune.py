"""Section `finetune`: PPO on the unified set from the selected student (paper Sec. III-C)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from uniexo.rl.config import TrainConfig
from uniexo.typed_config import bounds


@dataclass
class FinetuneConfig(TrainConfig):
    """Stage `finetune`: PPO on the unified set from the selected DAgger student (Sec. III-C). The actor is the
    student (its sizes come from `dagger`); `actor.*` here is unused, `critic.*` builds the fresh critic."""

    UNUSED_FIELDS: ClassVar[tuple[str, ...]] = ("actor",)  # not in params.yaml: the actor is the DAgger student

    iterations: int = field(default=8000, metadata=bounds(ge=1))  # open: see params.yaml
    critic_warmup_iterations: int = field(default=50, metadata=bounds(ge=0))  # open: see params.yaml
