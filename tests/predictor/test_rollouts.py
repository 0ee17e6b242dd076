"""The rollout Parquet set: partitioned by skill, read back per rollout in step order, foreign layouts refused."""

from __future__ import annotations

import numpy as np
import pytest

from tests.predictor.conftest import gait_rollout
from uniexo.errors import InputError
from uniexo.predictor.rollouts import read_rollouts, write_rollouts


def test_round_trip_through_skill_partitions(tmp_path):
    mixed = gait_rollout(1, 30, skill=["walk"] * 10 + ["stand"] * 10 + ["run"] * 10)
    mixed.source, mixed.phase = "sequence", np.linspace(0, 1, 60).reshape(30, 2)
    rs = [gait_rollout(0, 20, split="test"), mixed]
    counts = write_rollouts(tmp_path / "r", rs)
    assert counts == {"walk": 30, "stand": 10, "run": 10}
    assert sorted(p.name for p in (tmp_path / "r" / "steps").iterdir()) == ["skill=run", "skill=stand", "skill=walk"]
    back = read_rollouts(tmp_path / "r")
    assert [(r.rollout, r.split, r.source, r.steps) for r in back] == [
        (0, "test", "clip", 20),
        (1, "train", "sequence", 30),
    ]
    np.testing.assert_array_equal(back[1].skill, mixed.skill)
    np.testing.assert_allclose(back[1].angle, mixed.angle, rtol=1e-6)  # stored as float32
    np.testing.assert_allclose(back[1].phase, mixed.phase, rtol=1e-6)
    np.testing.assert_array_equal(back[1].contact, mixed.contact)
    assert back[0].contact.dtype == bool


def test_a_foreign_folder_is_refused(tmp_path):
    with pytest.raises(InputError, match="record_rollouts"):
        read_rollouts(tmp_path)
