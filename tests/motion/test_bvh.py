"""BVH parsing, FK, unit/axis conventions and every bad-input case (fixtures written in tmp_path)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uniexo.errors import InputError
from uniexo.motion.bvh import UNITS, forward_kinematics, load_bvh, parse_bvh
from uniexo.motion.skeleton import SMPL_INDEX

DATA = Path(__file__).parents[1] / "data"

# A cgspeed-like skeleton in CMU units (inches / 0.45), y-up, facing +z.
_LEG = [
    ("UpLeg", (1.5, -1.8, 0.8)),
    ("Leg", (0.0, -7.2, 0.0)),
    ("Foot", (0.0, -7.2, 0.0)),
    ("ToeBase", (0.0, -0.6, 2.3)),
]


def bvh_text(
    frames: int = 10,
    frame_time: float = 1 / 120,
    names=None,
    root_order="Zrotation Yrotation Xrotation",
    motion_rows: list[str] | None = None,
    root_pos=(0.0, 17.0, 0.0),
) -> str:
    names = names or {"Left": "Left", "Right": "Right"}
    out = ["HIERARCHY", "ROOT Hips", "{", "  OFFSET 0 0 0", f"  CHANNELS 6 Xposition Yposition Zposition {root_order}"]
    for side, sign in (("Left", 1), ("Right", -1)):
        depth = 0
        for part, off in _LEG:
            x = off[0] * sign
            out += [
                f"JOINT {names[side]}{part}",
                "{",
                f"OFFSET {x} {off[1]} {off[2]}",
                "CHANNELS 3 Zrotation Yrotation Xrotation",
            ]
            depth += 1
        out += ["End Site", "{", "OFFSET 0 0 1", "}"] + ["}"] * depth
    out += [
        "JOINT LowerBack",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 3 Zrotation Yrotation Xrotation",
        "JOINT Neck",
        "{",
        "OFFSET 0 9 0",
        "CHANNELS 3 Zrotation Yrotation Xrotation",
        "End Site",
        "{",
        "OFFSET 0 3 0",
        "}",
        "}",
        "}",
        "}",
    ]
    nch = 6 + 2 * 4 * 3 + 2 * 3
    if motion_rows is None:
        rows = []
        for t in range(frames):
            v = np.zeros(nch)
            v[:3] = root_pos
            v[2] += 0.5 * t
            ph = 2 * np.pi * t / max(frames, 1)
            v[6 + 2] = 20 * np.sin(ph)  # left hip flexion (X rotation)
            v[6 + 5] = -30 * (1 - np.cos(ph))  # left knee
            v[18 + 2] = -20 * np.sin(ph)
            rows.append(" ".join(f"{x:.4f}" for x in v))
    else:
        rows = motion_rows
    out += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"] + rows
    return "\n".join(out) + "\n"


def write(tmp_path: Path, text: str, name: str = "clip.bvh") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_fixture_file_parses_with_cmu_units_and_z_up():
    joints, fps, meta = load_bvh(DATA / "tiny_cgspeed.bvh")
    assert joints.shape == (12, 24, 3) and fps == 120.0 and meta["unit"] == "cmu"
    thigh = np.linalg.norm(joints[0, SMPL_INDEX["left_knee"]] - joints[0, SMPL_INDEX["left_hip"]])
    assert thigh == pytest.approx(7.2 * UNITS["cmu"], rel=1e-6)
    # y-up -> z-up: the pelvis is above the ankles, the left hip is at +x, the body faces -y.
    assert joints[0, 0, 2] > joints[0, SMPL_INDEX["left_ankle"], 2] + 0.7
    assert joints[0, SMPL_INDEX["left_hip"], 0] > joints[0, SMPL_INDEX["right_hip"], 0]
    toe_fwd = joints[0, SMPL_INDEX["left_foot"]] - joints[0, SMPL_INDEX["left_ankle"]]
    assert toe_fwd[1] < -0.1


def test_channel_order_is_respected(tmp_path):
    """The same pose written with XYZ instead of ZYX root channels gives the scipy-composed rotation."""
    from scipy.spatial.transform import Rotation

    angles = (30.0, -20.0, 10.0)
    rows = []
    for _ in range(2):
        v = np.zeros(36)
        v[1] = 17.0
        v[3:6] = angles
        rows.append(" ".join(map(str, v)))
    motion = parse_bvh(
        write(tmp_path, bvh_text(frames=2, root_order="Xrotation Yrotation Zrotation", motion_rows=rows))
    )
    pos, rot = forward_kinematics(motion)
    expect = Rotation.from_euler("XYZ", angles, degrees=True).as_matrix()
    np.testing.assert_allclose(rot[0, 0], expect, atol=1e-12)
    np.testing.assert_allclose(pos[0, 1], np.array([0, 17.0, 0]) + expect @ np.array([1.5, -1.8, 0.8]), atol=1e-9)


def test_absolute_root_channels_replace_offset(tmp_path):
    """MotionBuilder-style files repeat the root OFFSET in frame 0's position channels."""
    text = bvh_text(frames=3, root_pos=(6.9, 97.4, -151.9)).replace("OFFSET 0 0 0", "OFFSET 6.9 97.4 -151.9", 1)
    motion = parse_bvh(write(tmp_path, text))
    pos, _ = forward_kinematics(motion)
    np.testing.assert_allclose(pos[0, 0], [6.9, 97.4, -151.9], atol=1e-9)


