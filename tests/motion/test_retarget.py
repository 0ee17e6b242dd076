"""Retargeting to MyoLeg: the issue's accuracy targets on real CMU clips, floor contact (no
penetration, no sliding beyond the source's) on real and synthetic clips, FK consistency, facing,
joint-angle sources, and bad-clip handling."""

from __future__ import annotations

import numpy as np
import pytest

from tests.motion.test_bvh import bvh_text
from tests.motion.test_myoskeleton import write_locomujoco
from uniexo.errors import InputError
from uniexo.model.myoleg import (
    COUPLED_KNEE_JOINTS,
    INDEPENDENT_JOINTS,
    JOINT_NAMES,
    knee_coupling_polynomials,
    myoleg_model,
)
from uniexo.motion.kinematics import forward_kinematics, model_heading, smpl_heading
from uniexo.motion.loaders import load_source
from uniexo.motion.resample import resample_positions
from uniexo.motion.retarget import RetargetConfig, retarget_clip, retarget_files
from uniexo.motion.retarget.cleanup import ground_plane, level_joints, lowpass, planted_toe_correction
from uniexo.motion.retarget.foot import foot_heading, pitch_foot, sagittal_pitch
from uniexo.motion.skeleton import SMPL_INDEX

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
    """The issue's target on each foot body: mean < 5 mm and p95 < 15 mm (CMU 02_01's talus_l p95
    was 19 mm while its toe calibration plantarflexed the early-swing frames, foot past vertical)."""
    _, _, row = real[rel]
    for b in FEET:
        assert row[f"ik_residual_{b}_mm_mean"] < 5.0, (rel, b, row)
        assert row[f"ik_residual_{b}_mm_p95"] < 15.0, (rel, b, row)
    assert row["ik_residual_feet_mm_p95"] < 15.0, (rel, row)
    assert row["ik_residual_pelvis_mm_mean"] < 5.0
    assert abs(row["heading_change_deg"]) < 15.0


@pytest.mark.parametrize("rel", STRAIGHT + TURN_JOG)
def test_real_clips_keep_feet_on_and_above_the_floor(real, rel):
    """No foot geom below the floor (was 26 mm at 02_01's toe-offs), and planted feet slide no
    more than the source's toe marker does (levelled, scaled; its path includes marker jitter)."""
    _, _, row = real[rel]
    assert row["foot_penetration_mm_max"] < 3.0, (rel, row["foot_penetration_mm_max"])
    assert row["stance_phases"] >= 4 and row["source_stance_phases"] >= 3, (rel, row)
    assert row["stance_foot_sliding_mm"] < row["source_stance_foot_sliding_mm"] + 10.0, (rel, row)


def test_tilted_mocap_floor_is_levelled(real):
    """CMU 02_01's planted toes rise ~4.5 cm over the walk (0.9 deg): levelled, every step is a
    stance (a single floor height found one per foot) and the imusim jitter is filtered out."""
    assert 0.5 < real["cmu/02_01.bvh"][2]["ground_tilt_deg"] < 1.5
    assert real["cmu/02_01.bvh"][2]["stance_phases"] >= 6
    row = real["cmu/imusim_16_15.bvh"][2]
    assert row["source_stance_foot_sliding_mm"] > 100.0  # 2-4 mm of marker jitter a frame
    assert row["stance_foot_sliding_mm"] < 60.0


@pytest.fixture(scope="module")
def synthetic() -> dict:
    """A synthetic walk and run (planted stance feet, never below the floor by construction)."""
    from uniexo.motion.synthetic import SyntheticConfig, generate_clips

    clips = generate_clips(SyntheticConfig(clips_per_skill={"walk": 1, "run": 1}), seed=0)
    return {c.skill: (c, *retarget_clip(c, RetargetConfig())) for c in clips}


@pytest.mark.parametrize("skill", ["walk", "run"])
def test_synthetic_clips_neither_sink_nor_slide(synthetic, skill):
    """Before: 25-33 mm penetration at toe-off and twice the source's sliding."""
    clip, motion, row = synthetic[skill]
    assert row["foot_penetration_mm_max"] < 3.0, row["foot_penetration_mm_max"]
    assert row["stance_phases"] == row["source_stance_phases"] >= 4
    assert row["source_stance_foot_sliding_mm"] < 6.0  # heel and toe rockers only
    assert row["stance_foot_sliding_mm"] < row["source_stance_foot_sliding_mm"] + 3.0, row
    for b in FEET:
        assert row[f"ik_residual_{b}_mm_mean"] < 5.0, (b, row)
    assert row["thigh_direction_error_deg_mean"] < 5.0 and row["shank_direction_error_deg_mean"] < 5.0


