"""The learnability diagnosis's pure helpers (`uniexo.eval.physics_checks`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uniexo.eval import physics_checks as pc


def test_muscle_moment_range_sums_each_muscles_smaller_and_larger_contribution():
    # two muscles on two dofs; forces negative (pull): passive -1 / -0, active -10 / -4
    moment = np.array([[0.05, -0.02], [-0.03, 0.0]])
    lo, hi = pc.muscle_moment_range(moment, np.array([-1.0, 0.0]), np.array([-10.0, -4.0]))
    # dof 0: muscle 0 gives -0.5 .. -0.05, muscle 1 gives 0 .. 0.12: together -0.5 .. 0.07
    assert lo[0] == pytest.approx(-0.5) and hi[0] == pytest.approx(0.07)
    # dof 1: muscle 0 gives 0.02 .. 0.2, muscle 1 nothing
    assert lo[1] == pytest.approx(0.02) and hi[1] == pytest.approx(0.2)


def test_capacity_ratio_uses_the_needed_direction_and_flags_impossible_ones():
    r = pc.capacity_ratio(
        np.array([5.0, -30.0, 2.0, 0.0, -1.0]), np.array([-10, -20, -5, -5, 0.5]), np.array([10, 20, -1, 5, 5])
    )
    assert r[0] == pytest.approx(0.5)
    assert r[1] == pytest.approx(1.5)
    assert math.isinf(r[2])  # needs +2 but no muscle pushes that way
    assert r[3] == 0.0
    assert math.isinf(r[4])  # needs -1, the muscles' least is +0.5


def test_coupling_projection_is_the_derivative_of_each_coupled_coordinate():
    # q3 = 1 + 2 q + 3 q^2 follows driver dof 1: dq3/dq = 2 + 6 q
    p = pc.coupling_projection(5, 1, [(3, np.array([1.0, 2.0, 3.0, 0.0, 0.0]))], q_driver=0.5)
    np.testing.assert_allclose(p, [0, 1, 0, 5.0, 0])
    # the moment about the driver of a force on both dofs is their virtual work per unit of driver motion
    assert p @ np.array([0, 2.0, 0, 1.0, 0]) == pytest.approx(7.0)


def test_pd_torque_scales_with_inertia_and_is_stable_below_the_explicit_limit():
    tau = pc.pd_torque(np.array([0.1, 0.1]), np.array([0.0, 1.0]), np.array([1.0, 2.0]), omega=10.0, zeta=1.0)
    np.testing.assert_allclose(tau, [10.0, 2.0 * (10.0 + 20.0)])
    # a unit mass under the law with an explicit Euler step converges
    q, qd, h = 1.0, 0.0, 1.0 / 300
    for _ in range(3000):
        qdd = pc.pd_torque(np.array(-q), np.array(-qd), np.array(1.0), omega=150.0)
        qd += h * float(qdd)
        q += h * qd
    assert abs(q) < 1e-6


def test_body_deviation_is_pelvis_referenced_and_averages_all_bodies():
    ref = np.zeros((3, 3))
    body = np.array([[1.0, 0, 0], [1.0, 0, 0], [1.0, 0.3, 0]])  # pelvis shifted 1 m: only body 2 deviates
    assert pc.body_deviation(body, ref) == pytest.approx(0.1)
    batch = pc.body_deviation(np.stack([body, ref]), np.stack([ref, ref]))
    np.testing.assert_allclose(batch, [0.1, 0.0])


def test_first_episodes_reads_the_first_done_of_each_env():
    done = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0]], dtype=bool)
    term = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0]], dtype=bool)
    ep = pc.first_episodes(done, term)
    np.testing.assert_array_equal(ep["steps"], [2, 3, 4])
    np.testing.assert_array_equal(ep["ended"], [True, True, False])
    np.testing.assert_array_equal(ep["terminated"], [True, False, False])  # env 1 timed out
    mask = pc.first_episode_mask(done)
    np.testing.assert_array_equal(mask[:, 0], [True, True, False, False])
    np.testing.assert_array_equal(mask[:, 2], [True] * 4)


def test_stats_drops_nonfinite_values():
    s = pc.stats([1.0, 2.0, 3.0, float("nan"), float("inf")], (50,))
    assert s["n"] == 3 and s["nonfinite"] == 2
    assert s["mean"] == pytest.approx(2.0) and s["p50"] == pytest.approx(2.0) and s["max"] == 3.0
    assert math.isnan(pc.stats([float("nan")])["mean"])


def test_fit_contact_forces_supplies_a_reachable_wrench_and_leaves_the_rest():
    # a point straight below the root: a world force f there gives the root (f, r x f) with r = (0, 0, -1)
    r = np.array([0.0, 0.0, -1.0])
    jac = np.zeros((1, 6, 3))
    jac[0, 0:3] = np.eye(3)
    jac[0, 3:6] = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])  # r x
    weight = np.array([0, 0, 700.0, 0, 0, 0])
    forces, rest = pc.fit_contact_forces(jac, weight, mu=1.0)
    np.testing.assert_allclose(forces[0], [0, 0, 700.0], atol=1e-6)
    np.testing.assert_allclose(rest, 0.0, atol=1e-6)
    # a downward pull cannot come from the floor: all of it is left over
    forces, rest = pc.fit_contact_forces(jac, -weight, mu=1.0)
    np.testing.assert_allclose(forces, 0.0, atol=1e-9)
    np.testing.assert_allclose(rest, -weight)
    # no contact point: everything is residual
    forces, rest = pc.fit_contact_forces(np.zeros((0, 6, 3)), weight, mu=1.0)
    assert forces.shape == (0, 3)
    np.testing.assert_allclose(rest, weight)


def test_friction_pyramid_edges_lie_on_the_cone():
    dirs = pc.friction_pyramid(0.5, edges=4)
    np.testing.assert_allclose(np.linalg.norm(dirs[:, :2], axis=1), 0.5 * dirs[:, 2])


def test_fit_contact_forces_ridge_spreads_the_load_and_prefers_cheap_points():
    # two points 0.1 m either side of the root, 1 m below it: the weight alone fixes only their sum
    jac = np.zeros((2, 6, 3))
    for p, x in enumerate((-0.1, 0.1)):
        r = np.array([x, 0.0, -1.0])
        jac[p, 0:3] = np.eye(3)
        jac[p, 3:6] = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    weight = np.array([0, 0, 700.0, 0, 0, 0])
    forces, rest = pc.fit_contact_forces(jac, weight, mu=1.0, ridge=0.1)
    np.testing.assert_allclose(forces[:, 2], [350.0, 350.0], rtol=1e-2)  # the ridge shrinks by ~0.1 %
    assert np.abs(rest).max() < 1.0
    forces, _ = pc.fit_contact_forces(jac, weight, mu=1.0, ridge=np.array([0.1, 10.0]))
    assert forces[0, 2] > forces[1, 2]  # the cheaper point carries more
