import numpy as np
import pytest

from tests.helpers import walking_motion
from uniexo.errors import InputError
from uniexo.model.myoleg import TRACKED_BODIES
from uniexo.motion.kinematics import model_heading
from uniexo.motion.stitch import build_sequence, smoothstep, standing_pose, stitch_sequences


@pytest.fixture(scope="module")
def clips():
    return [
        walking_motion("w0", "walk", heading=0.3, start=(2.0, -1.0)),
        walking_motion("r0", "run", speed=3.0, heading=-1.0),
        walking_motion("b0", "backward", speed=-0.8, heading=2.0),
        walking_motion("t0", "turn", heading=1.0),
    ]


def test_smoothstep_endpoints():
    s = smoothstep(np.array([0.0, 0.5, 1.0]))
    assert s.tolist() == [0.0, 0.5, 1.0]


def test_sequence_is_continuous_and_matches_heading(clips):
    stand = standing_pose(clips)
    seq, segs, stats = build_sequence("s", [clips[0], clips[1], clips[2]], stand, 1.5, 0.5)
    assert [s.kind for s in segs] == ["clip", "stand", "clip", "stand", "clip"]
    assert seq.num_frames == sum(c.num_frames for c in clips[:3]) + 2 * 150
    assert stats["junctions"] == 4
    assert stats["max_junction_jump_m"] < 0.01  # paper: continuous to within 1 cm
    pelvis = seq.body_pos[:, TRACKED_BODIES.index("pelvis")]
    assert np.max(np.linalg.norm(np.diff(pelvis, axis=0), axis=1)) < 3.2 / 100 + 0.005  # never faster than the run clip
    for prev, clip in zip(segs[:-1], segs[1:]):
        if clip.kind == "clip":
            before = model_heading(seq.root_quat[clip.start_frame - 1 : clip.start_frame])[0]
            after = model_heading(seq.root_quat[clip.start_frame : clip.start_frame + 1])[0]
            assert abs(np.angle(np.exp(1j * (after - before)))) < np.deg2rad(1.0)
    # Standing segments are labelled and hold still in their middle.
    mid = segs[1].start_frame + 75
    assert seq.skill[mid] == "stand"
    assert np.linalg.norm(seq.root_linvel[mid]) < 1e-6


def test_stitch_is_deterministic_and_reports_worst(clips):
    a, prov_a, worst_a = stitch_sequences(clips, 3, 2, 4, 1.5, 0.5, seed=7)
    b, prov_b, worst_b = stitch_sequences(clips, 3, 2, 4, 1.5, 0.5, seed=7)
    assert [s.clip_id for s in a] == ["seq_0000", "seq_0001", "seq_0002"]
    assert all(np.array_equal(x.q, y.q) for x, y in zip(a, b))
    assert worst_a == worst_b and worst_a["max_junction_jump_m"] < 0.01
    member_skills = {p.skill for p in prov_a if p.kind == "clip"}
    assert member_skills <= {"walk", "run", "backward", "turn"}
    # consecutive clips never share a skill
    for seq_id in {p.sequence_id for p in prov_a}:
        kinds = [p.skill for p in prov_a if p.sequence_id == seq_id and p.kind == "clip"]
        assert all(x != y for x, y in zip(kinds, kinds[1:]))


def test_bad_blend_is_rejected(clips):
    with pytest.raises(InputError, match="stitch.blend_seconds"):
        build_sequence("s", clips[:2], standing_pose(clips), 1.0, 0.6)


def test_stitch_refuses_a_negative_seed_and_nonfinite_input_in_one_line(tmp_path, clips):
    """Was: `uniexo stitch --seed -1` a numpy traceback; NaN in the input went into sequences.parquet, exit 0."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from uniexo.cli import app
    from uniexo.motion.schema import write_motion

    with pytest.raises(InputError, match="seed") as err:
        stitch_sequences(clips, 1, 2, 3, 1.5, 0.5, seed=-1)
    assert err.value.field == "seed"
    src = tmp_path / "train.parquet"
    write_motion(src, clips)
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["stitch", str(src), "--out", str(out), "--seed", "-1"])
    assert result.exit_code != 0 and "[seed]" in result.output and "Traceback" not in result.output
    table = pq.read_table(src)
    values = table.column("root_pos_x").to_numpy().copy()
    values[7] = np.nan
    pq.write_table(table.set_column(table.column_names.index("root_pos_x"), "root_pos_x", pa.array(values)), src)
    result = CliRunner().invoke(app, ["stitch", str(src), "--out", str(out)])
    assert result.exit_code != 0 and "[root_pos_x]" in result.output and "clip w0" in result.output
    assert not (out / "sequences.parquet").exists()
