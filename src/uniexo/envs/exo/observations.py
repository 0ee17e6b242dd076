"""Observation terms of the exo-on task: the per-leg hip window (exo actor) and the exo state (critic)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs.exo.actions import exo_action

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


def hip_windows_obs(env: "ManagerBasedRlEnv") -> torch.Tensor:
    """(N, 2 x 122): leg l's window then leg r's, each this leg first (the predictor's input)."""
    return exo_action(env).windows()


def exo_state_obs(env: "ManagerBasedRlEnv") -> torch.Tensor:
    return exo_action(env).state()