def test_level_joints_recovers_a_tilt(synthetic):
    """A synthetic walk tilted by 1.5 deg about the horizontal axis across its path is levelled back."""
    from scipy.spatial.transform import Rotation

    clip = synthetic["walk"][0]
    J = clip.joints
    toe = J[:, SMPL_INDEX["left_foot"]]
    path = toe[-1, :2] - toe[0, :2]
    axis = np.array([-path[1], path[0], 0.0]) / np.linalg.norm(path)
    tilted = Rotation.from_rotvec(axis * np.deg2rad(1.5)).apply(J.reshape(-1, 3)).reshape(J.shape)
    n, used = ground_plane(tilted, clip.fps)
    assert used > 50 and np.isclose(np.rad2deg(np.arccos(n[2])), 1.5, atol=0.2)
    level, tilt = level_joints(tilted, clip.fps, RetargetConfig())
    assert np.isclose(tilt, 1.5, atol=0.2)
    assert np.rad2deg(np.arccos(ground_plane(level, clip.fps)[0][2])) < 0.1
    with pytest.raises(InputError, match="tilted"):
        level_joints(tilted, clip.fps, RetargetConfig(max_ground_tilt_deg=1.0))
    assert ground_plane(J[:, :, :] * [0.0, 0.0, 1.0], clip.fps)[0][2] == 1.0  # no horizontal span: no tilt


def test_planted_toe_correction_inherits_the_source_motion():
    T = 60
    target = np.zeros((T, 3))
    target[:, 0] = 0.002 * np.arange(T)  # the rebuilt toe creeps 2 mm a frame
    source = np.zeros((T, 3))
    source[:, 2] = 0.03
    planted = np.zeros(T, dtype=bool)
    planted[10:30] = True
    c = planted_toe_correction(target, source, planted)
    fixed = target + c
    np.testing.assert_allclose(np.diff(fixed[10:30], axis=0), 0.0, atol=1e-12)  # still while planted
    np.testing.assert_allclose(fixed[10:30, 2], 0.03)
    np.testing.assert_allclose(c[:10], np.broadcast_to(c[10], (10, 3)))  # held before the first run
    assert np.allclose(planted_toe_correction(target, source, np.zeros(T, dtype=bool)), 0.0)


def test_foot_heading_ignores_a_near_vertical_foot():
    """Frames where the foot stands on its toe (a few mm horizontal, direction random) take the
    neighbours' heading; a well-defined turning heading passes through almost unchanged."""
    T = 100
    turn = np.deg2rad(np.linspace(0.0, 30.0, T))  # 30 deg of foot yaw over 1 s
    horizontal = np.full(T, 0.11)
    rng = np.random.default_rng(0)
    noisy = slice(45, 55)
    horizontal[noisy] = 0.004
    turn_noisy = turn.copy()
    turn_noisy[noisy] = rng.uniform(-np.pi, np.pi, 10)
    foot = np.c_[horizontal * np.cos(turn_noisy), horizontal * np.sin(turn_noisy), -np.sqrt(0.135**2 - horizontal**2)]
    h = foot_heading(foot, 100.0, 0.05)
    err = np.rad2deg(np.abs(np.angle(np.exp(1j * (h - turn)))))
    assert err[noisy].max() < 2.0, err[noisy]
    assert err.max() < 2.0
    raw = foot_heading(foot, 100.0, 0.0)
    assert np.rad2deg(np.abs(np.angle(np.exp(1j * (raw - turn)))))[noisy].max() > 30.0  # the raw heading is noise there


