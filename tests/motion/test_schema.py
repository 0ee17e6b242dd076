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


def _table_with(tmp_path, column: str, values):
    """A motion table written around `write_motion` (as another tool would), `column` replaced by `values`."""
    import pyarrow as pa

    path = tmp_path / "m.parquet"
    write_motion(path, [walking_motion("a", seconds=0.2), walking_motion("b", seconds=0.2)])
    table = pq.read_table(path)
    i = table.column_names.index(column)
    pq.write_table(table.set_column(i, column, pa.array(values)), path)
    return path


@pytest.mark.parametrize(
    "column, bad, problem",
    [
        ("q_hip_flexion_l", np.inf, "non-finite value inf"),
        ("root_pos_z", np.nan, "non-finite value nan"),
        ("time", np.nan, "non-finite value nan"),
        ("pos_pelvis_x", None, "null in row"),
        ("root_quat_w", "one", "expected numbers"),
        ("clip_id", None, "null in row"),
    ],
)
def test_reading_refuses_nonfinite_null_or_mistyped_values_naming_file_clip_and_column(tmp_path, column, bad, problem):
    """Was: NaN, inf and nulls read (and stitched into sequences.parquet, exit 0); a string gave a ValueError."""
    n = 40  # two clips of 20 frames; the bad value in clip b
    good = pq.read_table(_table_with(tmp_path, column, [0.0] * n if column != "clip_id" else ["a"] * n)).column(column)
    values = good.to_pylist()
    values[25] = bad
    if isinstance(bad, str):
        values = [str(v) for v in values]
    path = _table_with(tmp_path, column, values)
    with pytest.raises(InputError, match=problem) as err:
        read_motion(path)
    assert str(path) in str(err.value) and err.value.field == column
    if column != "clip_id" and not isinstance(bad, str):
        assert "clip b" in str(err.value)


def test_writing_refuses_nonfinite_values_naming_clip_and_column(tmp_path):
    clip = walking_motion("a", seconds=0.3)
    clip.q[4, 3] = np.inf
    with pytest.raises(InputError, match=r"clip a: non-finite value inf at frame 4") as err:
        write_motion(tmp_path / "m.parquet", [clip])
    from uniexo.motion.schema import Q_COLS

    assert err.value.field == Q_COLS[3] and not (tmp_path / "m.parquet").exists()
