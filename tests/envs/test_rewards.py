import math

import torch

from uniexo.envs import rewards


def test_zero_error_gives_reward_one():
    assert torch.equal(rewards.exp_mean_sq(torch.zeros(4, 7, 3), 200.0), torch.ones(4))
    assert torch.equal(rewards.exp_mean_sq(torch.zeros(4, 28), 20.0), torch.ones(4))
    eye = torch.eye(3)[None]
    assert torch.equal(rewards.upright(eye, eye, 3.0), torch.ones(1))
    assert torch.equal(rewards.muscle_energy(torch.zeros(2, 80), 0.05), torch.ones(2))
    assert torch.equal(rewards.root_velocity(torch.zeros(2, 2), 5.0), torch.ones(2))


def test_body_error_is_squared_norm_averaged_over_bodies():
    err = torch.zeros(1, 7, 3)
    err[0, 2] = torch.tensor([0.03, 0.04, 0.0])  # |e| = 0.05 on one body of seven
    assert math.isclose(float(rewards.exp_mean_sq(err, 200.0)), math.exp(-200.0 * 0.0025 / 7), rel_tol=1e-6)


def test_joint_error_is_averaged_over_joints():
    err = torch.full((1, 28), 0.1)
    assert math.isclose(float(rewards.exp_mean_sq(err, 20.0)), math.exp(-20.0 * 0.01), rel_tol=1e-6)


def test_upright_of_a_known_tilt_under_any_heading():
    from scipy.spatial.transform import Rotation

    a = 0.2
    rot = Rotation.from_euler("z", 1.1) * Rotation.from_euler("x", a)  # heading 1.1 rad, roll a
    mat = torch.tensor(rot.as_matrix(), dtype=torch.float32)[None]
    heading = torch.tensor(Rotation.from_euler("z", 1.1).as_matrix(), dtype=torch.float32)[None]
    assert math.isclose(float(rewards.upright(mat, heading, 3.0)), math.exp(-3.0 * a * a), rel_tol=1e-5)


def test_muscle_energy_uses_l1_plus_l2():
    act = torch.zeros(1, 80)
    act[0, :4] = 0.5  # L1 = 2, L2 = 1
    assert math.isclose(float(rewards.muscle_energy(act, 0.05)), math.exp(-0.05 * 3.0), rel_tol=1e-6)


def test_root_velocity_of_a_known_error():
    assert math.isclose(
        float(rewards.root_velocity(torch.tensor([[0.3, -0.4]]), 5.0)), math.exp(-5 * 0.25), rel_tol=1e-6
    )
