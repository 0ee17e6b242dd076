"""Table II/III metrics on synthetic episodes of known answer (no env)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.helpers import walking_motion
from uniexo.errors import InputError
from uniexo.eval.metrics import (
    CYCLE_POINTS,
    cycle_average,
    episode_metrics,
    exo_power_metrics,
    frame_errors,
    gait_cycles,
    peak,
    rate,
    resample_cycle,
)


def _reference(t: int = 200) -> np.ndarray:
    """Seven bodies walking forward at 1 m/s (100 Hz), pelvis at 0.95 m."""
    rng = np.random.default_rng(0)
    offsets = rng.normal(0, 0.2, (7, 3))
    offsets[0] = (0.0, 0.0, 0.95)
    x = np.arange(t)[:, None, None] * 0.01 * np.array([1.0, 0.0, 0.0])
    return x + offsets[None]


def test_a_rollout_equal_to_its_reference_tracks_everything():
    ref = _reference()
    m = episode_metrics(ref, ref, ref[:, 0, 2], terminated=False)
    assert m["track"] and m["upright"] and m["coverage"] == 1.0
    assert m["mpjpe_mm"] == 0.0 and m["world_mpjpe_mm"] == 0.0 and m["frames"] == 200


def test_a_rigid_world_offset_is_world_error_but_not_mpjpe():
    ref = _reference()
    body = ref + np.array([0.4, 0.0, 0.0])  # every body 0.4 m off: pose perfect, position drifted
    m = episode_metrics(body, ref, body[:, 0, 2], terminated=False)
    assert m["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["world_mpjpe_mm"] == pytest.approx(400.0)
    assert m["track"]  # below 0.5 m throughout ...
    assert m["coverage"] == 0.0  # ... but above the 0.3 m coverage threshold from the first frame


def test_drift_sets_coverage_and_track():
    ref = _reference(100)
    body = ref.copy()
    drift = np.clip(np.arange(100) - 49, 0, None) * 0.01  # 0 up to frame 49, then 1 cm per frame
    body[:, :, 1] += drift[:, None]
    m = episode_metrics(body, ref, body[:, 0, 2], terminated=False)
    assert m["coverage"] == pytest.approx(80 / 100)  # frame 80 is the first above 0.30 m (0.31 m)
    assert not m["track"] and m["max_world_error_m"] == pytest.approx(0.50)  # 0.50 is not below 0.5
    assert m["mpjpe_mm"] == pytest.approx(0.0, abs=1e-9)


def test_one_body_off_by_6cm_is_10mm_mpjpe_over_the_six_non_pelvis_bodies():
    ref = _reference(10)
    body = ref.copy()
    body[:, 3, 2] += 0.06  # one of the six aligned bodies 6 cm up: 60 mm / 6 (the pelvis row is not averaged in)
    m = episode_metrics(body, ref, body[:, 0, 2], terminated=False)
    assert m["mpjpe_mm"] == pytest.approx(10.0) and m["world_mpjpe_mm"] == pytest.approx(60.0 / 7)


def test_termination_and_low_pelvis_are_not_upright():
    ref = _reference(50)
    terminated = episode_metrics(ref[:20], ref[:20], ref[:20, 0, 2], terminated=True, clip_frames=50)
    assert not terminated["upright"] and terminated["coverage"] == pytest.approx(0.4)
    crouched = ref[:, 0, 2].copy()
    crouched[30] = 0.80  # must stay above 0.80 m
    assert not episode_metrics(ref, ref, crouched, terminated=False)["upright"]
    assert episode_metrics(ref, ref, crouched + 1e-6, terminated=False)["upright"]


def test_track_is_the_papers_world_error_rule_and_track_full_also_needs_the_clips_end():
    """Table II's Track.: the world error stays below 0.5 m, whether or not the 0.3 m deviation termination ended
    the episode (the paper's run experts: Track. 100.0, Upright 93.8); `track_full` adds that it ran to the end."""
    ref = _reference(50)
    body = ref[:20] + np.array([0.2, 0.0, 0.0])  # 0.2 m off in the world frame until the termination at frame 20
    ended = episode_metrics(body, ref[:20], body[:, 0, 2], terminated=True, clip_frames=50)
    assert ended["track"] and not ended["track_full"] and not ended["upright"]
    ran = episode_metrics(ref, ref, ref[:, 0, 2], terminated=False)
    assert ran["track"] and ran["track_full"] and ran["upright"]
    lost = ref[:20] + np.array([0.6, 0.0, 0.0])
    assert not any(episode_metrics(lost, ref[:20], lost[:, 0, 2], t, 50)["track"] for t in (True, False))


def test_a_diverged_simulation_fails_every_test():
    ref = _reference(20)
    body = ref.copy()
    body[10:] = np.nan
    m = episode_metrics(body, ref, body[:, 0, 2], terminated=False)
    assert not m["track"] and not m["track_full"] and not m["upright"] and m["coverage"] == pytest.approx(0.5)


def test_bad_shapes_name_the_problem():
    with pytest.raises(InputError, match=r"\(T, 7, 3\)"):
        episode_metrics(np.zeros((5, 6, 3)), np.zeros((5, 6, 3)), np.ones(5), False)
    with pytest.raises(InputError, match="one length"):
        episode_metrics(np.zeros((5, 7, 3)), np.zeros((5, 7, 3)), np.ones(4), False)


def test_frame_errors_agree_on_numpy_and_torch():
    rng = np.random.default_rng(1)
    offsets = rng.normal(size=(4, 7, 3))
    w_np, a_np = frame_errors(offsets)
    w_t, a_t = frame_errors(torch.as_tensor(offsets))
    np.testing.assert_allclose(w_t.numpy(), w_np, rtol=1e-12)
    np.testing.assert_allclose(a_t.numpy(), a_np, rtol=1e-12)
    np.testing.assert_allclose(w_np[0], np.linalg.norm(offsets[0], axis=-1).mean())


def test_rate():
    assert rate([True, False, True, True]) == 0.75 and np.isnan(rate([]))


# -- exoskeleton power ----------------------------------------------------------------------


def test_constant_positive_power_has_eta_plus_one():
    tau = np.full((100, 2), 10.0)
    omega = np.full((100, 2), 2.0)
    m = exo_power_metrics(tau, omega, dt=0.01)
    assert m == {"p_plus_w": 20.0, "p_minus_w": 0.0, "eta_plus": 1.0}


def test_torque_in_phase_and_against_the_motion():
    t = np.arange(1000) * 0.01
    omega = np.stack([np.sin(2 * np.pi * t), np.sin(2 * np.pi * t + np.pi)], 1)
    assist = exo_power_metrics(5 * omega, omega, 0.01)
    resist = exo_power_metrics(-5 * omega, omega, 0.01)
    assert assist["eta_plus"] == 1.0 and resist["eta_plus"] == 0.0
    assert assist["p_plus_w"] == pytest.approx(2.5, rel=1e-3)  # mean of 5 sin^2 = 2.5 W
    assert resist["p_minus_w"] == pytest.approx(2.5, rel=1e-3) and resist["p_plus_w"] == 0.0
    # a torque 90 degrees out of phase does as much positive as negative work
    quarter = exo_power_metrics(5 * np.roll(omega, 25, axis=0), omega, 0.01)
    assert quarter["eta_plus"] == pytest.approx(0.5, abs=0.01)


def test_eta_plus_sums_the_two_legs_before_the_sign():
    tau = np.array([[1.0, 1.0]])
    omega = np.array([[3.0, -1.0]])  # +3 W and -1 W in the same step: net +2 W
    assert exo_power_metrics(tau, omega, 0.01)["eta_plus"] == 1.0
    assert exo_power_metrics(tau, omega, 0.01, leg=0)["p_plus_w"] == 3.0
    assert np.isnan(exo_power_metrics(np.zeros((3, 2)), np.ones((3, 2)), 0.01)["eta_plus"])


# -- gait cycles --------------------------------------------------------------------------------


def test_cycles_of_a_1hz_walk():
    clip = walking_motion("w", "walk", seconds=4.0)
    cycles, down, stance = gait_cycles(clip.body_pos, 100.0)
    assert 2 <= len(cycles) <= 4 and all(80 <= b - a <= 120 for a, b in cycles)  # 1 Hz strides
    assert down.shape == (clip.num_frames,) and len(stance) == len(cycles)
    assert all(0.0 < s < 1.0 for s in stance)  # the helper's stiff-legged feet touch down briefly (~24 %)
    mean, std = cycle_average(clip.q, cycles)
    assert mean.shape == (CYCLE_POINTS, 28) and std.shape == (CYCLE_POINTS, 28)
    assert cycle_average(clip.q, []) == (None, None)


def test_resample_and_peak():
    x = np.arange(11.0)[:, None] ** 2
    out = resample_cycle(x, 0, 10, points=21)
    assert out.shape == (21, 1) and out[0, 0] == 0.0 and out[-1, 0] == 100.0 and out[2, 0] == 1.0
    assert peak(np.array([0.0, 3.0, 1.0])) == (3.0, 50.0)