def _broken(tmp_path, **kw) -> Path:
    return write(tmp_path, bvh_text(**kw), "broken.bvh")


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda tp: write(tp, bvh_text(frames=10).rsplit("\n", 4)[0] + "\n", "broken.bvh"), "MOTION"),  # truncated
        (
            lambda tp: write(
                tp, bvh_text(frames=4, motion_rows=["0 " * 36, "0 " * 35, "0 " * 36, "0 " * 36]), "broken.bvh"
            ),
            "MOTION frame 1",
        ),
        (
            lambda tp: write(
                tp, bvh_text(frames=2, motion_rows=["0 " * 36, "0 " * 10 + "nan " + "0 " * 25]), "broken.bvh"
            ),
            "MOTION",
        ),
        (lambda tp: _broken(tp, frames=1), "Frames"),
        (lambda tp: write(tp, bvh_text(frames=0, motion_rows=[]), "broken.bvh"), "Frames"),
        (lambda tp: _broken(tp, frames=3, frame_time=0.0), "Frame Time"),
        (lambda tp: _broken(tp, frames=3, frame_time=1.0e-5), "Frame Time"),  # 100 kHz
        (lambda tp: _broken(tp, frames=3, frame_time=3600.0), "Frame Time"),  # resampled: 360,000 frames per frame
        (lambda tp: _broken(tp, names={"Left": "Port", "Right": "Starboard"}), "HIERARCHY"),  # unknown layout
        (lambda tp: write(tp, bvh_text().split("MOTION")[0], "broken.bvh"), "MOTION"),  # no MOTION section
        (lambda tp: write(tp, bvh_text().replace("}\n", "", 1), "broken.bvh"), "HIERARCHY"),  # unbalanced braces
        (
            lambda tp: write(
                tp,
                bvh_text().replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Yrotation", 1),
                "broken.bvh",
            ),
            "CHANNELS",
        ),
        (  # was a scipy ValueError naming no file, which `on_bad_clip: skip` did not skip
            lambda tp: write(
                tp,
                bvh_text().replace(
                    "CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Zrotation Xrotation", 1
                ),
                "broken.bvh",
            ),
            "CHANNELS",
        ),
    ],
    ids=[
        "truncated",
        "channel-count",
        "nan",
        "one-frame",
        "zero-frames",
        "frame-time-0",
        "frame-time-10us",
        "frame-time-1h",
        "unknown-layout",
        "no-motion",
        "unbalanced",
        "bad-channels",
        "repeated-axes",
    ],
)
def test_bad_input_names_file_and_field(tmp_path, make, field):
    path = make(tmp_path)
    with pytest.raises(InputError) as info:
        load_bvh(path)
    assert str(path) in str(info.value)
    assert info.value.field == field


def test_real_cmu_conventions(shared_mocap):
    for rel, unit, fps in [
        ("cmu/02_01.bvh", "cmu", 120.0),
        ("cmu/imusim_16_15.bvh", "cm", 120.0),
        ("cmu30/16_27.bvh", "cmu", 30.0),
    ]:
        joints, got_fps, meta = load_bvh(shared_mocap / rel)
        assert meta["unit"] == unit and got_fps == fps, rel
        leg = [
            np.linalg.norm(joints[:, SMPL_INDEX[f"{s}_knee"]] - joints[:, SMPL_INDEX[f"{s}_hip"]], axis=1).mean()
            + np.linalg.norm(joints[:, SMPL_INDEX[f"{s}_ankle"]] - joints[:, SMPL_INDEX[f"{s}_knee"]], axis=1).mean()
            for s in ("left", "right")
        ]
        assert 0.75 < np.mean(leg) < 0.9, rel
        # Standing height: the pelvis about a leg length above the lowest toe.
        assert 0.8 < joints[:, 0, 2].mean() - joints[:, SMPL_INDEX["left_foot"], 2].min() < 1.1, rel


def test_a_clip_with_repeated_rotation_axes_is_skipped_when_asked(tmp_path):
    from uniexo.motion.sources import collect_real_clips

    write(tmp_path, bvh_text(), "good.bvh")
    text = bvh_text().replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Zrotation Xrotation", 1)
    write(tmp_path, text, "repeated.bvh")
    (tmp_path / "MANIFEST.tsv").write_text("file\tskill\ngood.bvh\twalk\nrepeated.bvh\twalk\n")
    clips, skipped = collect_real_clips(tmp_path, "MANIFEST.tsv", "skip")
    assert len(clips) == 1 and [s["path"] for s in skipped] == [str(tmp_path / "repeated.bvh")]
    assert "an axis repeated" in skipped[0]["reason"]
