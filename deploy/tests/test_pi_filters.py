import math

import numpy as np
import pytest
from pi_testkit import BUTTER_6HZ_100HZ_SOS

from uniexo_pi.filters import OneEuroFilter, SosFilter


def test_sos_filter_matches_scipy_sosfilt():
    signal = pytest.importorskip("scipy.signal")
    rng = np.random.default_rng(0)
    x = rng.normal(0, 1, (500, 2))
    sos = np.array(signal.butter(4, 6.0, fs=100.0, output="sos"))
    f = SosFilter(sos, 2)
    y = np.stack([f.step(xi) for xi in x])
    np.testing.assert_allclose(y, signal.sosfilt(sos, x, axis=0), atol=1e-12)
    f.reset(np.array([True, False]))
    assert np.all(f.zi[:, :, 0] == 0) and np.any(f.zi[:, :, 1] != 0)


def test_sos_filter_dc_gain_one():
    f = SosFilter(np.array(BUTTER_6HZ_100HZ_SOS), 1)
    for _ in range(300):
        y = f.step(np.array([2.5]))
    assert y[0] == pytest.approx(2.5, abs=1e-9)


def _one_euro_reference(xs, ts, mincutoff, beta, dcutoff):
    """Casiez et al. 2012, the published scalar pseudo-code, one channel at a time."""

    def alpha(fc, te):
        tau = 1.0 / (2 * math.pi * fc)
        return 1.0 / (1.0 + tau / te)

    out, x_prev, dx_prev, t_prev = [], None, 0.0, None
    for x, t in zip(xs, ts):
        if x_prev is None:
            x_prev, t_prev = x, t
            out.append(x)
            continue
        te = t - t_prev
        dx = (x - x_prev) / te
        edx = alpha(dcutoff, te) * dx + (1 - alpha(dcutoff, te)) * dx_prev
        fc = mincutoff + beta * abs(edx)
        x_prev = alpha(fc, te) * x + (1 - alpha(fc, te)) * x_prev
        dx_prev, t_prev = edx, t
        out.append(x_prev)
    return np.array(out)


def test_one_euro_vectorised_equals_reference():
    rng = np.random.default_rng(1)
    ts = np.cumsum(rng.uniform(0.008, 0.012, 300))  # uneven sample times
    xs = np.stack([np.sin(2 * np.pi * ts) + rng.normal(0, 0.05, 300), 3 * np.cos(5 * ts)], axis=1)
    f = OneEuroFilter(2, mincutoff=1.5, beta=0.4, dcutoff=1.0)
    y = np.stack([f(x, t) for x, t in zip(xs, ts)])
    for c in range(2):
        np.testing.assert_allclose(y[:, c], _one_euro_reference(xs[:, c], ts, 1.5, 0.4, 1.0), atol=1e-12)


def test_one_euro_beta_trades_jitter_for_lag():
    t = np.arange(400) * 0.01
    rng = np.random.default_rng(2)
    ramp = np.where(t > 2.0, (t - 2.0) * 3.0, 0.0)
    x = ramp + rng.normal(0, 0.01, t.size)

    def run(beta):
        f = OneEuroFilter(1, mincutoff=1.0, beta=beta)
        return np.array([f(np.array([xi]), ti)[0] for xi, ti in zip(x, t)])

    slow, fast = run(0.0), run(2.0)
    lag_slow, lag_fast = np.abs(slow - ramp)[-50:].mean(), np.abs(fast - ramp)[-50:].mean()
    assert lag_fast < 0.3 * lag_slow  # speed raises the cutoff
    still = slice(50, 190)
    assert np.std(slow[still]) < 0.5 * np.std(x[still])  # standing still: jitter removed
    with pytest.raises(ValueError):
        OneEuroFilter(1, mincutoff=0.0)
