"""What the Stage-1 hip-moment predictor needs that the paper fixes (defaults, cited) or leaves open (a reason each).

Paper Sec. "Stage 1: kinematic hip moment predictor": 300 ms window at 100 Hz, 122 inputs, a 256-128 SiLU
MLP run once per leg (those live in `policies.exo_controller.ExoControllerConfig`); target low-passed at
6 Hz (Butterworth) and divided by its skill's peak moment; MSE over both legs and all steps; input-only
randomization: ~30 % time warp, angle scale and offset, other-leg time shift (std 15 ms), stance velocity
bump (std 0.35 rad/s), Gaussian sensor noise. Everything else below is open.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uniexo.errors import InputError
from uniexo.policies.exo_controller import ExoControllerConfig
from uniexo.typed_config import bounds


@dataclass
class RandomizationConfig:
    """Input-kinematics randomization (`predictor.augment`), one draw per rollout and epoch."""

    time_warp: float = field(default=0.3, metadata=bounds(ge=0, lt=1))  # paper: ~30 %, the local time-rate deviation
    time_warp_hz: tuple[float, float] = (1.0, 2.0)  # open: rate oscillation; keeps the input within 95 ms of the target
    angle_scale: float = field(default=0.1, metadata=bounds(ge=0, lt=1))  # open: +-10 % range of motion (users, cuffs)
    angle_offset_std: float = field(default=0.035, metadata=bounds(ge=0))  # open: 2 deg, IMU mounting/calibration
    other_leg_shift_std_s: float = field(default=0.015, metadata=bounds(ge=0))  # paper: 15 ms
    bump_std: float = field(default=0.35, metadata=bounds(ge=0))  # paper: 0.35 rad/s
    bump_width: float = field(default=0.5, metadata=bounds(gt=0, le=1))  # open: Hann over the middle half of stance
    bump_stance_s: tuple[float, float] = (0.15, 1.5)  # open: stance phases this long get a bump (not standing)
    angle_noise_std: float = field(default=0.01, metadata=bounds(ge=0))  # open: 0.6 deg, fused-orientation jitter
    velocity_noise_std: float = field(default=0.05, metadata=bounds(ge=0))  # open: gyro noise after the filter

    def validate(self, where: str = "predictor.randomization") -> None:
        lo, hi = self.time_warp_hz
        if not 0 < lo <= hi:
            raise InputError(where, f"need 0 < low <= high, got {self.time_warp_hz}", field="time_warp_hz")
        lo, hi = self.bump_stance_s
        if not 0 < lo <= hi:
            raise InputError(where, f"need 0 < low <= high, got {self.bump_stance_s}", field="bump_stance_s")


@dataclass
class PredictorConfig:
    """Stage `train_predictor`: targets, randomization and the fit."""

    domain_randomization: bool = True  # paper: with DR; false is the paper's "without DR" ablation
    target_lowpass_hz: float = field(default=6.0, metadata=bounds(gt=0))  # paper: 6 Hz Butterworth
    target_filter_order: int = field(default=2, metadata=bounds(ge=1))  # open: run forwards and backwards (4th-order)
    stand_normaliser: Literal["walk", "turn", "backward", "run"] = "walk"  # open: standing takes walking's peak
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    epochs: int = field(default=60, metadata=bounds(ge=1))  # open: each epoch sees fresh randomized variants
    batch_size: int = field(default=1024, metadata=bounds(ge=1))  # open: windows per step (both legs mixed)
    learning_rate: float = field(default=1e-3, metadata=bounds(gt=0))  # open: Adam's usual rate for a small MLP
    weight_decay: float = field(default=0.0, metadata=bounds(ge=0))  # open: DR is the regulariser
    eval_seed_offset: int = field(default=1000, metadata=bounds(ge=0))  # held-out randomized inputs: seed + this
    device: str = "cuda:0"  # the fit's device ("cpu" in smoke)
    figure_seconds: float = field(default=3.0, metadata=bounds(gt=0))  # a few gait cycles per skill in the figure
    # pi_e itself (window, MLP, tau_max, command filter): Stage 1 builds it, its checkpoint carries it on to
    # co-adaptation (the exo task's torque limit), the export and the device
    controller: ExoControllerConfig = field(default_factory=ExoControllerConfig)
