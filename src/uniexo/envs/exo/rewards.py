"""The exoskeleton reward of Eq. 9, added to the human reward of Eq. 4 (paper Sec. "Stage 2").

    r_exo = 1.0 sum_j (0.3 tau_j omega_j - 0.15 tau_j^2) + 3.0 exp(-0.025 |tau_muscle|)
            + 1.0 exp(-4 a_hip) - 4.0 ||tau_t - tau_{t-1}||^2

tau_j = torque / tau_max of leg j, omega_j = clip(omega / omega_scale, -1, 1) (`ExoTaskConfig`),
tau_muscle = tau_net - tau_exo, the muscle's share of the sagittal hip moment, averaged over the legs
as mean_j |tau_muscle_j| (the legs' moments have opposite signs through most of the cycle, so a
signed mean would cancel), a_hip the mean activation of the 22 sagittal hip muscles.

Which torque: Eq. 9 defines tau_bar_j = tau_exo_j / tau_max, "the normalized command of leg j", and Eq. 8 puts
tau_exo before the 6 Hz low-pass; in the loop the joint receives the filtered command clamped by the motor
(`ExoTorqueAction.delivered`). The power product tau_bar omega is "the mechanical power the exoskeleton
delivers to the joint", so it uses the delivered torque (a command's power that the filter has not yet
passed on reaches no joint; Table III's P+/P- and Eq. 10's work are of that torque too); its regulariser
tau_bar^2 is "against saturation", which only the command has (the clip of M), so it uses the command.
Smoothness differences the torque `smoothness_torque` names (default the command: Eq. 9's tau_bar). Offload
uses the delivered torque: tau_net - tau_exo is then exactly the muscles' and passive structures' moment.
Weights are the reward terms' weights (mjlab), so each term is logged
on its own. Pure functions first (unit-tested on hand-made states), then the mjlab terms, each with its entry of
`TERMS` (`envs.reward_terms.RewardTerm`): the paper's weight and parameters, which params.yaml's
`coadapt.exo.rewards` sets by name. The terms take the exo task's values by argument name (`omega_scale`,
`hip_columns`, `smoothness_torque`: `envs.exo.env_cfg`).
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import torch

from uniexo.envs.reward_terms import RewardTerm

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

    from uniexo.envs.exo.actions import ExoTorqueAction


def scaled_velocity(omega: torch.Tensor, scale: float) -> torch.Tensor:
    """omega_bar = clip(omega / scale, -1, 1)."""
    return (omega / scale).clamp(-1.0, 1.0)


def assistance_power(
    tau: torch.Tensor,
    omega: torch.Tensor,
    gain: float = 0.3,
    regularizer: float = 0.15,
    tau_command: torch.Tensor | None = None,
) -> torch.Tensor:
    """sum_j (gain tau_j omega_j - regularizer c_j^2) over the legs (last dim), normalised torques and omega; c is
    `tau_command` (the saturating command) where given, else tau."""
    c = tau if tau_command is None else tau_command
    return (gain * tau * omega - regularizer * c * c).sum(-1)


def net_moment_offload(tau_muscle: torch.Tensor, alpha: float = 0.025) -> torch.Tensor:
    """exp(-alpha mean_j |tau_muscle_j|), tau_muscle (N m) per leg (last dim)."""
    return torch.exp(-alpha * tau_muscle.abs().mean(-1))


def muscle_saving(activation: torch.Tensor, alpha: float = 4.0) -> torch.Tensor:
    """exp(-alpha mean a) over the hip muscles (last dim)."""
    return torch.exp(-alpha * activation.mean(-1))


def smoothness(tau: torch.Tensor, tau_prev: torch.Tensor) -> torch.Tensor:
    """||tau_t - tau_{t-1}||^2 over the legs (its weight in Eq. 9 is -4.0)."""
    d = tau - tau_prev
    return (d * d).sum(-1)


def work(tau: torch.Tensor, omega: torch.Tensor, dt: float) -> torch.Tensor:
    """W_t = sum over legs of tau omega dt (J), Eq. 10's per-step work."""
    return (tau * omega).sum(-1) * dt


def positive_work_fraction(positive: float, absolute: float) -> float:
    """eta+ = sum max(W, 0) / sum |W| (Eq. 10) from the two sums; NaN when no work was done."""
    return positive / absolute if absolute > 0 else float("nan")