def test_past_vertical_foot_is_calibrated_toe_up():
    """Early swing: the toe goes behind the ankle (pitch > 90 deg). Its heading stays forward, its
    sagittal pitch reads past 90 deg, and the toe calibration still turns it toe-up (before, the
    raw heading pointed backwards and the same calibration plantarflexed those frames instead)."""
    pitch = np.deg2rad(np.r_[np.linspace(20.0, 110.0, 30), np.linspace(110.0, 20.0, 30)])
    foot = 0.135 * np.c_[np.cos(pitch), np.full(60, 0.1), -np.sin(pitch)]  # forward +x, slight toe-out
    forward = np.tile([1.0, 0.0, 0.0], (60, 1))
    h = foot_heading(foot, 100.0, 0.05, forward)
    assert np.rad2deg(np.abs(h)).max() < 20.0  # forward (6 deg of toe-out at 20 deg pitch, more near vertical)
    np.testing.assert_allclose(sagittal_pitch(foot, np.zeros(60)), pitch, atol=1e-9)
    d = pitch_foot(foot, np.zeros(60), np.deg2rad(15.0))
    np.testing.assert_allclose(sagittal_pitch(d, np.zeros(60)), pitch - np.deg2rad(15.0), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.all(
        np.abs(np.angle(np.exp(1j * foot_heading(foot, 100.0, 0.0))))[pitch > np.pi / 2] > np.pi / 2
    )  # raw: backwards


def test_lowpass_removes_jitter_and_keeps_gait():
    t = np.arange(400) / 100.0
    gait = 0.1 * np.sin(2 * np.pi * 1.0 * t)
    jitter = 0.003 * np.random.default_rng(0).standard_normal(400)
    out = lowpass((gait + jitter)[:, None], 100.0, 8.0)[:, 0]
    assert np.std(out - gait) < 0.4 * np.std(jitter)
    assert lowpass(gait[:, None], 100.0, 0.0) is not None and np.array_equal(
        lowpass(gait[:, None], 100.0, 0.0)[:, 0], gait
    )


def test_knee_error_reports_a_source_knee_beyond_myolegs_range(synthetic):
    """The knee is set from the source, so its error is non-zero only where the source bends
    past MyoLeg's 120 deg: fold the left shank back for 30 frames and the metric shows it."""
    clip = synthetic["walk"][0]
    J = clip.joints.copy()
    hip, knee, ankle = (SMPL_INDEX[f"left_{n}"] for n in ("hip", "knee", "ankle"))
    fold = slice(100, 130)
    shank = np.linalg.norm(J[fold, ankle] - J[fold, knee], axis=1, keepdims=True)
    back = J[fold, hip] - J[fold, knee]
    J[fold, ankle] = J[fold, knee] + shank * back / np.linalg.norm(back, axis=1, keepdims=True) * 0.9 + 0.02
    from dataclasses import replace

    _, row = retarget_clip(replace(clip, joints=J), RetargetConfig())
    assert row["knee_angle_error_deg_max"] > 20.0
    assert synthetic["walk"][2]["knee_angle_error_deg_max"] < 0.1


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
    np.testing.assert_allclose(
        motion.body_pos, forward_kinematics(motion.root_pos, motion.root_quat, motion.q), atol=1e-9
    )
    assert np.allclose(np.diff(motion.time), 0.01) and row["frames"] == motion.num_frames
    assert motion.num_frames == int(np.floor(clip.duration * 100 + 1e-9)) + 1
    # Coupled knee coordinates follow MyoLeg's polynomials of the knee angle.
    col = {n: i for i, n in enumerate(JOINT_NAMES)}
    for name, (driver, c) in knee_coupling_polynomials(myoleg_model()).items():
        np.testing.assert_allclose(
            motion.q[:, col[name]], np.polynomial.polynomial.polyval(motion.q[:, col[driver]], c), atol=1e-9
        )
    # The model faces where the source faces (MyoLeg faces -y at the identity root quaternion).
    src = smpl_heading(resample_positions(clip.joints, clip.fps, 100.0))
    diff = np.angle(np.exp(1j * (model_heading(motion.root_quat) - src)))
    assert np.rad2deg(np.abs(diff)).max() < 5.0
    assert row["knee_angle_error_deg_mean"] < 1.0
    # Velocities are finite differences of the positions.
    np.testing.assert_allclose(motion.root_linvel[1:-1], (motion.root_pos[2:] - motion.root_pos[:-2]) / 0.02, atol=1e-6)


def test_per_segment_scaling_beats_uniform(real):
    """The issue's measured fact: one uniform scale leaves several times the foot residual. Measured
    as it was, without the floor inequality and toe lock, whose toe-off compromise both share."""
    clip = real["cmu/02_01.bvh"][0]
    free = dict(floor_constraint=False, lock_planted_toes=False)
    _, row = retarget_clip(clip, RetargetConfig(**free))
    _, uniform = retarget_clip(clip, RetargetConfig(per_segment_scaling=False, **free))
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
    np.testing.assert_allclose(
        motion.body_pos, forward_kinematics(motion.root_pos, motion.root_quat, motion.q), atol=1e-9
    )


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


def test_lowest_geom_points_match_the_quality_metric():
    """The floor inequality's points have the heights the penetration metric reads."""
    import mujoco

    from uniexo.motion.kinematics import lowest_geom_points, lowest_geom_z
    from uniexo.motion.retarget.geometry import myoleg_geometry

    m = myoleg_model()
    d = mujoco.MjData(m)
    geoms = np.array([g for s in ("l", "r") for g in myoleg_geometry().foot_geoms[s]])
    rng = np.random.default_rng(1)
    for _ in range(10):
        d.qpos[:] = m.qpos0
        d.qpos[3:7] = rng.normal(size=4)
        d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
        d.qpos[7:] += 0.2 * rng.normal(size=m.nq - 7)
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(
            lowest_geom_points(m, geoms, d.geom_xpos[geoms], d.geom_xmat[geoms])[:, 2],
            [lowest_geom_z(m, d, [g]) for g in geoms],
            atol=1e-12,
        )
