"""Section `finetune`: PPO on the unified set from the selected student (paper Sec. III-C)."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.rl.config import TrainConfig
from uniexo.typed_config import bounds


@dataclass
class FinetuneConfig(TrainConfig):
    """Stage `finetune`: PPO on the unified set from the selected DAgger student (Sec. III-C). The actor is the
    student (its sizes come from `dagger`); `actor.*` here is unused, `critic.*` builds the fresh critic."""

    critic_warmup_iterations: int = field(default=0, metadata=bounds(ge=0))  # open: see params.yaml
