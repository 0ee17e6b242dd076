import math

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from uniexo.envs import frames


def _q(rot: Rotation) -> torch.Tensor:
    x, y, z, w = rot.as_quat()
    return torch.tensor([[w, x, y, z]], dtype=torch.float64)


def test_yaw_and_heading_rotation():
    q = _q(Rotation.from_euler("ZYX", [0.7, 0.2, -0.1]))
    c, s = frames.yaw_cos_sin(q)
    assert math.isclose(math.atan2(float(s), float(c)), 0.7, abs_tol=1e-9)
    # the heading's own x axis in world maps to (1, 0, 0)
    v = torch.tensor([[[math.cos(0.7), math.sin(0.7), 0.3]]], dtype=torch.float64)
    np.testing.assert_allclose(frames.to_heading(v, c, s)[0, 0].numpy(), [1.0, 0.0, 0.3], atol=1e-12)


def test_remove_yaw_keeps_tilt_only():
    tilt = Rotation.from_euler("xy", [0.2, -0.1])
    q = _q(Rotation.from_euler("z", 1.3) * tilt)
    np.testing.assert_allclose(np.abs(frames.remove_yaw(q)[0].numpy()), np.abs(_q(tilt)[0].numpy()), atol=1e-9)
    np.testing.assert_allclose(
        frames.remove_yaw(_q(Rotation.from_euler("z", 2.0)))[0].numpy(), [1, 0, 0, 0], atol=1e-12
    )


def test_tilt_angles_of_a_pitch_about_the_heading_y_axis():
    q = _q(Rotation.from_euler("z", 0.9) * Rotation.from_euler("y", 0.25))
    tx, ty = frames.tilt_angles(q)
    assert math.isclose(float(tx), 0.25, abs_tol=1e-9) and abs(float(ty)) < 1e-9
    tx, ty = frames.tilt_angles(_q(Rotation.identity()))
    assert float(tx) == 0.0 and float(ty) == 0.0


def test_quat_to_mat_rot6d_and_inverse_rotation_match_scipy():
    rot = Rotation.from_euler("xyz", [0.3, -0.5, 1.1])
    q = _q(rot)
    mat = frames.quat_to_mat(q)[0].numpy()
    np.testing.assert_allclose(mat, rot.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(frames.rot6d(frames.quat_to_mat(q))[0].numpy(), np.r_[mat[:, 0], mat[:, 1]], atol=1e-12)
    v = torch.tensor([[0.4, -1.0, 2.0]], dtype=torch.float64)
    np.testing.assert_allclose(
        frames.quat_rotate_inverse(q, v)[0].numpy(), rot.inv().apply([0.4, -1.0, 2.0]), atol=1e-12
    )


def test_point_velocity_from_cvel():
    cvel = torch.tensor([[0.0, 0.0, 2.0, 1.0, 0.0, 0.0]])  # spin 2 rad/s about z, com moving +x
    point = torch.tensor([[0.0, 0.5, 0.0]])
    com = torch.zeros(1, 3)
    np.testing.assert_allclose(frames.point_velocity(cvel, point, com)[0].numpy(), [1.0 - 1.0, 0.0, 0.0], atol=1e-7)


def test_heading_matrix_path_matches_the_planar_formula():
    rot = Rotation.from_euler("ZYX", [-2.1, 0.3, 0.2])
    mat = torch.tensor(rot.as_matrix(), dtype=torch.float64)[None]
    c, s = frames.yaw_cos_sin_from_matrix(mat)
    c2, s2 = frames.yaw_cos_sin(_q(rot))
    assert torch.allclose(c, c2) and torch.allclose(s, s2)
    v = torch.randn(1, 4, 2, 3, dtype=torch.float64)
    h = frames.heading_matrix(c, s)
    expect = torch.tensor(Rotation.from_euler("z", -2.1).inv().apply(v.reshape(-1, 3).numpy())).reshape(v.shape)
    assert torch.allclose(frames.to_frame(v, h), expect)
    tx, ty = frames.tilt_angles_from_matrix(mat, h)
    tx2, ty2 = frames.tilt_angles(_q(rot))
    assert torch.allclose(tx, tx2) and torch.allclose(ty, ty2)
