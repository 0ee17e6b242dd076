"""The retargeter's settings (params.yaml `retarget.ik`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.errors import InputError
from uniexo.motion.resample import TARGET_FPS
from uniexo.typed_config import bounds


@dataclass
class RetargetConfig:
    """IK settings. Smoke and paper profiles share these values (quality does not depend on data size).

    Built from params.yaml `retarget.ik` by `uniexo.typed_config.build`, which checks the ranges
    marked on the fields and then `validate()`.
    """

    solver: str = "daqp"  # qpsolvers backend
    iterations: int = field(default=3, metadata=bounds(ge=1))  # solver iterations per frame (warm-started)
    first_frame_iterations: int = field(default=40, metadata=bounds(ge=1))
    damping: float = field(default=1e-4, metadata=bounds(ge=0))  # Levenberg-Marquardt damping of the QP
    pelvis_position_cost: float = field(default=1.0, metadata=bounds(ge=0))
    pelvis_orientation_cost: float = field(default=1.0, metadata=bounds(ge=0))
    foot_cost: float = field(default=1.0, metadata=bounds(ge=0))  # talus and toes position tasks
    knee_cost: float = field(default=0.05, metadata=bounds(ge=0))  # weak knee-position task: each leg's hip rotation
    posture_cost: float = field(default=1e-3, metadata=bounds(ge=0))  # keeps free coordinates (mtp) near neutral
    coupled_limit_margin: float = field(default=0.1, metadata=bounds(ge=0))  # widening (rad or m), frozen knee coords
    joint_limit_margin: float = field(default=0.0, metadata=bounds(ge=0))  # widening (rad) of the other joints' ranges
    per_segment_scaling: bool = True  # False: one uniform scale (leg length) for the whole skeleton
    toe_calibration: bool = True
    foot_heading_sigma_s: float = field(default=0.05, metadata=bounds(ge=0))  # s: foot heading smoothing (0: raw)
    sole_cost: float = field(default=0.1, metadata=bounds(ge=0))  # level-sole task (per foot); 0 disables
    floor_constraint: bool = True  # foot geoms kept above z = 0 by a QP inequality
    floor_margin: float = field(default=0.0005, metadata=bounds(ge=0))  # m above the floor the inequality asks for
    floor_tolerance: float = field(default=0.001, metadata=bounds(ge=0))  # m of penetration that triggers extra iters
    floor_extra_iterations: int = field(default=6, metadata=bounds(ge=0))
    flat_foot_band: float = field(default=0.01, metadata=bounds(ge=0))  # m above the lowest ankle: flat-foot stance
    ground_percentile: float = field(default=5.0, metadata=bounds(ge=0, le=100))  # lower-toe percentile = the floor
    stance_height: float = field(default=0.01, metadata=bounds(ge=0))  # m above flat-foot toes = stance (quality)
    lock_planted_toes: bool = True  # planted toes targets move as the source toe does (no added sliding)
    lock_talus_share: float = field(default=0.5, metadata=bounds(ge=0, le=1))  # share applied to the talus (1: rigid)
    lowpass_hz: float = field(default=8.0, metadata=bounds(ge=0))  # zero-phase low-pass of source joints (0: off)
    level_ground: bool = True  # fit the floor plane under the planted toes and level the clip
    max_ground_tilt_deg: float = field(default=5.0, metadata=bounds(gt=0, le=90))  # steeper: InputError
    fps: float = field(default=TARGET_FPS, metadata=bounds(ge=10, le=1000))  # output frame rate (Hz)

    def validate(self) -> None:
        """Cross-field rules and the solver name (a wrong one would otherwise fail every clip)."""
        import qpsolvers  # lazy: ~15 ms; this is the retarget section's config module

        if self.solver not in qpsolvers.available_solvers:
            raise InputError(
                "RetargetConfig",
                f"unknown or uninstalled QP solver {self.solver!r}; available: {sorted(qpsolvers.available_solvers)}",
                field="solver",
            )
        if self.lowpass_hz >= self.fps / 2:
            raise InputError(
                "RetargetConfig",
                f"{self.lowpass_hz} Hz is not below the Nyquist frequency of fps={self.fps}",
                field="lowpass_hz",
            )
