"""Window assembly: layout and ordering from the controller's build_windows, edge padding at rollout start."""

from __future__ import annotations

import numpy as np

from tests.predictor.conftest import gait_rollout
from uniexo.policies.exo_controller import ExoControllerConfig
from uniexo.predictor.config import RandomizationConfig
from uniexo.predictor.dataset import padded_windows, rollout_windows, window_set

CFG = ExoControllerConfig()
N = CFG.window_samples


def test_every_step_gets_a_window_and_the_start_repeats_the_first_sample():
    angle = np.stack([np.arange(40.0), 100 + np.arange(40.0)], axis=1)
    vel = -angle
    w = padded_windows(angle, vel, CFG)
    assert w.shape == (40, 2, 122)
    first = w[0, 0]  # step 0, leg l: everything is the first sample
    np.testing.assert_array_equal(first[:N], 0.0)
    np.testing.assert_array_equal(first[2 * N : 3 * N], 100.0)
    step5 = w[5, 0, :N]  # oldest first, newest (step 5) last; N - 6 padded copies before step 0
    np.testing.assert_array_equal(step5, [0.0] * (N - 6) + [0, 1, 2, 3, 4, 5])
    np.testing.assert_array_equal(w[5, 1, :N], 100 + step5)  # leg r first in its own row
    np.testing.assert_array_equal(w[5, 1, 2 * N : 3 * N], step5)  # ... and l second
    later = w[N + 3, 0]
    np.testing.assert_array_equal(later[:N], np.arange(4, N + 4))
    np.testing.assert_array_equal(later[N : 2 * N], -np.arange(4, N + 4))
    np.testing.assert_allclose(later[-2:], [np.arange(4, N + 4).mean(), np.arange(104, N + 104).mean()])


def test_window_set_rows_follow_rollout_step_leg_and_carry_their_targets():
    rs = [gait_rollout(0, 50), gait_rollout(1, 35, skill="run")]
    ts = [r.moment / 30.0 for r in rs]
    ws = window_set(rs, ts, CFG)
    assert ws.x.shape == (170, 122) and ws.x.dtype == np.float32 and len(ws) == 170
    np.testing.assert_array_equal(ws.leg[:4], [0, 1, 0, 1])
    assert ws.rollout[99] == 0 and ws.rollout[100] == 1 and ws.skill[100] == "run"
    np.testing.assert_allclose(ws.y[2 * 7 + 1], ts[0][7, 1], rtol=1e-6)
    np.testing.assert_allclose(ws.x[2 * 7 + 1], padded_windows(rs[0].angle, rs[0].velocity, CFG)[7, 1], rtol=1e-6)


def test_randomized_windows_are_drawn_per_leg_and_seeded():
    r = gait_rollout(0, 80)
    a = rollout_windows(r, CFG, RandomizationConfig(), np.random.default_rng(1))
    b = rollout_windows(r, CFG, RandomizationConfig(), np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (80, 2, 122) and not np.allclose(a, rollout_windows(r, CFG))
