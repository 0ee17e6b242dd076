"""The retarget Parquet schema: orientations stored and read back, old tables refused with the fix."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.helpers import walking_motion
from uniexo.errors import InputError
from uniexo.motion.schema import BODY_ROT6D_COLS, read_motion, write_motion


def test_orientations_round_trip(tmp_path):
    clips = [walking_motion("a", seconds=0.5), walking_motion("b", skill="run", seconds=0.3, heading=1.0)]
    write_motion(tmp_path / "m.parquet", clips)
    back = read_motion(tmp_path / "m.parquet")
    assert [c.clip_id for c in back] == ["a", "b"]
    for a, b in zip(clips, back):
        np.testing.assert_allclose(b.body_rot6d, a.body_rot6d, atol=1e-6)  # float32 columns
        np.testing.assert_allclose(b.body_pos, a.body_pos, atol=1e-6)
    assert pq.read_schema(tmp_path / "m.parquet").metadata[b"uniexo_motion_schema"] == b"2"


def test_a_table_without_orientations_names_the_command_that_rewrites_it(tmp_path):
    path = tmp_path / "train.parquet"
    write_motion(path, [walking_motion("a", seconds=0.3)])
    old = pq.read_table(path).drop_columns(BODY_ROT6D_COLS)
    pq.write_table(old.replace_schema_metadata({b"uniexo_motion_schema": b"1"}), path)
    with pytest.raises(InputError, match="version 1.*re-run `dvc repro retarget`") as err:
        read_motion(path)
    assert str(path) in str(err.value) and err.value.field == BODY_ROT6D_COLS[0]


def test_check_rejects_missing_or_non_finite_orientations():
    clip = walking_motion("a", seconds=0.3)
    clip.body_rot6d = clip.body_rot6d[:, :, :3]
    with pytest.raises(InputError, match="expected .*7, 6") as err:
        clip.check("here")
    assert err.value.field == "body_rot6d"
    clip = walking_motion("a", seconds=0.3)
    clip.body_rot6d[2, 0, 0] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        clip.check("here")
