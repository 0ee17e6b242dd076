"""Gait events and contacts from foot-joint heights, on hand-made trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from uniexo.errors import InputError
from uniexo.motion import gait_events as ge
from uniexo.motion.skeleton import SMPL_INDEX

FPS = 100.0


def stepping(n: int = 400, period: int = 100, down: int = 55, lag: int = 50, floor: float = 0.0) -> np.ndarray:
    """Feet that are down for `down` of every `period` frames (right lags left by `lag`), 10 cm up between."""
    j = np.zeros((n, 24, 3))
    j[:, :, 2] = 1.0 + floor
    for side, shift in (("left", 0), ("right", lag)):
        phase = (np.arange(n) - shift) % period
        lift = np.where(phase < down, 0.0, 0.10)
        j[:, SMPL_INDEX[f"{side}_ankle"], 2] = floor + 0.07 + lift
        j[:, SMPL_INDEX[f"{side}_foot"], 2] = floor + 0.02 + lift
        j[:, SMPL_INDEX[f"{side}_foot"], 0] = np.cumsum(lift > 0) * 0.01  # the foot moves only in the air
    return j


def test_events_and_stance_fraction_on_a_known_pattern():
    j = stepping()
    ev = ge.gait_events(j, FPS)
    # left: down on frames [0,55), [100,155), ...; the first contact is under way at frame 0
    assert list(ev["left"]["heel_strike"]) == [100, 200, 300]
    assert list(ev["left"]["toe_off"])[:2] == [55, 155]  # the first frame with the foot up
    assert list(ev["right"]["heel_strike"])[:2] == [50, 150]
    f = ge.stance_fractions(ev)
    assert np.allclose(f, 0.55)
    ds = ge.double_support(j, FPS)
    assert 0.0 < ds.mean() < 0.2 and not ge.flight(j, FPS).any()


def test_flight_when_stance_is_shorter_than_half():
    j = stepping(down=40)
    assert ge.flight(j, FPS).mean() > 0.05 and not ge.double_support(j, FPS).any()


def test_floor_offset_does_not_change_events():
    a = ge.gait_events(stepping(), FPS)
    b = ge.gait_events(stepping(floor=0.35), FPS)
    for side in ("left", "right"):
        for key in ("heel_strike", "toe_off"):
            assert np.array_equal(a[side][key], b[side][key])


def test_joint_contacts_exclude_vertical_motion_not_horizontal():
    j = stepping()
    c = ge.joint_contacts(j, FPS)
    toe = c["left_foot"]
    assert toe[10:50].all() and not toe[60:95].any()
    # a foot sliding on the ground stays in contact: sliding is measured, not hidden
    j[:60, SMPL_INDEX["left_foot"], 0] = np.linspace(0, 0.3, 60)
    assert ge.joint_contacts(j, FPS)["left_foot"][10:50].all()


def test_marker_flicker_is_merged():
    j = stepping()
    j[120, SMPL_INDEX["left_ankle"], 2] += 0.05  # one bad frame inside a stance
    j[120, SMPL_INDEX["left_foot"], 2] += 0.05
    ev = ge.gait_events(j, FPS)
    assert list(ev["left"]["heel_strike"]) == [100, 200, 300]


def test_bad_input():
    with pytest.raises(InputError):
        ge.gait_events(np.zeros((10, 23, 3)), FPS)
    with pytest.raises(InputError):
        ge.gait_events(np.zeros((10, 24, 3)), 0.0)
