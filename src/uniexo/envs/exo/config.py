"""What the exo-on task takes: the omega scale, Eq. 9's weights (`rewards.TERMS`) and the hip muscles it averages.

The torque limit tau_max is the controller's (`policies.exo_controller.ExoControllerConfig`, from params'
`predictor.controller` through the Stage-1 checkpoint), so training, export and the device share one value.

Paper values are the defaults (Sec. "Stage 2", Eq. 8-9); the choices the paper leaves open carry a
reason here and in params.yaml.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from uniexo.envs.exo.rewards import TERMS, paper_weights
from uniexo.envs.reward_terms import check_names
from uniexo.errors import InputError
from uniexo.model.myoleg import SAGITTAL_HIP_MUSCLES
from uniexo.typed_config import bounds

NUM_HIP_MUSCLES = 22  # paper: "the mean activation of the 22 sagittal hip muscles"


@dataclass
class ExoTaskConfig:
    """The exo-on task on top of the imitation task (`ImitationTaskConfig`)."""

    # tau_max is the controller's (`predictor.controller.tau_max`, carried by the Stage-1 checkpoint): one limit
    # for the trained torque, the exported controller and the device
    # omega_bar = clip(omega / omega_scale, -1, 1). Open: 8 rad/s is about the peak hip flexion velocity of
    # running (walking peaks near 3 rad/s), so only the fastest swings saturate; the stage logs the clipped share.
    omega_scale: float = field(default=8.0, metadata=bounds(gt=0))
    # Eq. 9: {weight, **params} of each term of `envs.exo.rewards.TERMS`, by name (the smoothness weight is negative:
    # a penalty)
    rewards: dict[str, dict[str, float]] = field(default_factory=paper_weights)
    hip_muscles: tuple[str, ...] = SAGITTAL_HIP_MUSCLES  # the 22 of the muscle-saving term (model.myoleg)
    # Which torque the smoothness term differences: "command" (Eq. 9's tau_bar = tau_exo / tau_max, before the 6 Hz
    # filter; the filter would hide most of a jittery command from a "delivered" term) or "delivered".
    smoothness_torque: Literal["delivered", "command"] = "command"

    def validate(self, where: str = "coadapt.exo") -> "ExoTaskConfig":
        check_names(TERMS, self.rewards, where)
        for name, values in self.rewards.items():
            expected = {"weight", *TERMS[name].params}
            if set(values) != expected:
                raise InputError(
                    where, f"expected the keys {sorted(expected)}, got {sorted(values)}", field=f"rewards.{name}"
                )
            negative = sorted(k for k, v in values.items() if k != "weight" and v < 0)
            if negative:
                raise InputError(where, "must be >= 0 (a rate or a gain)", field=f"rewards.{name}.{negative[0]}")
        if len(self.hip_muscles) != NUM_HIP_MUSCLES or len(set(self.hip_muscles)) != NUM_HIP_MUSCLES:
            raise InputError(
                where,
                f"expected {NUM_HIP_MUSCLES} distinct muscles (paper Eq. 9), got {len(set(self.hip_muscles))}",
                field="hip_muscles",
            )
        return self

    def check_muscles(self, muscles: tuple[str, ...], where: str = "coadapt.exo") -> None:
        """Every hip muscle must be a muscle of the model (`muscles`: its muscle names)."""
        self.validate(where)
        unknown = sorted(set(self.hip_muscles) - set(muscles))
        if unknown:
            raise InputError(where, f"not muscles of the model: {unknown}", field="hip_muscles")
