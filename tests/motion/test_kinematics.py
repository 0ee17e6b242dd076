"""The one forward-kinematics loop and the geometry helpers built on it, against MuJoCo's own per-frame state."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from uniexo.model.myoleg import TRACKED_BODIES, body_indices, joint_qpos_indices, myoleg_model
from uniexo.motion.kinematics import (
    complete_motion,
    fk_trajectory,
    geom_frames,
    lowest_geom_points,
    lowest_geom_z,
    myoleg_qpos,
    rot6d,
)


def random_qpos(model, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    qpos = np.tile(model.qpos0, (n, 1))
    qpos[:, 0:3] += rng.normal(scale=0.3, size=(n, 3))
    quat = rng.normal(size=(n, 4))
    qpos[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    qpos[:, 7:] += 0.2 * rng.normal(size=(n, model.nq - 7))
    return qpos


def test_fk_trajectory_matches_mj_kinematics_frame_by_frame():
    m = myoleg_model()
    d = mujoco.MjData(m)
    qpos = random_qpos(m, 6)
    xpos, xmat = fk_trajectory(m, qpos)
    sub_pos, sub_mat = fk_trajectory(m, qpos, body_indices(m))
    assert xpos.shape == (6, m.nbody, 3) and xmat.shape == (6, m.nbody, 3, 3)
    for t in range(6):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_array_equal(xpos[t], d.xpos)
        np.testing.assert_array_equal(xmat[t].reshape(-1, 9), d.xmat)
        np.testing.assert_array_equal(sub_pos[t], d.xpos[body_indices(m)])
        np.testing.assert_array_equal(sub_mat[t].reshape(-1, 9), d.xmat[body_indices(m)])


def test_fk_trajectory_rejects_a_qpos_of_another_model():
    m = myoleg_model()
    with pytest.raises(ValueError, match=f"qpos must be \\(T, {m.nq}\\)"):
        fk_trajectory(m, np.zeros((3, m.nq - 1)))


def test_myoleg_qpos_places_root_and_joints():
    m = myoleg_model()
    q = np.arange(28, dtype=float)[None] / 100
    qpos = myoleg_qpos(np.array([[1.0, 2.0, 3.0]]), np.array([[0.0, 1.0, 0.0, 0.0]]), q, m)
    np.testing.assert_array_equal(qpos[0, :7], [1, 2, 3, 0, 1, 0, 0])
    np.testing.assert_array_equal(qpos[0, joint_qpos_indices(m)], q[0])


def test_rot6d_is_the_first_two_columns():
    rz90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(rot6d(np.stack([np.eye(3), rz90])), [[1, 0, 0, 0, 1, 0], [0, 1, 0, -1, 0, 0]])


def test_geom_frames_and_lowest_points_match_mujoco():
    m = myoleg_model()
    d = mujoco.MjData(m)
    geoms = np.array([g for g in range(m.ngeom) if m.geom_type[g] in (2, 3, 4)])
    qpos = random_qpos(m, 4, seed=2)
    xpos, xmat = fk_trajectory(m, qpos, m.geom_bodyid[geoms])
    gpos, gmat = geom_frames(m, geoms, xpos, xmat)
    low = lowest_geom_points(m, geoms, gpos, gmat)
    for t in range(4):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(gpos[t], d.geom_xpos[geoms], atol=1e-12)
        np.testing.assert_allclose(gmat[t].reshape(-1, 9), d.geom_xmat[geoms], atol=1e-12)
        np.testing.assert_allclose(low[t, :, 2], [lowest_geom_z(m, d, [g]) for g in geoms], atol=1e-12)


def test_complete_motion_carries_the_tracked_body_orientations():
    m = myoleg_model()
    d = mujoco.MjData(m)
    qpos = random_qpos(m, 5, seed=3)
    qa = joint_qpos_indices(m)
    clip = complete_motion("c", np.full(5, "walk", dtype=object), qpos[:, :3], qpos[:, 3:7], qpos[:, qa])
    assert clip.body_rot6d.shape == (5, len(TRACKED_BODIES), 6)
    for t in range(5):
        d.qpos[:] = qpos[t]
        mujoco.mj_kinematics(m, d)
        mat = d.xmat[body_indices(m)].reshape(-1, 3, 3)
        np.testing.assert_allclose(clip.body_rot6d[t], np.concatenate([mat[:, :, 0], mat[:, :, 1]], axis=1), atol=1e-12)
        np.testing.assert_allclose(clip.body_pos[t], d.xpos[body_indices(m)], atol=1e-12)
