import numpy as np

from tests.helpers import walking_motion
from uniexo.eval.motion_report import foot_joints_of, gait_cycle_summary, plot_gait_cycles


def test_cycles_follow_the_feet(tmp_path):
    clip = walking_motion("w", "walk", seconds=4.0)
    summary = gait_cycle_summary([clip])
    assert set(summary) == {"walk"}
    # the helper swings the hips at 1 Hz: about three complete right-foot cycles in 4 s
    assert 2 <= summary["walk"]["cycles"] <= 4
    assert summary["walk"]["mean"].shape == (101, 28)
    png = plot_gait_cycles(summary, tmp_path / "f.png")
    assert png.stat().st_size > 10_000


def test_foot_joints_come_from_the_tracked_feet():
    clip = walking_motion("w", "walk", seconds=1.0)
    joints = foot_joints_of(clip)
    assert np.allclose(joints[:, 7], clip.body_pos[:, 3])  # left_ankle <- talus_l
    assert np.allclose(joints[:, 11], clip.body_pos[:, 6])  # right_foot <- toes_r
