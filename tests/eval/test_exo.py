"""Stage 1/2 controllers on hip kinematics: torque alignment, power metrics per skill, gait-cycle profiles."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uniexo.eval.exo import HIP, controller_torque, cycle_profiles, evaluate_controllers
from uniexo.model.myoleg import JOINT_NAMES
from uniexo.policies.exo_controller import Checkpoint, ExoController, ExoControllerConfig


def constant_controller(moment: float) -> Checkpoint:
    """A controller whose network outputs `moment` whatever the window (last layer zero, bias = moment)."""
    cfg = ExoControllerConfig()
    model = ExoController(cfg)
    with torch.no_grad():
        model.mlp[-1].weight.zero_()
        model.mlp[-1].bias.fill_(moment)
    return Checkpoint(model.eval(), cfg)


def test_hip_columns_are_left_then_right_flexion():
    assert [JOINT_NAMES[i] for i in HIP] == ["hip_flexion_l", "hip_flexion_r"]


def test_torque_starts_with_the_first_full_window_and_settles_on_tau_max_times_m():
    ck = constant_controller(0.5)
    t = np.arange(300) / 100
    angle = np.stack([np.sin(t), np.cos(t)], 1)
    tau = controller_torque(ck, angle, np.gradient(angle, axis=0) * 100)
    n = ck.config.window_samples
    assert np.all(tau[: n - 1] == 0) and tau[n - 1, 0] > 0
    assert tau[-1] == pytest.approx([7.5, 7.5], rel=1e-6)  # 15 N m x clip(0.5) through a unit-gain low-pass
    assert np.all(controller_torque(ck, angle[:10], angle[:10]) == 0)  # shorter than a window: no torque
    saturated = controller_torque(constant_controller(3.0), angle, angle)
    assert saturated[-1] == pytest.approx([15.0, 15.0], rel=1e-6)  # clip(M, -1, 1)


def test_power_metrics_per_skill_and_cycle_profiles():
    q = np.zeros((400, 28))
    qd = np.zeros((400, 28))
    qd[:, HIP[0]] = qd[:, HIP[1]] = 1.0  # both hips flexing at 1 rad/s
    episodes = [{"skill": "walk", "q": q, "qd": qd}, {"skill": "run", "q": q, "qd": -qd}]
    metrics, traces = evaluate_controllers({"stage1": constant_controller(0.5)}, episodes, dt=0.01)
    walk, run = metrics["stage1"]["walk"], metrics["stage1"]["run"]
    assert walk["eta_plus"] == 1.0 and walk["p_minus_w"] == 0.0 and 0 < walk["p_plus_w"] < 7.5
    assert run["eta_plus"] == 0.0 and run["p_plus_w"] == 0.0  # the same torque against the motion
    assert walk["steps"] == 400 - 29
    tr = traces["stage1"][0]
    prof = cycle_profiles([(tr["tau"], tr["angle"], tr["vel"], [(10, 110), (110, 210), (210, 310)])], start=29)
    assert prof["cycles"] == 2 and prof["torque"].shape == (101,)  # the cycle before the first window is left out
    np.testing.assert_allclose(prof["power"], prof["torque"] * 1.0)
    assert cycle_profiles([(tr["tau"], tr["angle"], tr["vel"], [(0, 50)])], start=29) is None


def velocity_controller(gain: float) -> Checkpoint:
    """A linear controller, M = gain * (this leg's newest hip velocity): its command tau_exo is in phase with omega."""
    cfg = ExoControllerConfig(hidden_dims=())
    model = ExoController(cfg)
    with torch.no_grad():
        model.mlp[-1].weight.zero_()
        model.mlp[-1].bias.zero_()
        model.mlp[-1].weight[0, 2 * cfg.window_samples - 1] = gain  # vel_this, newest sample
    return Checkpoint(model.eval(), cfg)


def test_table_iii_integrates_the_delivered_torque_after_the_6_hz_low_pass():
    """omega = 5 sin(2 pi 3 t) on both legs (antiphase), M = 0.1 omega: the command tau_exo = 7.5 sin(...) only ever
    assists (P- = 0, eta+ = 1). The delivered torque lags it by the Butterworth's phase phi at 3 Hz (gain g), so
    P = a (cos phi - cos(2 w t - phi)) with a = 7.5 * 5 * g / 2, and per period the negative lobe has area
    N = 2 (sin phi - phi cos phi): P+ = a (cos phi + N / 2 pi), P- = a N / 2 pi, eta+ = (2 pi cos phi + N) /
    (2 pi cos phi + 2 N). Those are the numbers Table III must print."""
    from scipy.signal import sosfreqz

    from uniexo.policies.exo_controller import butter_lowpass_sos

    ck = velocity_controller(0.1)
    f, rate = 3.0, ck.config.rate_hz
    t = np.arange(int(40 * rate)) / rate  # 120 periods: the filter's start-up transient weighs < 1 %
    vel = 5.0 * np.stack([np.sin(2 * np.pi * f * t), -np.sin(2 * np.pi * f * t)], 1)
    angle = -5.0 / (2 * np.pi * f) * np.stack([np.cos(2 * np.pi * f * t), -np.cos(2 * np.pi * f * t)], 1)
    q, qd = np.zeros((len(t), 28)), np.zeros((len(t), 28))
    q[:, HIP], qd[:, HIP] = angle, vel
    metrics, _ = evaluate_controllers({"stage1": ck}, [{"skill": "run", "q": q, "qd": qd}], dt=1.0 / rate)
    m = metrics["stage1"]["run"]
    _, h = sosfreqz(butter_lowpass_sos(ck.config), worN=[f], fs=rate)
    g, phi = float(np.abs(h[0])), float(-np.angle(h[0]))
    a, c, n = 7.5 * 5.0 * g / 2, np.cos(phi), 2 * (np.sin(phi) - phi * np.cos(phi))
    assert 0.6 < phi < 0.9  # ~43 degrees of lag at 3 Hz: the two readings differ by a lot
    assert m["p_plus_w"] == pytest.approx(a * (c + n / (2 * np.pi)), rel=0.01)
    assert m["p_minus_w"] == pytest.approx(a * n / (2 * np.pi), rel=0.03)  # the command's would be 0
    assert m["eta_plus"] == pytest.approx((2 * np.pi * c + n) / (2 * np.pi * c + 2 * n), abs=2e-3)  # not 1
