"""Section `dagger`: the DAgger rounds distilling the experts (paper Sec. III-B)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uniexo.errors import InputError
from uniexo.learning.config import DaggerConfig
from uniexo.typed_config import bounds

DAGGER_STAGE_ROUNDS = 4  # dvc.yaml's `dagger` foreach: [0, 1, 2, 3]


@dataclass
class DaggerStageConfig(DaggerConfig):
    """Stages `dagger@<r>`: DAgger rounds distilling the four experts into the unified policy (Sec. III-B)."""

    envs_per_skill: int = field(default=8192, metadata=bounds(ge=1))  # paper: 4 skills x 8192 envs x 30 steps
    latent_dim: int = field(default=32, metadata=bounds(ge=1))  # paper: z in R^32
    encoder_hidden_dims: tuple[int, ...] = (1024, 512)  # paper
    decoder_hidden_dims: tuple[int, ...] = (2048, 1536, 1024, 1024, 512, 512)  # paper: the expert's sizes
    student_std: Literal["experts", "initial"] = "experts"  # open: the std fine-tuning's PPO starts from

    def validate(self) -> None:
        if self.rounds != DAGGER_STAGE_ROUNDS:
            raise InputError(
                "dagger",
                f"dvc.yaml runs rounds 0-{DAGGER_STAGE_ROUNDS - 1} (stages dagger@0..3, as the "
                f"paper); got {self.rounds}: change dvc.yaml's dagger foreach list with it",
                field="rounds",
            )
        super().validate()
