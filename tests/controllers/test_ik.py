"""DLS resolved-rate IK: reaches reachable targets, respects joint limits, and its velocity and
acceleration outputs agree with the Jacobian and with finite differences."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controllers.ik import IkParameters, InverseKinematics, ik_reference_function
from plant.catalog import load_robot
from plant.kinematics import jacobian_function, position_function

Q0 = np.array([0.0, -1.0, 1.0, 0.0, 1.0, 0.0])


@pytest.fixture(scope="module")
def kr5():
    return load_robot("kr5_arc")


def test_reaches_a_reachable_target(kr5):
    q_target = Q0 + np.array([0.3, -0.2, 0.25, 0.4, -0.3, 0.2])
    target = np.asarray(position_function(6)(q_target, kr5.kinematic_parameters())).ravel()
    ik = InverseKinematics(kr5, IkParameters(q_rest=Q0), q0=Q0)
    start_error = np.linalg.norm(ik.position(ik.q_ik) - target)
    assert start_error > 0.05
    zero = np.zeros(3)
    for _ in range(400):
        ik.step(target, zero, zero, 0.01)
    assert np.linalg.norm(ik.position(ik.q_ik) - target) < 1e-5
    assert np.all(ik.q_ik >= kr5.joint_min) and np.all(ik.q_ik <= kr5.joint_max)


def test_respects_joint_limits_for_a_target_beyond_them(kr5):
    # narrow joint 2 to [-1.1, -0.9] rad: a target far below needs joint 2 outside
    lo, hi = kr5.joint_min.copy(), kr5.joint_max.copy()
    lo[1], hi[1] = -1.1, -0.9
    robot = replace(kr5, joint_min=lo, joint_max=hi)
    ik = InverseKinematics(robot, IkParameters(q_rest=Q0, margin=0.05), q0=Q0)
    x0 = ik.position(Q0)
    zero = np.zeros(3)
    target = x0 + np.array([0.35, 0.0, -0.1])
    history = []
    for _ in range(300):
        q_r, qd_r, _ = ik.step(target, zero, zero, 0.01)
        history.append(q_r)
        at_max = q_r >= hi
        at_min = q_r <= lo
        assert np.all(qd_r[at_max] <= 0) and np.all(qd_r[at_min] >= 0)
    history = np.array(history)
    assert np.all(history >= lo) and np.all(history <= hi)
    # the limited joint is used up to its limit (the target pulls it there)
    assert np.isclose(history[-1, 1], hi[1]) or np.isclose(history[-1, 1], lo[1])


def test_velocity_consistent_with_jacobian_and_finite_differences(kr5):
    """Along a smooth Cartesian reference: J q̇_r ≈ v_r, and the central difference of the tool
    position of the integrated q_r equals v_r; q̈_r matches the central difference of q̇_r."""
    h = 1e-3
    ik = InverseKinematics(kr5, IkParameters(q_rest=Q0, gain=50.0), q0=Q0)
    p_kin = kr5.kinematic_parameters()
    c = ik.position(Q0)
    w = 2.0

    def ref(t):
        x = c + 0.04 * np.array([np.sin(w * t) * 0, np.sin(w * t), 1 - np.cos(w * t)])
        v = 0.04 * w * np.array([0.0, np.cos(w * t), np.sin(w * t)])
        a = 0.04 * w * w * np.array([0.0, -np.sin(w * t), np.cos(w * t)])
        return x, v, a

    qs, qds, qdds, vs = [], [], [], []
    for k in range(1500):
        x, v, a = ref(k * h)
        q_r, qd_r, qdd_r = ik.step(x, v, a, h)
        qs.append(q_r), qds.append(qd_r), qdds.append(qdd_r), vs.append(v)
    qs, qds, qdds, vs = map(np.array, (qs, qds, qdds, vs))
    pos = np.array([np.asarray(position_function(6)(q, p_kin)).ravel() for q in qs])
    steady = slice(500, -1)
    # J q̇_r vs v_r (DLS damping and the null-space motion leave a small residual)
    Jv = np.array(
        [np.asarray(jacobian_function(6)(q, p_kin))[:3] @ qd for q, qd in zip(qs, qds, strict=True)]
    )
    assert np.max(np.abs(Jv[steady] - vs[steady])) < 1e-4 * np.max(np.abs(vs))
    # finite difference of the tool position of the integrated joint reference
    fd_v = (pos[2:] - pos[:-2]) / (2 * h)
    assert np.max(np.abs(fd_v[500:] - vs[501:-1])) < 1e-4 * np.max(np.abs(vs))
    # q̈_r (CasADi derivative of the law) vs central difference of the sampled q̇_r
    fd_a = (qds[2:] - qds[:-2]) / (2 * h)
    scale = np.max(np.abs(qdds[steady]))
    assert np.max(np.abs(fd_a[500:] - qdds[501:-1])) < 1e-4 * scale


def test_acceleration_is_the_derivative_of_the_law(kr5):
    """q̈ = d/dt q̇(q(t), x(t), v(t)) checked by a directional finite difference of the law."""
    f = ik_reference_function(6)
    p_kin = kr5.kinematic_parameters()
    p_ik = IkParameters(q_rest=Q0).packed(kr5)
    rng = np.random.default_rng(1)
    q = Q0 + rng.uniform(-0.3, 0.3, 6)
    x = np.asarray(position_function(6)(q, p_kin)).ravel() + rng.uniform(-0.01, 0.01, 3)
    v, a = rng.uniform(-0.1, 0.1, 3), rng.uniform(-1, 1, 3)
    qd, qdd = (np.asarray(o).ravel() for o in f(q, x, v, a, p_kin, p_ik))
    eps = 1e-6
    plus = np.asarray(f(q + eps * qd, x + eps * v, v + eps * a, a, p_kin, p_ik)[0]).ravel()
    minus = np.asarray(f(q - eps * qd, x - eps * v, v - eps * a, a, p_kin, p_ik)[0]).ravel()
    np.testing.assert_allclose(qdd, (plus - minus) / (2 * eps), rtol=1e-6, atol=1e-8)


def test_bad_parameters_are_named(kr5):
    with pytest.raises(ValueError, match="damping"):
        IkParameters(damping=0.0)
    with pytest.raises(ValueError, match="q_rest"):
        IkParameters(q_rest=np.zeros(3)).packed(kr5)
    with pytest.raises(ValueError, match="margin"):
        IkParameters(margin=4.0).packed(kr5)
