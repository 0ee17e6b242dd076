"""The 6 Hz zero-phase target against scipy on known sinusoids, and the per-skill peak normalisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from uniexo.errors import InputError
from uniexo.predictor.targets import lowpass_sos, lowpass_zero_phase, normalised_target, normalisers, skill_peaks


def test_lowpass_is_scipys_zero_phase_butterworth_on_a_known_sinusoid():
    t = np.arange(1000) / 100.0
    slow, fast = np.sin(2 * np.pi * 1.0 * t), np.sin(2 * np.pi * 20.0 * t)
    sos = lowpass_sos(6.0, 2)
    np.testing.assert_array_equal(sos, butter(2, 6.0, fs=100.0, output="sos"))
    out = lowpass_zero_phase(np.stack([slow + fast, slow], axis=1), sos)
    np.testing.assert_allclose(out[:, 0], sosfiltfilt(sos, slow + fast), atol=1e-12)
    mid = slice(200, 800)  # away from the ends' padding
    np.testing.assert_allclose(out[mid, 1], slow[mid], atol=2e-3)  # 1 Hz passes, without lag
    assert np.abs(out[mid, 0] - slow[mid]).max() < 0.01  # 20 Hz is gone (gain (1 + (20/6)^4)^-1 ~ 0.008)
    six = np.sin(2 * np.pi * 6.0 * t)
    assert abs(np.abs(lowpass_zero_phase(six, sos)[mid]).max() - 0.5) < 0.01  # -6 dB at the cutoff, both passes


def test_lowpass_handles_short_rollouts():
    sos = lowpass_sos(6.0, 2)
    assert lowpass_zero_phase(np.ones((5, 2)), sos).shape == (5, 2)
    np.testing.assert_allclose(lowpass_zero_phase(np.ones((5, 2)), sos), 1.0)
    assert lowpass_zero_phase(np.ones((1, 2)), sos).shape == (1, 2)
    with pytest.raises(InputError, match="target_lowpass_hz"):
        lowpass_sos(60.0, 2)


def test_peaks_per_skill_and_standing_takes_the_walking_peak():
    m = [np.array([[1.0, -3.0], [2.0, 0.5], [0.1, 0.2]]), np.array([[10.0, 0.0], [0.0, -20.0]])]
    s = [np.array(["walk", "walk", "stand"]), np.array(["run", "run"])]
    peaks = skill_peaks(m, s)
    assert peaks == {"walk": 3.0, "stand": 0.2, "run": 20.0}
    div = normalisers(peaks, "walk")
    assert div == {"walk": 3.0, "run": 20.0, "stand": 3.0}
    with pytest.raises(InputError, match="stand_normaliser"):
        normalisers(peaks, "turn")
    sos = lowpass_sos(6.0, 2)
    y = normalised_target(np.full((40, 2), 6.0), np.array(["walk"] * 20 + ["stand"] * 20), sos, div)
    np.testing.assert_allclose(y, 2.0)
    with pytest.raises(InputError, match="backward"):
        normalised_target(np.ones((3, 2)), np.array(["backward"] * 3), sos, div)
