"""The data stage's clip tables and manifest: read back as they were written, and a mismatch is one line."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from uniexo.errors import InputError
from uniexo.motion.clip import SourceClip
from uniexo.motion.source_store import angles_table, positions_table, read_source_clips


def clips() -> list[SourceClip]:
    rng = np.random.default_rng(0)
    positions = SourceClip("walk_01", "walk", 30.0, "smpl_npz", "clips/walk_01.npz", joints=rng.normal(size=(5, 24, 3)))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (4, 1))
    angles = SourceClip(
        "run_01",
        "run",
        50.0,
        "myoskeleton",
        "clips/run_01.npz",
        joint_angles={"hip_flexion_r": rng.normal(size=4)},
        root_pos=rng.normal(size=(4, 3)),
        root_quat=quat,
    )
    return [positions, angles]


def manifest_of(cs: list[SourceClip]) -> pd.DataFrame:
    rows = [dict(clip_id=c.clip_id, skill=c.skill, source=c.source, path=c.path, fps=c.fps, split="train") for c in cs]
    return pd.DataFrame(rows)


@pytest.fixture
def store(tmp_path):
    """The data stage's folder: both tables (always both, one may be empty) and the manifest path."""
    cs = clips()
    pq.write_table(positions_table(cs), tmp_path / "positions.parquet")
    pq.write_table(angles_table(cs), tmp_path / "angles.parquet")
    return tmp_path, cs


def test_clips_read_back_as_written(store):
    folder, cs = store
    back = read_source_clips(folder, manifest_of(cs), folder / "manifest.parquet")
    assert [(c.clip_id, c.skill, c.fps, c.source) for c in back] == [(c.clip_id, c.skill, c.fps, c.source) for c in cs]
    np.testing.assert_allclose(back[0].joints, cs[0].joints, atol=1e-5)  # float32 in the table
    np.testing.assert_array_equal(back[1].joint_angles["hip_flexion_r"], cs[1].joint_angles["hip_flexion_r"])
    np.testing.assert_array_equal(back[1].root_quat, cs[1].root_quat)


@pytest.mark.parametrize(("dropped", "table"), [("walk_01", "positions.parquet"), ("run_01", "angles.parquet")])
def test_a_table_clip_missing_from_the_manifest_names_table_clip_and_manifest(store, dropped, table):
    """Was: `KeyError: 'walk_01'` and a traceback from the retarget stage."""
    folder, cs = store
    with pytest.raises(InputError) as err:
        read_source_clips(folder, manifest_of([c for c in cs if c.clip_id != dropped]), folder / "manifest.parquet")
    assert str(err.value) == (
        f"{folder / table} [clip_id]: clip {dropped!r} is not in the manifest {folder / 'manifest.parquet'} "
        "(the data stage writes both: `dvc repro data`)"
    )


def test_a_manifest_clip_in_no_table_is_named(store):
    folder, cs = store
    extra = SourceClip("turn_01", "turn", 30.0, "bvh", "clips/turn_01.bvh", joints=np.zeros((3, 24, 3)))
    with pytest.raises(InputError) as err:
        read_source_clips(folder, manifest_of([*cs, extra]), folder / "manifest.parquet")
    assert str(err.value).startswith(f"{folder / 'manifest.parquet'} [clip_id]: clip(s) ['turn_01'] listed but in ")


@pytest.mark.parametrize(
    ("edit", "field", "problem"),
    [
        (lambda m: m.drop(columns="fps"), "fps", "column missing"),
        (lambda m: m.drop(columns=["skill", "split"]), "skill", "column missing (and 1 more)"),
        (lambda m: m.assign(fps=["30", "fast"]), "fps", "frame rates must be numbers, got "),
        (lambda m: pd.concat([m, m.iloc[:1]]), "clip_id", "clip 'walk_01' is listed twice"),
    ],
)
def test_a_manifest_without_what_the_clips_need_is_one_line(store, edit, field, problem):
    folder, cs = store
    with pytest.raises(InputError) as err:
        read_source_clips(folder, edit(manifest_of(cs)), folder / "manifest.parquet")
    assert str(err.value).startswith(f"{folder / 'manifest.parquet'} [{field}]: {problem}")


def test_a_table_without_its_columns_is_one_line(store):
    folder, cs = store
    pq.write_table(positions_table(cs).drop(["j_pelvis_x"]), folder / "positions.parquet")
    with pytest.raises(InputError) as err:
        read_source_clips(folder, manifest_of(cs), folder / "manifest.parquet")
    assert str(err.value).startswith(f"{folder / 'positions.parquet'} [j_pelvis_x]: column missing")
