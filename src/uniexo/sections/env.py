"""Section `env`: the simulation every training stage shares."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from uniexo.envs.reward_terms import check_names
from uniexo.envs.rewards import TERMS, paper_weights
from uniexo.errors import InputError
from uniexo.typed_config import bounds

_DEVICE = re.compile(r"cpu|cuda(:\d+)?")


@dataclass
class EnvConfig:
    """The simulation every training stage shares (experts, DAgger, fine-tuning, rollouts)."""

    num_envs: int = field(default=8192, metadata=bounds(ge=1))
    device: str = "cuda:0"  # "cpu" (Warp's CPU device) or "cuda" / "cuda:N"
    episode_length_s: float | None = field(default=None, metadata=bounds(gt=0))  # None: from the data
    termination_threshold_m: float = field(default=0.3, metadata=bounds(gt=0))  # paper: mean body error > 0.3 m ends
    cpu_engine: str = "mujoco"  # on the CPU device: C MuJoCo substeps (threaded) or "warp" (Warp's serial kernels)
    cpu_threads: int | None = field(default=None, metadata=bounds(ge=1))  # the C engine's threads; None: the cores
    # paper Eq. 1-5: (weight, alpha) of each term of `envs.rewards.TERMS`, by name
    rewards: dict[str, tuple[float, float]] = field(default_factory=paper_weights)

    def validate(self) -> None:
        if not _DEVICE.fullmatch(self.device):
            raise InputError("env", f"expected cpu, cuda or cuda:N, got {self.device!r}", field="device")
        if self.cpu_engine not in ("mujoco", "warp"):
            raise InputError("env", f"expected mujoco or warp, got {self.cpu_engine!r}", field="cpu_engine")
        check_names(TERMS, self.rewards, "env")

    def episode_length(self, longest_motion_s: float) -> float:
        """The episode time limit: the set value, or (None) the longest clip or stitched sequence."""
        if self.episode_length_s is not None:
            return self.episode_length_s
        if not longest_motion_s > 0:
            raise InputError(
                "env",
                f"no motion to take the episode length from (longest {longest_motion_s} s)",
                field="episode_length_s",
            )
        return float(longest_motion_s)
