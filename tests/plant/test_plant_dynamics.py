"""Dynamics against invariants, finite differences and an independent library (pinocchio)."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from plant.catalog import load_robot
from plant.dynamics import dynamics_functions
from plant.kinematics import frames_function, jacobian_function
from plant.plant_model import plant_step_function
from plant.robot import vector_to_frame

RNG = np.random.default_rng(7)
ROBOTS = ["kr5_arc", "puma560", "planar2"]


def arr(x):
    return np.array(x, dtype=float)


def samples(robot, count=5):
    qs = robot.random_configurations(count, RNG)
    qds = RNG.normal(size=(count, robot.n))
    return zip(qs, qds, strict=True)


@pytest.mark.parametrize("name", ROBOTS)
def test_mass_matrix_symmetric_positive_definite(name):
    robot = load_robot(name)
    dyn = dynamics_functions(robot.n)
    for q in robot.random_configurations(50, RNG):
        M = arr(dyn.mass_matrix(q, robot.dynamic_parameters()))
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", ROBOTS)
def test_mdot_minus_2c_skew_and_c_qd_equals_rnea(name):
    robot = load_robot(name)
    dyn = dynamics_functions(robot.n)
    p = robot.dynamic_parameters()
    eps = 1e-6
    for q, qd in samples(robot):
        Mdot = (arr(dyn.mass_matrix(q + eps * qd, p)) - arr(dyn.mass_matrix(q - eps * qd, p))) / (
            2 * eps
        )
        C = arr(dyn.coriolis_matrix(q, qd, p))
        N = Mdot - 2 * C
        np.testing.assert_allclose(N + N.T, 0, atol=1e-6 * max(1, np.abs(Mdot).max()))
        np.testing.assert_allclose(C @ qd, arr(dyn.coriolis_vector(q, qd, p)).ravel(), atol=1e-10)


def potential_energy(robot, q):
    """U = -sum m_i g . c_i with COM positions from the kinematics (independent of RNEA)."""
    frames = frames_function(robot.n)(q, robot.kinematic_parameters())
    U = 0.0
    for i in range(robot.n):
        T = arr(frames[i + 1])
        c = T[:3, :3] @ robot.com[i] + T[:3, 3]
        U -= robot.mass[i] * robot.gravity @ c
    return U


@pytest.mark.parametrize("name", ROBOTS)
def test_gravity_is_the_gradient_of_potential_energy(name):
    robot = load_robot(name)
    dyn = dynamics_functions(robot.n)
    eps = 1e-6
    for q in robot.random_configurations(5, RNG):
        G = arr(dyn.gravity_vector(q, robot.dynamic_parameters())).ravel()
        grad = [(potential_energy(robot, q + eps * e) - potential_energy(robot, q - eps * e))
                / (2 * eps) for e in np.eye(robot.n)]
        np.testing.assert_allclose(G, grad, atol=1e-6)


def test_planar2_matches_feng_yu_man_closed_form():
    robot = load_robot("planar2")
    dyn = dynamics_functions(2)
    p = robot.dynamic_parameters()
    m1, m2, r1, r2, J1, J2, g = 0.5, 1.5, 1.0, 0.8, 5.0, 5.0, 9.8
    for q, qd in samples(robot, 10):
        c2 = np.cos(q[1])
        M = np.array([[(m1 + m2) * r1**2 + m2 * r2**2 + 2 * m2 * r1 * r2 * c2 + J1,
                       m2 * r2**2 + m2 * r1 * r2 * c2],
                      [m2 * r2**2 + m2 * r1 * r2 * c2, m2 * r2**2 + J2]])
        s2 = np.sin(q[1])
        cqd = np.array([-m2 * r1 * r2 * s2 * (2 * qd[0] * qd[1] + qd[1] ** 2),
                        m2 * r1 * r2 * s2 * qd[0] ** 2])
        G = np.array([(m1 + m2) * r1 * g * np.cos(q[0]) + m2 * r2 * g * np.cos(q[0] + q[1]),
                      m2 * r2 * g * np.cos(q[0] + q[1])])
        np.testing.assert_allclose(arr(dyn.mass_matrix(q, p)), M, atol=1e-12)
        np.testing.assert_allclose(arr(dyn.coriolis_vector(q, qd, p)).ravel(), cqd, atol=1e-12)
        np.testing.assert_allclose(arr(dyn.gravity_vector(q, p)).ravel(), G, atol=1e-12)


def pinocchio_model(robot):
    """The same robot built joint by joint in pinocchio (rigid bodies, no armature, no friction)."""
    model = pin.Model()
    parent = 0
    placement = pin.SE3(robot.base[:3, :3], robot.base[:3, 3])
    for i in range(robot.n):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        link = np.array(
            frames_function(1)([0.0], [robot.theta_offset[i], robot.d[i], robot.a[i],
                                       robot.alpha[i], robot.beta[i], *np.zeros(12)])[1]
        )
        X = pin.SE3(link[:3, :3], link[:3, 3])
        inertia = pin.Inertia(robot.mass[i], robot.com[i], robot.inertia[i])
        model.appendBodyToJoint(jid, inertia, X)
        parent, placement = jid, X
    model.gravity.linear = robot.gravity
    return model


def test_puma560_against_pinocchio():
    robot = load_robot("puma560")
    robot = replace(robot, base=vector_to_frame(np.array([0.1, -0.2, 0.3, 0.2, -0.1, 0.4])))
    rigid = replace(robot, armature=np.zeros(6), viscous=np.zeros(6))
    p = rigid.dynamic_parameters()
    dyn = dynamics_functions(6)
    model = pinocchio_model(rigid)
    data = model.createData()
    for q, qd in samples(rigid, 10):
        qdd = RNG.normal(size=6)
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        np.testing.assert_allclose(arr(dyn.mass_matrix(q, p)), M_pin, atol=1e-10)
        G_pin = pin.computeGeneralizedGravity(model, data, q)
        np.testing.assert_allclose(arr(dyn.gravity_vector(q, p)).ravel(), G_pin, atol=1e-10)
        nle = pin.nonLinearEffects(model, data, q, qd)
        np.testing.assert_allclose(arr(dyn.coriolis_vector(q, qd, p)).ravel(), nle - G_pin,
                                   atol=1e-10)
        np.testing.assert_allclose(arr(dyn.inverse_dynamics(q, qd, qdd, p)).ravel(),
                                   pin.rnea(model, data, q, qd, qdd), atol=1e-10)
        pin.forwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMi[6].translation,
                                   arr(frames_function(6)(q, p[:42])[6])[:3, 3], atol=1e-12)


def test_external_wrench_enters_through_the_jacobian_transpose():
    robot = load_robot("kr5_arc")
    dyn = dynamics_functions(6)
    p = robot.dynamic_parameters()
    q = np.array([0.2, -0.9, 0.6, 0.3, 0.5, -0.2])
    qd = np.zeros(6)
    wrench = np.array([10.0, -5.0, 20.0, 1.0, -2.0, 0.5])
    qdd_free = arr(dyn.forward_dynamics(q, qd, np.zeros(6), np.zeros(6), np.zeros(6), p))
    qdd_push = arr(dyn.forward_dynamics(q, qd, np.zeros(6), wrench, np.zeros(6), p))
    M = arr(dyn.mass_matrix(q, p))
    J = arr(jacobian_function(6)(q, p[:42]))
    np.testing.assert_allclose(M @ (qdd_push - qdd_free).ravel(), J.T @ wrench, atol=1e-9)


def energy_drift(robot, h, duration=0.5):
    """Energy change of the unforced frictionless arm integrated with RK4 at step h."""
    dyn = dynamics_functions(robot.n)
    p = robot.dynamic_parameters()
    step = plant_step_function(robot.n, 1)
    x = np.concatenate([robot.random_configurations(1, np.random.default_rng(3))[0],
                        np.full(robot.n, 0.5)])
    u = np.zeros(2 * robot.n + 6)

    def energy(x):
        q, qd = x[: robot.n], x[robot.n :]
        return 0.5 * qd @ arr(dyn.mass_matrix(q, p)) @ qd + potential_energy(robot, q)

    e0 = energy(x)
    for _ in range(round(duration / h)):
        x = arr(step(x, u, p, h)).ravel()
    return abs(energy(x) - e0)


def test_unforced_frictionless_arm_conserves_energy_with_h4_convergence():
    robot = load_robot("puma560")
    robot = replace(robot, viscous=np.zeros(6), coulomb=np.zeros(6))
    coarse, fine = energy_drift(robot, 0.01), energy_drift(robot, 0.005)
    assert fine < 1e-5
    assert coarse / fine > 10  # RK4: 2^4 = 16 in the asymptotic regime
