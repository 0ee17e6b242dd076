"""The exo action term's pure parts: the clip, the in-loop 6 Hz filter against scipy's design, the window."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from uniexo.envs.exo.actions import clip_torque, hip_windows, sos_step
from uniexo.policies.exo_controller import ExoControllerConfig, build_windows, butter_lowpass_sos, commanded_torque

FS = 100.0


def _filter(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Run `sos_step` sample by sample (float64), state from zero, on x (T, ...)."""
    s = torch.tensor(sos, dtype=torch.float64)
    z = torch.zeros(*x.shape[1:], sos.shape[0], 2, dtype=torch.float64)
    out = []
    for xt in torch.tensor(x, dtype=torch.float64):
        y, z = sos_step(s, xt, z)
        out.append(y)
    return torch.stack(out).numpy()


def test_clip_bounds_the_moment_before_scaling():
    m = torch.tensor([-3.0, -1.0, -0.5, 0.0, 0.7, 1.0, 2.0])
    assert clip_torque(m, 15.0).tolist() == pytest.approx([-15, -15, -7.5, 0, 10.5, 15, 15])


@pytest.mark.parametrize("order", [2, 4])
def test_sos_step_is_scipys_sosfilt(order):
    from scipy.signal import sosfilt

    sos = butter_lowpass_sos(ExoControllerConfig(lowpass_order=order))
    x = np.random.default_rng(0).normal(size=(400, 3, 2))
    np.testing.assert_allclose(_filter(sos, x), sosfilt(sos, x, axis=0), atol=1e-12)


@pytest.mark.parametrize("freq", [1.0, 20.0])
def test_filter_gain_at_1_and_20_hz_is_the_butterworth_design(freq):
    """Steady-state gain of the in-loop filter on a sinusoid = |H(f)| of scipy's 6 Hz Butterworth design."""
    from scipy.signal import butter, sosfreqz

    sos = butter_lowpass_sos(ExoControllerConfig())
    assert np.allclose(sos, butter(2, 6.0, btype="low", fs=FS, output="sos"))  # the 2nd-order 6 Hz design
    t = np.arange(int(20 * FS)) / FS
    y = _filter(sos, np.sin(2 * np.pi * freq * t))
    tail = slice(int(10 * FS), None)  # after the transient; a whole number of periods of 1 and 20 Hz
    basis = np.stack([np.sin(2 * np.pi * freq * t[tail]), np.cos(2 * np.pi * freq * t[tail])], axis=1)
    amplitude = np.linalg.norm(np.linalg.lstsq(basis, y[tail], rcond=None)[0])
    _, h = sosfreqz(sos, worN=[freq, 6.0], fs=FS)
    assert amplitude == pytest.approx(abs(h[0]), rel=1e-6)
    assert abs(h[1]) == pytest.approx(2**-0.5, rel=1e-6)  # -3 dB at the 6 Hz cutoff
    assert (abs(h[0]) > 0.99) if freq == 1.0 else (abs(h[0]) < 0.1)  # passes gait, stops 20 Hz


def test_clip_comes_before_the_filter():
    """A saturated moment settles at tau_max (filtering first, then clipping, would settle at 2 tau_max)."""
    m = np.full((300, 2), 2.0)
    tau = _filter(butter_lowpass_sos(ExoControllerConfig()), clip_torque(torch.tensor(m), 15.0).numpy())
    assert tau[-1] == pytest.approx([15.0, 15.0], rel=1e-6)
    np.testing.assert_allclose(tau, commanded_torque(m), atol=1e-10)  # the controller's offline definition


def test_hip_windows_are_the_controllers_windows():
    rng = np.random.default_rng(1)
    cfg = ExoControllerConfig()
    n = cfg.window_samples
    angle, vel = rng.normal(size=(n + 7, 2)), rng.normal(size=(n + 7, 2))
    expected = build_windows(angle, vel, cfg)  # (8, 2, 122)
    a = torch.tensor(np.lib.stride_tricks.sliding_window_view(angle, n, axis=0)).transpose(-1, -2)  # (8, n, 2)
    v = torch.tensor(np.lib.stride_tricks.sliding_window_view(vel, n, axis=0)).transpose(-1, -2)
    got = hip_windows(a, v)
    assert got.shape == (8, 2, cfg.input_dim)
    np.testing.assert_allclose(got.numpy(), expected, atol=1e-12)
