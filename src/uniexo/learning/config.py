"""What DAgger needs that the paper fixes (defaults, cited) or leaves open (a one-line reason each).

Paper Sec. III-B: rounds 0-3, beta 1 then 0, 30-step sequences, 4 skills x 8192 envs x 30 steps per
round, lambda_KL = 0.001, prior N(0.95 z_{t-1}, (1 - 0.95^2) I). The latent's reset value is zeros
(fixed in `policies.unified`, open in the paper).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uniexo.errors import InputError
from uniexo.typed_config import bounds


@dataclass
class DaggerConfig:
    """DAgger rounds and the student's retraining (Eq. 7)."""

    rounds: int = field(default=4, metadata=bounds(ge=1))  # paper: rounds 0-3
    # beta_r, the probability that the expert acts in round r, one per round. Paper: 1 in round 0 (no student
    # yet), then 0 (the student acts, its states labelled by the experts)
    beta: tuple[float, ...] = field(default=(1.0, 0.0, 0.0, 0.0), metadata=bounds(ge=0, le=1))
    sequence_length: int = field(default=30, metadata=bounds(ge=1))  # paper: 30-step sequences
    lambda_kl: float = field(default=0.001, metadata=bounds(ge=0))  # paper Eq. 7
    latent_rho: float = field(default=0.95, metadata=bounds(ge=0, lt=1))  # paper Eq. 7 prior
    optimizer: Literal["adam", "adamw", "sgd"] = "adam"  # open: Adam, the usual choice for cloning large MLPs
    learning_rate: float = field(default=1e-4, metadata=bounds(gt=0))  # open: 2x the experts' 5e-5; supervised
    epochs_per_round: int = field(default=5, metadata=bounds(ge=1))  # open: a few passes; later rounds see more data
    batch_size: int = field(default=256, metadata=bounds(ge=1))  # open: sequences per update (7680 pairs)
    max_grad_norm: float | None = field(default=1.0, metadata=bounds(gt=0))  # open: rsl_rl's PPO default
    sample_latent: bool = True  # open: reparameterised z in training (the KL then shapes a real noise), mean in eval
    keep_optimizer: bool = True  # open: Adam's moments carry over from round to round (one continuing fit)
    obs_dtype: Literal["float16", "float32"] = "float16"  # open: halves the set; obs are O(1) root-frame values
    shard_sequences: int = field(default=1024, metadata=bounds(ge=1))  # ~90 MB per shard at paper sizes
    selection_action_noise: float = field(default=0.1, metadata=bounds(ge=0))  # open: excitation noise std to pick
    # the round by tracking success (the paper picks round 3 this way without the level)

    def validate(self) -> None:
        if len(self.beta) != self.rounds:
            raise InputError(
                "dagger", f"one beta per round: {self.rounds} rounds, {len(self.beta)} values", field="beta"
            )
