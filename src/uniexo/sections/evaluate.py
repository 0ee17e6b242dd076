"""Section `evaluate`: Tables II-III and the Results figures."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.errors import InputError
from uniexo.typed_config import bounds


@dataclass
class EvaluateConfig:
    """Stage `evaluate`: Tables II-III and the figures of the paper's Results from the pipeline's checkpoints."""

    num_envs: int = field(default=8192, metadata=bounds(ge=1))  # episodes run side by side (stages, pushes, clips)
    episodes_per_clip: int = field(default=1, metadata=bounds(ge=1))  # Table II: push-free, from frame 0
    push_episodes_per_clip: int = field(default=5, metadata=bounds(ge=1))  # per impulse: pushes come at random phases
    push_impulses_ns: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0)  # paper: 0-60 N s, 10 N s steps
    keyframes_per_clip: int = field(default=4, metadata=bounds(ge=1))  # rendered poses per skill
    render_size: int = field(default=320, metadata=bounds(ge=32))  # pixels per rendered view
    animation_seconds: float = field(default=4.0, metadata=bounds(ge=0))  # of the walk clip; 0: no animation
    lda_directions: int = field(default=3, metadata=bounds(ge=1))  # paper: three directions
    heldout_sequences: int = field(default=60, metadata=bounds(ge=0))  # stitched from the test clips (no-fall rate)

    def validate(self) -> None:
        if not self.push_impulses_ns or any(p < 0 for p in self.push_impulses_ns):
            raise InputError(
                "evaluate", f"non-negative impulses expected, got {self.push_impulses_ns}", field="push_impulses_ns"
            )
