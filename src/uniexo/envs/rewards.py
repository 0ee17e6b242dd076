"""Reward terms of the imitation task: Eq. (1)-(4) of the paper (Sec. II-C), weighted and summed as in Eq. (5).

Each term is a pure function of error tensors (unit-testable) plus a thin mjlab wrapper that reads
the shared `TrackingState`. Weights and alphas live in `ImitationTaskConfig`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs import frames
from uniexo.envs.state import TrackingState

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


def exp_mean_sq(err: torch.Tensor, alpha: float) -> torch.Tensor:
    """exp(-alpha * mean e^2): e (N, K, 3) body errors (squared norm, mean over K) or (N, K) scalars."""
    sq = (err * err).sum(-1) if err.dim() == 3 else err * err
    return torch.exp(-alpha * sq.mean(-1))


def upright(root_mat: torch.Tensor, heading: torch.Tensor, alpha: float = 3.0) -> torch.Tensor:
    """exp(-alpha (theta_x^2 + theta_y^2)), the pelvis tilt from vertical (root orientation and its
    heading frame as (N, 3, 3) matrices)."""
    tx, ty = frames.tilt_angles_from_matrix(root_mat, heading)
    return torch.exp(-alpha * (tx * tx + ty * ty))


def muscle_energy(act: torch.Tensor, alpha: float = 0.05) -> torch.Tensor:
    """exp(-alpha (||a||_1 + ||a||_2)) of the activations."""
    return torch.exp(-alpha * (act.abs().sum(-1) + torch.linalg.vector_norm(act, dim=-1)))


def root_velocity(vel_err_xy: torch.Tensor, alpha: float = 5.0) -> torch.Tensor:
    """exp(-alpha ||v_ref_xy - v_xy||^2) of the pelvis, world frame."""
    return torch.exp(-alpha * (vel_err_xy * vel_err_xy).sum(-1))


# mjlab terms ----------------------------------------------------------------------------------


def body_position(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(TrackingState.of(env).errors().pos, alpha)


def body_velocity(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(TrackingState.of(env).errors().vel, alpha)


def joint_angle(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(TrackingState.of(env).errors().q, alpha)


def joint_velocity(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(TrackingState.of(env).errors().qd, alpha)


def upright_term(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    kin = TrackingState.of(env).kinematics()
    return upright(kin.root_mat, kin.heading, alpha)


def muscle_energy_term(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return muscle_energy(TrackingState.of(env).activations(), alpha)


def root_velocity_term(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return root_velocity(TrackingState.of(env).errors().pelvis_vel[:, 0:2], alpha)
