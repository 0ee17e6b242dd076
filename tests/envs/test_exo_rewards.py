"""Eq. 9's four exo reward terms and the positive-work fraction (Eq. 10) on hand-made states."""

from __future__ import annotations

import math

import pytest
import torch

from uniexo.envs.exo import rewards as rw
from uniexo.envs.exo.config import ExoTaskConfig
from uniexo.policies.exo_controller import ExoControllerConfig


def test_assistance_power_by_hand_and_its_optimum_follows_the_velocity():
    tau = torch.tensor([[0.5, -0.2]])
    omega = torch.tensor([[1.0, -0.5]])
    # 0.3 (0.5 * 1 + (-0.2)(-0.5)) - 0.15 (0.25 + 0.04)
    assert rw.assistance_power(tau, omega).item() == pytest.approx(0.3 * 0.6 - 0.15 * 0.29)
    # per leg 0.3 t w - 0.15 t^2 peaks at t = w: torque in the direction of motion is rewarded, against it penalised
    grid = torch.linspace(-1, 1, 2001)[:, None].expand(-1, 2)
    w = torch.tensor([0.4, -0.7])
    best = grid[rw.assistance_power(grid * torch.tensor([1.0, 0.0]), w).argmax(), 0]
    assert best.item() == pytest.approx(0.4, abs=1e-3)
    assert rw.assistance_power(torch.tensor([0.3, 0.0]), torch.tensor([-0.5, 0.0])) < 0


def test_scaled_velocity_clips_to_one():
    omega = torch.tensor([-20.0, -4.0, 0.0, 2.0, 8.0, 9.0])
    assert rw.scaled_velocity(omega, 8.0).tolist() == pytest.approx([-1, -0.5, 0, 0.25, 1, 1])


def test_offload_averages_the_legs_magnitudes():
    tau_muscle = torch.tensor([[40.0, -20.0], [0.0, 0.0]])  # legs of opposite signs do not cancel
    assert rw.net_moment_offload(tau_muscle).tolist() == pytest.approx([math.exp(-0.025 * 30), 1.0])


def test_muscle_saving_is_exp_of_the_mean_activation():
    act = torch.full((3, 22), 0.25)
    act[1] = 0.0
    act[2, :11] = 1.0
    act[2, 11:] = 0.0
    assert rw.muscle_saving(act).tolist() == pytest.approx([math.exp(-1.0), 1.0, math.exp(-2.0)])


def test_smoothness_is_the_squared_step_change():
    now, prev = torch.tensor([[0.1, 0.2], [0.3, 0.3]]), torch.tensor([[0.0, 0.0], [0.3, 0.3]])
    assert rw.smoothness(now, prev).tolist() == pytest.approx([0.05, 0.0])


def test_work_and_positive_work_fraction():
    tau = torch.tensor([[10.0, -5.0], [-10.0, 0.0]])
    omega = torch.tensor([[2.0, 1.0], [1.0, 3.0]])
    w = rw.work(tau, omega, 0.01)  # legs summed per step: (20 - 5) * 0.01, -10 * 0.01
    assert w.tolist() == pytest.approx([0.15, -0.1])
    assert rw.positive_work_fraction(w.clamp(min=0).sum().item(), w.abs().sum().item()) == pytest.approx(0.6)
    assert math.isnan(rw.positive_work_fraction(0.0, 0.0))


def test_the_four_terms_of_eq9_and_the_22_hip_muscles():
    """The weights themselves are params.yaml's (tests/test_defaults.py ties the registry's paper values to it)."""
    cfg = ExoTaskConfig()
    assert list(rw.TERMS) == ["exo_power", "exo_offload", "exo_muscle_saving", "exo_smoothness"]
    assert list(cfg.rewards) == list(rw.TERMS) and rw.TERMS["exo_smoothness"].weight < 0  # a penalty
    assert ExoControllerConfig().tau_max == 15.0  # paper: 15 N m, the controller's limit the exo task takes
    assert len(cfg.hip_muscles) == 22 and {m[-2:] for m in cfg.hip_muscles} == {"_l", "_r"}


def test_hip_muscles_are_checked_against_the_model():
    from uniexo.errors import InputError
    from uniexo.model.assembly import ModelConfig, build_model
    from uniexo.model.myoleg import muscle_names

    names = muscle_names(build_model(ModelConfig()))
    ExoTaskConfig().check_muscles(names)
    with pytest.raises(InputError, match="hip_muscles.*not muscles of the model.*psoasx_l"):
        ExoTaskConfig(hip_muscles=("psoasx_l",) + ExoTaskConfig().hip_muscles[1:]).check_muscles(names)
    with pytest.raises(InputError, match="hip_muscles.*22 distinct"):
        ExoTaskConfig(hip_muscles=ExoTaskConfig().hip_muscles[:21]).validate()
