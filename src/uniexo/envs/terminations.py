"""Termination terms: tracking failure (Sec. II-C) and the two time-outs (truncations)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs.state import TrackingState

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


def mean_body_deviation(pos_err: torch.Tensor) -> torch.Tensor:
    """Mean over the tracked bodies of the norm of the pelvis-referenced position error (m)."""
    return torch.linalg.vector_norm(pos_err, dim=-1).mean(-1)


def exceeds(deviation: torch.Tensor, threshold: float) -> torch.Tensor:
    """deviation > threshold, and NaN (a diverged simulation) counts as exceeded."""
    return ~(deviation <= threshold)


def tracking_failure(env: "ManagerBasedRlEnv", threshold: float) -> torch.Tensor:
    return exceeds(mean_body_deviation(TrackingState.of(env).errors().pos), threshold)


def motion_end(env: "ManagerBasedRlEnv") -> torch.Tensor:
    """The reference clip has no frame left (a time-out, not a failure)."""
    return TrackingState.of(env).command.at_end


def time_out(env: "ManagerBasedRlEnv") -> torch.Tensor:
    """Truncation: the clip ended or the episode reached its length limit (one term, since each
    termination term costs a device sync in mjlab's reset)."""
    return motion_end(env) | (env.episode_length_buf >= env.max_episode_length)
