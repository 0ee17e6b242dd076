"""Section `stitch`: transition sequences through a standing pose (paper Sec. III-D)."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.errors import InputError
from uniexo.typed_config import bounds, check_ranges


@dataclass
class StitchConfig:
    """Stage `stitch`: transition sequences through a standing pose (paper Sec. III-D)."""

    num_sequences: int = field(default=600, metadata=bounds(ge=1))
    clips_min: int = field(default=2, metadata=bounds(ge=2))  # a transition needs two clips
    clips_max: int = field(default=4, metadata=bounds(ge=2))
    stand_seconds: float = field(default=1.5, metadata=bounds(gt=0))
    blend_seconds: float = field(default=0.5, metadata=bounds(ge=0.01))
    max_junction_jump_m: float = field(default=0.01, metadata=bounds(gt=0))  # paper: pelvis continuous to within 1 cm

    def __post_init__(self) -> None:  # also built from the `uniexo stitch` flags, not only from params
        check_ranges(self, "stitch")
        self.validate()

    def validate(self) -> None:
        """The rules `motion.stitch` enforces, checked at load instead of after retargeting."""
        if self.clips_min > self.clips_max:
            raise InputError(
                "stitch", f"clips_min {self.clips_min} exceeds clips_max {self.clips_max}", field="clips_min"
            )
        if 2 * self.blend_seconds > self.stand_seconds:
            raise InputError(
                "stitch",
                f"must be at most half of stand_seconds ({self.stand_seconds}), got {self.blend_seconds}",
                field="blend_seconds",
            )
