"""Per-step training metrics of the imitation task (device scalars: means over envs, no sync)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs.actions import MuscleExcitationAction
from uniexo.envs.state import TrackingState
from uniexo.envs.terminations import mean_body_deviation

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


def tracking_metrics(env: "ManagerBasedRlEnv") -> dict[str, torch.Tensor]:
    """Pelvis-referenced (the termination's) and world-frame tracked-body errors, in m; the share of the policy's
    excitations that the [0, 1] clamp cut (below 0, above 1)."""
    errors = TrackingState.of(env).errors()
    world = torch.linalg.vector_norm(errors.pos + errors.pelvis_pos[:, None, :], dim=-1).mean(-1)
    out = {"tracking_error_m": mean_body_deviation(errors.pos).mean(), "world_error_m": world.mean()}
    raw = excitations(env)
    if raw is not None:
        out["excitation_below_0"] = (raw < 0).float().mean()
        out["excitation_above_1"] = (raw > 1).float().mean()
    return out


def excitations(env: "ManagerBasedRlEnv") -> torch.Tensor | None:
    """The muscle excitations the policy sent last step, before the clamp (None without a muscle action term)."""
    for term in env.action_manager._terms.values():
        if isinstance(term, MuscleExcitationAction):
            return term.raw_action
    return None