# mjlab terms ----------------------------------------------------------------------------------


def _exo(env: "ManagerBasedRlEnv") -> "ExoTorqueAction":
    from uniexo.envs.exo.actions import exo_action  # lazy: mjlab; the `coadapt` params section reads TERMS

    return exo_action(env)


def _activations(env: "ManagerBasedRlEnv") -> torch.Tensor:
    from uniexo.envs.state import TrackingState  # lazy: mujoco, mjlab, warp; the `coadapt` params section reads TERMS

    return TrackingState.of(env).activations()


def exo_power(env: "ManagerBasedRlEnv", omega_scale: float, gain: float, regularizer: float) -> torch.Tensor:
    """Also records the step's exo work, velocity and torque on the action term for `exo_metrics`: here, before the
    resets of the step clear the torques (the training metrics are read after the step)."""
    term = _exo(env)
    omega = term.hip.angle_velocity()[1]
    term.step_work.copy_(work(term.delivered, omega, env.step_dt))
    term.step_omega.copy_(omega)
    term.step_torque.copy_(term.delivered)
    s = 1.0 / term.cfg.tau_max
    omega_bar = scaled_velocity(omega, omega_scale)
    return assistance_power(term.delivered * s, omega_bar, gain, regularizer, tau_command=term.command * s)


def exo_offload(env: "ManagerBasedRlEnv", alpha: float) -> torch.Tensor:
    term = _exo(env)
    term.step_tau_muscle.copy_(term.hip.human_moment())  # recorded for `exo_metrics`, as in `exo_power`
    return net_moment_offload(term.step_tau_muscle, alpha)


def exo_muscle_saving(env: "ManagerBasedRlEnv", hip_columns: tuple[int, ...], alpha: float) -> torch.Tensor:
    """`hip_columns`: the hip muscles' places among the model's muscles (`TrackingState.activations` order)."""
    act = _activations(env)
    return muscle_saving(act[:, _index(hip_columns, str(act.device))], alpha)


@lru_cache(maxsize=8)
def _index(columns: tuple[int, ...], device: str) -> torch.Tensor:
    return torch.tensor(columns, device=device)  # once: a per-step host-to-device copy would wait on the GPU


def exo_smoothness(env: "ManagerBasedRlEnv", smoothness_torque: str) -> torch.Tensor:
    term = _exo(env)
    if smoothness_torque == "command":
        now, prev = term.command, term.prev_command
    else:
        now, prev = term.delivered, term.prev_delivered
    s = 1.0 / term.cfg.tau_max
    return smoothness(now * s, prev * s)


TERMS: dict[str, RewardTerm] = {  # Eq. 9, added after the human terms in this order
    "exo_power": RewardTerm(exo_power, 1.0, {"gain": 0.3, "regularizer": 0.15}),  # paper: 0.3 tau omega - 0.15 tau^2
    "exo_offload": RewardTerm(exo_offload, 3.0, {"alpha": 0.025}),  # paper: alpha in 1 / (N m)
    "exo_muscle_saving": RewardTerm(exo_muscle_saving, 1.0, {"alpha": 4.0}),  # paper
    "exo_smoothness": RewardTerm(exo_smoothness, -4.0),  # paper: - 4.0 ||tau_t - tau_{t-1}||^2, a penalty
}


def paper_weights() -> dict[str, dict[str, float]]:
    """{"weight": w, **params} of every term, the paper's: the default of `coadapt.exo.rewards`."""
    return {name: {"weight": t.weight, **t.params} for name, t in TERMS.items()}


def exo_metrics(env: "ManagerBasedRlEnv", omega_scale: float) -> dict[str, torch.Tensor]:
    """Per-step means over envs (device scalars) of what the reward terms recorded this step: positive and
    absolute exo work (J; their sums give eta+, Eq. 10), |tau_muscle| (N m), the delivered |torque| (N m) and
    the share of hip velocities beyond `omega_scale` (clipped in omega_bar)."""
    term = _exo(env)
    w = term.step_work
    return {
        "exo/positive_work_j": w.clamp(min=0.0).mean(),
        "exo/absolute_work_j": w.abs().mean(),
        "exo/tau_muscle_nm": term.step_tau_muscle.abs().mean(),
        "exo/delivered_torque_nm": term.step_torque.abs().mean(),
        "exo/omega_clipped_fraction": (term.step_omega.abs() > omega_scale).float().mean(),
    }
