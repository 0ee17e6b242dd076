"""Each input randomization on synthetic signals, and their composition (seeded, target untouched)."""

from __future__ import annotations

import numpy as np

from uniexo.predictor import augment
from uniexo.predictor.config import RandomizationConfig


def test_time_warp_keeps_the_range_stays_near_the_clock_and_velocity_follows_the_angle(rollout):
    a, v = augment.time_warp(rollout.angle, rollout.velocity, rate_dev=0.3, freq_hz=1.0, phase=0.7)
    assert a.min() >= rollout.angle.min() - 1e-12 and a.max() <= rollout.angle.max() + 1e-12
    w, rate = augment.warp_times(len(a), 0.3, 1.0, 0.7)
    t = np.arange(len(a)) / 100.0
    assert np.all(np.diff(w) > 0) and rate.min() >= 0.7 - 1e-12 and rate.max() <= 1.3 + 1e-12
    assert np.abs(w - t).max() <= 0.3 / np.pi + 1e-9  # within a/(pi f) = 95 ms of the target's time
    assert abs(rate.max() - 1.3) < 0.01  # the rate really reaches 30 % faster ...
    np.testing.assert_allclose(np.gradient(a, 0.01, axis=0)[5:-5], v[5:-5], atol=0.05)  # ... and v = d(angle)/dt
    a0, v0 = augment.time_warp(rollout.angle, rollout.velocity, 0.0, 1.0, 0.7)
    np.testing.assert_allclose(a0, rollout.angle, atol=1e-12)


def test_scale_offset_and_shift():
    ang, vel = np.ones((4, 2)), np.full((4, 2), 2.0)
    a, v = augment.scale_offset(ang, vel, np.array([1.1, 0.9]), np.array([0.05, -0.05]))
    np.testing.assert_allclose(a, [[1.15, 0.85]] * 4)
    np.testing.assert_allclose(v, [[2.2, 1.8]] * 4)
    t = np.arange(200) / 100.0
    x = np.sin(2 * np.pi * t)
    np.testing.assert_allclose(augment.shift(x, 0.015)[10:], np.sin(2 * np.pi * (t - 0.015))[10:], atol=1e-3)
    np.testing.assert_allclose(augment.shift(np.stack([x, x], 1), -0.02)[:, 1], augment.shift(x, -0.02))


def test_bump_appears_only_in_complete_stance_phases_peaking_mid_stance():
    c = np.zeros(100, bool)
    c[:10] = True  # touches the record's start: incomplete
    c[20:60] = True  # 40 steps
    c[70:74] = True  # 4 steps: too short
    c[90:] = True  # touches the end
    runs = augment.stance_runs(c, min_steps=15, max_steps=150)
    assert runs == [(20, 60)]
    bump = augment.stance_bump(100, runs, np.array([0.35]), width=0.5)
    assert np.all(bump[~c] == 0) and np.all(bump[:20] == 0) and np.all(bump[60:] == 0)
    assert np.count_nonzero(bump) <= 20 and abs(int(np.argmax(bump)) - 39.5) <= 1
    assert abs(bump.max() - 0.35) < 0.01


def test_randomize_is_seeded_changes_inputs_only_and_leaves_each_legs_own_timing(rollout):
    cfg = RandomizationConfig()
    one = augment.randomize(rollout.angle, rollout.velocity, rollout.contact, cfg, np.random.default_rng(3))
    two = augment.randomize(rollout.angle, rollout.velocity, rollout.contact, cfg, np.random.default_rng(3))
    other = augment.randomize(rollout.angle, rollout.velocity, rollout.contact, cfg, np.random.default_rng(4))
    for (a1, v1), (a2, v2) in zip(one, two):
        np.testing.assert_array_equal(a1, a2)
        np.testing.assert_array_equal(v1, v2)
    assert not np.allclose(one[0][0], other[0][0])
    assert np.abs(one[0][0] - rollout.angle).max() > 0.01  # inputs really change
    off = RandomizationConfig(
        time_warp=0.0,
        angle_scale=0.0,
        angle_offset_std=0.0,
        other_leg_shift_std_s=0.0,
        bump_std=0.0,
        angle_noise_std=0.0,
        velocity_noise_std=0.0,
    )
    for a, v in augment.randomize(rollout.angle, rollout.velocity, rollout.contact, off, np.random.default_rng(0)):
        np.testing.assert_allclose(a, rollout.angle, atol=1e-12)
        np.testing.assert_allclose(v, rollout.velocity, atol=1e-12)
    only_shift = RandomizationConfig(**{**off.__dict__, "other_leg_shift_std_s": 0.015})
    (a_l, _), (a_r, _) = augment.randomize(
        rollout.angle, rollout.velocity, rollout.contact, only_shift, np.random.default_rng(0)
    )
    np.testing.assert_allclose(a_l[:, 0], rollout.angle[:, 0], atol=1e-12)  # leg l's own input: l unshifted
    np.testing.assert_allclose(a_r[:, 1], rollout.angle[:, 1], atol=1e-12)
    assert np.abs(a_l[:, 1] - rollout.angle[:, 1]).max() > 1e-4  # the other leg is shifted
