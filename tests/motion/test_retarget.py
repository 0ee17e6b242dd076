"""Retargeting to MyoLeg: the issue's accuracy targets on real CMU clips, FK consistency, facing,
joint-angle sources, and bad-clip handling."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.motion.test_bvh import bvh_text
from tests.motion.test_myoskeleton import write_locomujoco
from uniexo.errors import InputError
from uniexo.model.myoleg import COUPLED_KNEE_JOINTS, INDEPENDENT_JOINTS, JOINT_NAMES, knee_coupling_polynomials, myoleg_model
from uniexo.motion.kinematics import forward_kinematics, model_heading, smpl_heading
from uniexo.motion.loaders import load_source
from uniexo.motion.resample import resample_positions
from uniexo.motion.retarget import RetargetConfig, retarget_clip, retarget_files

FEET = ("talus_l", "talus_r", "toes_l", "toes_r")
STRAIGHT = ("cmu/02_01.bvh", "cmu/imusim_16_15.bvh")
TURN_JOG = ("cmu30/16_27.bvh", "cmu30/16_35.bvh")


@pytest.fixture(scope="module")
def real(shared_mocap) -> dict:
    """Whole real clips retargeted once for all tests of this module (about 2 s in total)."""
    out = {}
    for rel in STRAIGHT + TURN_JOG:
        clip = load_source(shared_mocap / rel)[0]
        out[rel] = (clip, *retarget_clip(clip, RetargetConfig()))
    return out


@pytest.mark.parametrize("rel", STRAIGHT)
def test_straight_walks_meet_residual_targets(real, rel):
    _, _, row = real[rel]
    for b in FEET:
        assert row[f"ik_residual_{b}_mm_mean"] < 5.0, (rel, b, row)
        assert row[f"ik_residual_{b}_mm_p95"] < 15.0, (rel, b, row)
    assert row["ik_residual_pelvis_mm_mean"] < 5.0
    assert abs(row["heading_change_deg"]) < 15.0


@pytest.mark.parametrize("rel", TURN_JOG)
def test_turn_and_jog_meet_residual_targets(real, rel):
    _, _, row = real[rel]
    for b in FEET:
        assert row[f"ik_residual_{b}_mm_mean"] < 20.0, (rel, b, row)


def test_turn_heading_and_skills(real):
    _, motion, row = real["cmu30/16_27.bvh"]
    assert 75.0 < row["heading_change_deg"] < 105.0  # CMU 16_27: a 90-degree left turn
    assert set(motion.skill) == {"turn"} and row["skill"] == "turn"
    assert abs(real["cmu30/16_35.bvh"][2]["heading_change_deg"]) < 20.0


@pytest.mark.parametrize("rel", STRAIGHT + TURN_JOG)
def test_positions_are_fk_of_angles_and_model_faces_source(real, rel):
    clip, motion, row = real[rel]
    np.testing.assert_allclose(motion.body_pos, forward_kinematics(motion.root_pos, motion.root_quat, motion.q), atol=1e-9)
    assert np.allclose(np.diff(motion.time), 0.01) and row["frames"] == motion.num_frames
    assert motion.num_frames == int(np.floor(clip.duration * 100 + 1e-9)) + 1
    # Coupled knee coordinates follow MyoLeg's polynomials of the knee angle.
    col = {n: i for i, n in enumerate(JOINT_NAMES)}
    for name, (driver, c) in knee_coupling_polynomials(myoleg_model()).items():
        np.testing.assert_allclose(motion.q[:, col[name]], np.polynomial.polynomial.polyval(motion.q[:, col[driver]], c), atol=1e-9)
    # The model faces where the source faces (MyoLeg faces -y at the identity root quaternion).
    src = smpl_heading(resample_positions(clip.joints, clip.fps, 100.0))
    diff = np.angle(np.exp(1j * (model_heading(motion.root_quat) - src)))
    assert np.rad2deg(np.abs(diff)).max() < 5.0
    assert row["knee_angle_error_deg_mean"] < 1.0
    # Velocities are finite differences of the positions.
    np.testing.assert_allclose(motion.root_linvel[1:-1], (motion.root_pos[2:] - motion.root_pos[:-2]) / 0.02, atol=1e-6)


def test_per_segment_scaling_beats_uniform(real):
    """The issue's measured fact: one uniform scale leaves several times the foot residual."""
    clip, _, row = real["cmu/02_01.bvh"]
    _, uniform = retarget_clip(clip, RetargetConfig(per_segment_scaling=False))
    assert uniform["ik_residual_feet_mm_mean"] > 2.0 * row["ik_residual_feet_mm_mean"]


