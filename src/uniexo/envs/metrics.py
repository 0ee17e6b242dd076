"""Per-step training metrics of the imitation task (device scalars: means over envs, no sync)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs.state import TrackingState
from uniexo.envs.terminations import mean_body_deviation

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


def tracking_metrics(env: "ManagerBasedRlEnv") -> dict[str, torch.Tensor]:
    """Pelvis-referenced (the termination's) and world-frame tracked-body errors, in m."""
    errors = TrackingState.of(env).errors()
    world = torch.linalg.vector_norm(errors.pos + errors.pelvis_pos[:, None, :], dim=-1).mean(-1)
    return {"tracking_error_m": mean_body_deviation(errors.pos).mean(), "world_error_m": world.mean()}
