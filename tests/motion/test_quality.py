"""Quality metrics on hand-made signals with known answers."""

from __future__ import annotations

import numpy as np

from uniexo.motion.quality import COLUMNS, heading_change_deg, sliding_mm, stance_phases


def test_stance_phases_need_minimum_length():
    h = np.array([1, 0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0], dtype=float)
    assert stance_phases(h, 0.5, min_frames=5) == [(1, 6), (10, 16)]


def test_sliding_is_mean_path_length_per_phase():
    T = 40
    z = np.ones(T)
    z[5:15] = 0.0  # planted
    z[20:30] = 0.0  # sliding 1 mm per frame
    xy = np.zeros((T, 2))
    xy[20:30, 0] = 0.001 * np.arange(10)
    mm, n = sliding_mm(xy, z, 0.5)
    assert n == 2 and np.isclose(mm, (0.0 + 9.0) / 2)


def test_heading_change_cancels_stride_oscillation():
    t = np.arange(300) / 100.0  # 3 s
    wobble = np.deg2rad(20.0) * np.sin(2 * np.pi * t / 1.0)  # +-20 deg once per gait cycle
    assert abs(heading_change_deg(np.deg2rad(-90.0) + wobble, 100.0)) < 1.0
    turn = np.deg2rad(-90.0) + np.deg2rad(90.0) * np.clip((t - 1.0) / 1.0, 0, 1)  # 90 deg left turn in the middle
    assert np.isclose(heading_change_deg(turn, 100.0), 90.0, atol=1.0)
    # Across the +-180 deg seam the yaw is unwrapped.
    assert np.isclose(
        heading_change_deg(np.angle(np.exp(1j * (np.pi - 0.5 + t / 3.0))), 100.0), np.rad2deg(2 / 3.0), atol=1.0
    )


def test_columns_cover_the_cli_contract():
    from uniexo.pipeline.retarget import QUALITY_COLUMNS  # what the stage and the CLI report

    for c in (*QUALITY_COLUMNS, "foot_penetration_mm_max", "stance_foot_sliding_mm"):
        assert c in COLUMNS


def test_sliding_averages_phases_over_both_feet():
    from uniexo.motion.quality import _sliding

    T = 30
    still = np.zeros((T, 3))
    moving = np.zeros((T, 3))
    moving[:, 0] = 0.002 * np.arange(T)  # 2 mm a frame, planted throughout
    lifted = still + [0.0, 0.0, 1.0]  # never below the threshold: no phase
    mm, n = _sliding({"l": still, "r": moving}, threshold=0.5)
    assert n == 2 and np.isclose(mm, (0.0 + 2.0 * (T - 1)) / 2)
    mm, n = _sliding({"l": lifted, "r": lifted}, threshold=0.5)
    assert n == 0 and np.isnan(mm)


def test_columns_carry_the_source_comparison():
    for c in (
        "source_stance_foot_sliding_mm",
        "source_stance_phases",
        "thigh_direction_error_deg_mean",
        "shank_direction_error_deg_mean",
    ):
        assert c in COLUMNS
