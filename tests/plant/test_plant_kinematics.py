"""Kinematics against hand-checked poses, DH vs modified DH vs POE, and finite differences."""

import casadi as ca
import numpy as np
import pytest

from plant.catalog import load_robot, robot_names
from plant.kinematics import (
    dh_to_poe,
    fk_function,
    jacobian_function,
    poe_fk_function,
    position_function,
)

RNG = np.random.default_rng(20261213)


def fk(robot, q):
    return np.array(fk_function(robot.n)(q, robot.kinematic_parameters()))


def test_planar2_hand_checked():
    r = load_robot("planar2")
    np.testing.assert_allclose(fk(r, [0, 0])[:3, 3], [1.8, 0, 0], atol=1e-15)
    np.testing.assert_allclose(fk(r, [np.pi / 2, 0])[:3, 3], [0, 1.8, 0], atol=1e-15)
    np.testing.assert_allclose(fk(r, [0, np.pi / 2])[:3, 3], [1.0, 0.8, 0], atol=1e-15)


def test_puma560_zero_pose_matches_corke():
    # Corke's Robotics Toolbox: p560.fkine(qz) = translation (0.4521, -0.15005, 0.4318), R = I.
    T = fk(load_robot("puma560"), np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.4521, -0.15005, 0.4318], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_kr5_zero_pose_by_hand():
    # q = 0: x = a1 + a2 + a3; the forearm (d4) points down along z3 = -z0 and the flange (d6) up.
    T = fk(load_robot("kr5_arc"), np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.18 + 0.6 + 0.12, 0, 0.4 - 0.62 + 0.115], atol=1e-12)


def test_mh_series_zero_pose_by_hand():
    # Upper arm vertical, forearm horizontal: flange at x = a1 + d4 + d6, z = d1 + a2 + a3.
    T = fk(load_robot("mh_series"), np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.145 + 1.025 + 0.175, 0, 0.54 + 0.87 + 0.21],
                               atol=1e-12)


@pytest.mark.parametrize("name", robot_names())
def test_poe_equals_dh(name):
    robot = load_robot(name)
    twists, home = dh_to_poe(robot)
    poe = poe_fk_function(robot.n)
    for q in robot.random_configurations(20, RNG):
        T_poe = np.array(poe(q, twists.ravel(), home.flatten(order="F")))
        np.testing.assert_allclose(T_poe, fk(robot, q), atol=1e-12)


def test_modified_dh_with_zero_beta_equals_an_independent_standard_dh():
    # Independent standard DH product written with numpy, no beta at all.
    robot = load_robot("kr5_arc_true")

    def dh(theta, d, a, alpha):
        ct, st, ca_, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        return np.array([[ct, -st * ca_, st * sa, a * ct], [st, ct * ca_, -ct * sa, a * st],
                         [0, sa, ca_, d], [0, 0, 0, 1]])

    for q in robot.random_configurations(20, RNG):
        T = np.eye(4)
        for i in range(6):
            T = T @ dh(q[i] + robot.theta_offset[i], robot.d[i], robot.a[i], robot.alpha[i])
        np.testing.assert_allclose(fk(robot, q), T, atol=1e-12)


def test_hayati_beta_tilts_the_next_axis():
    # A beta on joint 2 rotates frame 2 about its y axis: a pure tilt of the following links.
    robot = load_robot("kr5_arc")
    p = robot.kinematic_parameters()
    p_beta = p.copy()
    p_beta[5 * 1 + 4] = 1e-3
    q = np.array([0.1, -0.8, 0.5, 0.2, 0.3, 0.1])
    moved = np.linalg.norm(fk(robot, q)[:3, 3] - np.array(fk_function(6)(q, p_beta))[:3, 3])
    assert 1e-5 < moved < 1e-2  # ~ beta times the lever arm beyond joint 2 (about 0.7 m)


@pytest.mark.parametrize("name", ["kr5_arc", "puma560", "planar2"])
def test_geometric_jacobian_equals_finite_differences(name):
    robot = load_robot(name)
    n = robot.n
    p = robot.kinematic_parameters()
    jac = jacobian_function(n)
    eps = 1e-6
    for q in robot.random_configurations(5, RNG):
        J = np.array(jac(q, p))
        for i in range(n):
            dq = np.zeros(n)
            dq[i] = eps
            Tp, Tm = fk(robot, q + dq), fk(robot, q - dq)
            np.testing.assert_allclose(J[:3, i], (Tp[:3, 3] - Tm[:3, 3]) / (2 * eps), atol=1e-8)
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * eps) @ fk(robot, q)[:3, :3].T
            np.testing.assert_allclose(J[3:, i], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)


def test_kinematics_differentiable_in_the_parameters():
    robot = load_robot("kr5_arc")
    pos = position_function(6)
    q = ca.SX.sym("q", 6)
    p = ca.SX.sym("p", 42)
    dpdp = ca.Function("d", [q, p], [ca.jacobian(pos(q, p), p)])
    qv = np.array([0.3, -0.6, 0.7, 0.1, -0.4, 0.2])
    pv = robot.kinematic_parameters()
    J = np.array(dpdp(qv, pv))
    k = 5 * 0 + 1  # d1 moves the flange straight along z0
    np.testing.assert_allclose(J[:, k], [0, 0, 1], atol=1e-12)


def test_tab2_errors_move_the_kr5_flange_by_tens_of_millimetres():
    nominal, true = load_robot("kr5_arc"), load_robot("kr5_arc_true")
    pos = position_function(6)
    qs = nominal.random_configurations(30, np.random.default_rng(0))
    dev = np.array([np.array(pos(q, true.kinematic_parameters())
                             - pos(q, nominal.kinematic_parameters())).ravel() for q in qs])
    max_mm = np.abs(dev).max(axis=0) * 1e3
    # The seed reports 47-53 mm maxima on its 30 poses; ours are random poses in the ranges.
    assert np.all(max_mm > 10) and np.all(max_mm < 100), max_mm
