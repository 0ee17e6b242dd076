"""DAgger for the unified policy (paper Sec. III-B, Eq. 7) as pure functions.

loss = ||pi_theta(s_t) - pi_k(s_t)||^2 + lambda_KL * KL(enc(o_ref_t, z_{t-1}) || N(rho z_{t-1}, (1 - rho^2) I)),
with lambda_KL = 0.001 and rho = 0.95; pi_k is the expert of the skill env k is tracking. The squared
norm is summed over the action dimensions (the paper's ||.||^2) and, like the KL summed over the latent
dimensions, averaged over the state-action pairs of the batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import torch

LAMBDA_KL = 0.001  # paper Eq. 7
RHO = 0.95  # paper Eq. 7: prior N(0.95 z_{t-1}, (1 - 0.95^2) I)


class DaggerLoss(NamedTuple):
    """Eq. 7 and its two terms (each a scalar tensor; `total` is what is minimised)."""

    total: torch.Tensor
    action: torch.Tensor  # squared action error, summed over action dims, mean over pairs
    kl: torch.Tensor  # latent prior KL, summed over latent dims, mean over pairs


def latent_prior_kl(mu: torch.Tensor, std: torch.Tensor, z_prev: torch.Tensor, rho: float = RHO) -> torch.Tensor:
    """KL(N(mu, std^2) || N(rho z_prev, (1 - rho^2) I)) summed over the last (latent) dimension.

    The prior keeps successive latents correlated: an AR(1) process whose stationary variance is 1.
    """
    if not 0.0 <= rho < 1.0:
        raise ValueError(f"rho must be in [0, 1) (prior variance 1 - rho^2 > 0), got {rho}")
    var_p = 1.0 - rho * rho
    var_q = std.square()
    kl = 0.5 * (math.log(var_p) - torch.log(var_q) + (var_q + (mu - rho * z_prev).square()) / var_p - 1.0)
    return kl.sum(dim=-1)


def dagger_loss(
    student_actions: torch.Tensor,
    teacher_actions: torch.Tensor,
    mu: torch.Tensor,
    std: torch.Tensor,
    z_prev: torch.Tensor,
    lambda_kl: float = LAMBDA_KL,
    rho: float = RHO,
) -> DaggerLoss:
    """Eq. 7 over any leading dims ([B] or [T, B]): action and latent tensors share them."""
    if student_actions.shape != teacher_actions.shape:
        raise ValueError(f"student actions {tuple(student_actions.shape)} != teacher {tuple(teacher_actions.shape)}")
    if not (mu.shape == std.shape == z_prev.shape) or mu.shape[:-1] != student_actions.shape[:-1]:
        raise ValueError(
            f"latent shapes mu {tuple(mu.shape)}, std {tuple(std.shape)}, z_prev {tuple(z_prev.shape)} do not match "
            f"the actions' leading dims {tuple(student_actions.shape[:-1])}"
        )
    action = (student_actions.float() - teacher_actions.float()).square().sum(dim=-1).mean()
    kl = latent_prior_kl(mu.float(), std.float(), z_prev.float(), rho).mean()
    return DaggerLoss(action + lambda_kl * kl, action, kl)


def beta(schedule: Sequence[float], round_index: int) -> float:
    """Probability that the expert acts in a round: the round's entry of `schedule` (`DaggerConfig.beta`, the paper's
    1 in round 0, when there is no student yet, then 0)."""
    if not 0 <= round_index < len(schedule):
        raise ValueError(f"round must be in 0..{len(schedule) - 1} (one beta per round), got {round_index}")
    return float(schedule[round_index])


def expert_acts(
    p_expert: float, num_envs: int, generator: torch.Generator | None = None, device: str | torch.device = "cpu"
) -> torch.Tensor:
    """Per env, whether the expert (True) or the student acts this round, expert with probability `p_expert`."""
    if not 0.0 <= p_expert <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {p_expert}")
    if p_expert in (0.0, 1.0):
        return torch.full((num_envs,), p_expert == 1.0, dtype=torch.bool, device=device)
    return torch.rand(num_envs, generator=generator, device=device) < p_expert


def _rows(obs: Any, idx: torch.Tensor) -> Any:
    if isinstance(obs, Mapping) and not hasattr(obs, "batch_size"):
        return {k: v[idx] for k, v in obs.items()}
    return obs[idx]  # a tensor or a TensorDict


def route_teacher_actions(
    skill_id: torch.Tensor, obs: Any, experts: Mapping[int, Callable[[Any], torch.Tensor]]
) -> torch.Tensor:
    """Label every env with the expert of ITS OWN skill: row i of the result is `experts[skill_id[i]](obs)[i]`.

    `obs` is a tensor, a TensorDict or a dict of tensors with the envs along dim 0; each expert sees only
    its own envs' rows (one call per skill present) and runs without gradients (labels are targets).
    """
    skill_id = skill_id.reshape(-1).long()
    present = sorted(int(k) for k in torch.unique(skill_id).tolist())
    unknown = [k for k in present if k not in experts]
    if unknown:
        raise ValueError(f"skill ids {unknown} have no expert (experts for skill ids {sorted(experts)})")
    out: torch.Tensor | None = None
    with torch.no_grad():
        for k in present:
            idx = (skill_id == k).nonzero().squeeze(-1)
            labels = experts[k](_rows(obs, idx))
            if labels.shape[0] != idx.numel():
                raise ValueError(f"expert of skill {k} returned {labels.shape[0]} rows for {idx.numel()} envs")
            if out is None:
                out = labels.new_empty((skill_id.numel(), *labels.shape[1:]))
            out[idx] = labels
    if out is None:
        raise ValueError("no envs to label (empty skill_id)")
    return out