def test_joint_angle_source_uses_angles_directly(tmp_path):
    names, qpos = write_locomujoco(tmp_path / "run.npz", T=40, fps=50.0)
    clip = load_source(tmp_path / "run.npz", skill="run")[0]
    motion, row = retarget_clip(clip, RetargetConfig())
    assert motion.num_frames == 79  # 0.78 s at 100 Hz
    col = {n: i for i, n in enumerate(JOINT_NAMES)}
    for j in INDEPENDENT_JOINTS:
        expect = resample_positions(clip.joint_angles[j], 50.0, 100.0)
        if j.startswith("knee_angle"):
            expect = np.clip(expect, 0.0, 2.0944)
        np.testing.assert_allclose(motion.q[:, col[j]], expect, atol=1e-6, err_msg=j)
    assert all(np.ptp(motion.q[:, col[n]]) > 0 for n in COUPLED_KNEE_JOINTS)  # set from the polynomials
    assert np.isnan(row["ik_residual_feet_mm_mean"]) and row["source"] == "myoskeleton"
    np.testing.assert_allclose(motion.body_pos, forward_kinematics(motion.root_pos, motion.root_quat, motion.q), atol=1e-9)


def test_bad_clips_stop_or_are_skipped(tmp_path):
    good = tmp_path / "good.bvh"
    good.write_text(bvh_text(frames=30))
    bad = tmp_path / "bad.bvh"
    bad.write_text(bvh_text(frames=30).rsplit("\n", 6)[0] + "\n")  # truncated MOTION block
    with pytest.raises(InputError) as info:
        retarget_files([good, bad], skill="walk", on_bad_clip="error", progress=False)
    assert str(bad) in str(info.value)
    motions, quality, skipped = retarget_files([good, bad], skill="walk", on_bad_clip="skip", progress=False)
    assert [m.clip_id for m in motions] == ["good"] and list(quality["clip"]) == ["good"]
    assert len(skipped) == 1 and skipped[0][0] == str(bad) and "truncated" in skipped[0][1]


def test_two_workers_match_one(tmp_path):
    paths = []
    for i in range(3):
        p = tmp_path / f"c{i}.bvh"
        p.write_text(bvh_text(frames=20 + 5 * i))
        paths.append(p)
    m1, q1, _ = retarget_files(paths, skill="walk", workers=1, progress=False)
    m2, q2, _ = retarget_files(paths, skill="walk", workers=2, progress=False)
    assert [m.clip_id for m in m2] == ["c0", "c1", "c2"]
    for a, b in zip(m1, m2):
        np.testing.assert_array_equal(a.q, b.q)
    assert q1.equals(q2)


def test_smpl_npz_source_matches_the_same_joints_from_bvh(tmp_path):
    """An SMPL joint-position npz of the same motion retargets to the same MyoLeg clip as its BVH."""
    bvh = tmp_path / "walk.bvh"
    bvh.write_text(bvh_text(frames=24))
    clip = load_source(bvh, skill="walk")[0]
    np.savez(tmp_path / "walk_smpl.npz", joints=clip.joints, mocap_framerate=clip.fps)
    (a, b), quality, skipped = retarget_files([bvh, tmp_path / "walk_smpl.npz"], skill="walk", progress=False)
    assert not skipped and list(quality["source"]) == ["bvh", "smpl_npz"]
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)
    np.testing.assert_allclose(a.body_pos, b.body_pos, atol=1e-9)
