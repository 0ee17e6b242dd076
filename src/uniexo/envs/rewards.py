"""Reward terms of the imitation task: Eq. (1)-(4) of the paper (Sec. II-C), weighted and summed as in Eq. (5).

Each term is a pure function of error tensors (unit-testable) plus a thin mjlab wrapper that reads
the shared `TrackingState`, and one entry of `TERMS` (`reward_terms.RewardTerm`): the wrapper, the paper's
weight and alpha. params.yaml's `env.rewards` sets them by name, [weight, alpha] per term.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs import frames
from uniexo.envs.reward_terms import RewardTerm

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

    from uniexo.envs.state import TrackingState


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


def _state(env: "ManagerBasedRlEnv") -> "TrackingState":
    from uniexo.envs.state import TrackingState  # lazy: mujoco, mjlab, warp; the `env` params section reads TERMS

    return TrackingState.of(env)


def body_position(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(_state(env).errors().pos, alpha)


def body_velocity(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(_state(env).errors().vel, alpha)


def joint_angle(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(_state(env).errors().q, alpha)


def joint_velocity(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return exp_mean_sq(_state(env).errors().qd, alpha)


def upright_term(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    kin = _state(env).kinematics()
    return upright(kin.root_mat, kin.heading, alpha)


def muscle_energy_term(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return muscle_energy(_state(env).activations(), alpha)


def root_velocity_term(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    return root_velocity(_state(env).errors().pelvis_vel[:, 0:2], alpha)


TERMS: dict[str, RewardTerm] = {  # Eq. 5 sums them in this order
    "body_position": RewardTerm(body_position, 0.5, {"alpha": 200.0}),  # paper Eq. 1
    "body_velocity": RewardTerm(body_velocity, 0.05, {"alpha": 5.0}),  # paper Eq. 1
    "joint_angle": RewardTerm(joint_angle, 0.4, {"alpha": 20.0}),  # paper Eq. 2
    "joint_velocity": RewardTerm(joint_velocity, 0.05, {"alpha": 1.0}),  # paper Eq. 2
    "upright": RewardTerm(upright_term, 0.1, {"alpha": 3.0}),  # paper Eq. 3
    "muscle_energy": RewardTerm(muscle_energy_term, 0.05, {"alpha": 0.05}),  # paper Eq. 3 (activation energy)
    # paper Eq. 4: fine-tuning and co-adaptation only (`ImitationTaskConfig.root_velocity_reward`)
    "root_velocity": RewardTerm(root_velocity_term, 0.2, {"alpha": 5.0}, switch="root_velocity_reward"),
}


def paper_weights() -> dict[str, tuple[float, float]]:
    """(weight, alpha) of every term, the paper's: the default of `env.rewards`."""
    return {name: (t.weight, t.params["alpha"]) for name, t in TERMS.items()}
