"""URDF robots through our chain equations against Pinocchio, an independent implementation.

Pinocchio reads the same URDF files with its own parser. On the UR5 and the Panda of
``example-robot-data`` and on ``data/slide_arm.urdf`` (prismatic, continuous and tilted axes,
fixed links merged, a locked finger), at random states: the tip-frame placement, its Jacobian
(Pinocchio's LOCAL_WORLD_ALIGNED frame: rows [linear; angular] in world axes at the frame
origin, as ours), the mass matrix (CRBA), inverse dynamics (RNEA) and forward dynamics (ABA)
agree within 1e-10 (relative to each quantity's size, at least 1). Pinocchio's RNEA and ABA
have no joint friction, so ours is compared with damping and friction set to zero; friction is
checked against its closed form apart.
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from plant.catalog import load_robot
from plant.chain_robot import chain_robot_from_dh
from plant.dynamics import COULOMB_SMOOTHING, dynamics_functions
from plant.kinematics import fk_function, jacobian_function
from plant.robot import rpy_to_matrix

pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parent / "data"


def example_robot_urdf(relative: str) -> Path:
    """A URDF of the example-robot-data distribution (its files under cmeel.prefix/share)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the dev extra)")
    path = Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}"))
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {relative}")
    return path


CASES = {
    "ur5": (lambda: example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), "tool0"),
    "panda": (lambda: example_robot_urdf("panda_description/urdf/panda.urdf"), "panda_hand"),
    "slide_arm": (lambda: DATA / "slide_arm.urdf", "tool"),
}


def close(actual, expected, tol: float = 1e-10) -> None:
    expected = np.asarray(expected, dtype=float)
    actual = np.asarray(actual, dtype=float).reshape(expected.shape)
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=tol * scale)


class PinocchioTwin:
    """Pinocchio's model of the same URDF, with the joints off our chain locked at zero."""

    def __init__(self, path: Path, robot):
        full = pin.buildModelFromUrdf(str(path))
        ours = set(robot.joint_names)
        lock = [full.getJointId(name) for name in full.names[1:] if name not in ours]
        self.model = (pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full)
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(robot.tip)
        self.joints = [self.model.joints[self.model.getJointId(name)] for name in robot.joint_names]
        assert self.model.nv == robot.n

    def q(self, q: np.ndarray) -> np.ndarray:
        """Our joint positions as Pinocchio's configuration (cos, sin for continuous joints)."""
        out = pin.neutral(self.model)
        for joint, value in zip(self.joints, q, strict=True):
            if joint.nq == 2:
                out[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                out[joint.idx_q] = value
        return out

    def v(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        for joint, value in zip(self.joints, v, strict=True):
            out[joint.idx_v] = value
        return out


def frictionless(robot):
    return replace(robot, viscous=np.zeros(robot.n), coulomb=np.zeros(robot.n))


def states(robot, count: int, seed: int):
    rng = np.random.default_rng(seed)
    for q in robot.random_configurations(count, rng, margin=0.01):
        yield q, rng.uniform(-2, 2, robot.n), rng.uniform(-3, 3, robot.n), rng.uniform(
            -20, 20, robot.n)


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    path_of, tip = CASES[request.param]
    path = path_of()
    robot = load_robot(path, tip=tip)
    return robot, PinocchioTwin(path, robot)


def test_tip_placement_and_jacobian_equal_pinocchio(case):
    robot, twin = case
    fk, jac = fk_function(robot), jacobian_function(robot)
    p_kin = robot.kinematic_parameters()
    for q, _v, _a, _tau in states(robot, 5, seed=1):
        qp = twin.q(q)
        pin.framesForwardKinematics(twin.model, twin.data, qp)
        placement = twin.data.oMf[twin.frame]
        T = np.array(fk(q, p_kin))
        close(T[:3, :3], placement.rotation)
        close(T[:3, 3], placement.translation)
        J_pin = pin.computeFrameJacobian(twin.model, twin.data, qp, twin.frame,
                                         pin.LOCAL_WORLD_ALIGNED)
        J_pin = J_pin[:, [j.idx_v for j in twin.joints]]
        close(jac(q, p_kin), J_pin)


def test_mass_matrix_rnea_and_aba_equal_pinocchio(case):
    robot, twin = case
    robot = frictionless(robot)
    dyn, p = dynamics_functions(robot), robot.dynamic_parameters()
    order = [j.idx_v for j in twin.joints]
    for q, v, a, tau in states(robot, 5, seed=2):
        qp, vp, ap = twin.q(q), twin.v(v), twin.v(a)
        M = pin.crba(twin.model, twin.data, qp)
        M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
        close(dyn.mass_matrix(q, p), M[np.ix_(order, order)])
        tau_pin = pin.rnea(twin.model, twin.data, qp, vp, ap)[order]
        close(dyn.inverse_dynamics(q, v, a, p), tau_pin)
        qdd_pin = pin.aba(twin.model, twin.data, qp, vp, twin.v(tau))[order]
        close(dyn.forward_dynamics(q, v, tau, np.zeros(6), np.zeros(robot.n), p), qdd_pin)
        G_pin = pin.computeGeneralizedGravity(twin.model, twin.data, qp)[order]
        close(dyn.gravity_vector(q, p), G_pin)


def test_urdf_friction_is_the_closed_form():
    """``<dynamics damping friction>`` -> ``damping qd + friction tanh(qd / eps)``, per joint."""
    robot = load_robot(DATA / "slide_arm.urdf", tip="tool")
    np.testing.assert_array_equal(robot.viscous, [0.5, 2.0, 0.1, 0.3])
    np.testing.assert_array_equal(robot.coulomb, [0.2, 1.0, 0.0, 0.05])
    dyn, p = dynamics_functions(robot), robot.dynamic_parameters()
    p0 = frictionless(robot).dynamic_parameters()
    rng = np.random.default_rng(3)
    for q, v, a, _tau in states(robot, 3, seed=4):
        v = v * rng.choice([1e-3, 1.0], robot.n)  # inside and outside the tanh's knee
        expected = robot.viscous * v + robot.coulomb * np.tanh(v / COULOMB_SMOOTHING)
        close(dyn.friction(v, p), expected, 1e-14)
        close(np.asarray(dyn.inverse_dynamics(q, v, a, p)).ravel()
              - np.asarray(dyn.inverse_dynamics(q, v, a, p0)).ravel(), expected, 1e-12)


def test_gravity_points_down_the_world_z_axis():
    """With the arm at rest, G is the torque of the weights: minus the Jacobian-transpose map of
    each body's weight; checked through the potential energy's gradient by finite differences."""
    robot = load_robot(DATA / "slide_arm.urdf", tip="tool")
    dyn, p = dynamics_functions(robot), robot.dynamic_parameters()
    from plant.kinematics import frames_function

    frames = frames_function(robot)
    p_kin = robot.kinematic_parameters()

    def potential(q):
        Ts = frames(q, p_kin)
        energy = 0.0
        for i in range(robot.n):
            T = np.array(Ts[i + 1])
            com = T[:3, :3] @ robot.com[i] + T[:3, 3]
            energy += robot.mass[i] * 9.81 * com[2]
        return energy

    q = np.array([0.4, 0.1, -0.7, 0.9])
    h = 1e-6
    grad = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(4)])
    close(dyn.gravity_vector(q, p), grad, 1e-7)


def test_power_balance_of_the_forward_dynamics():
    """d/dt (kinetic + potential energy) = qd . (tau - friction) along the motion (at one state,
    the energy rate from M, dM/dt = sum_i dM/dq_i qd_i and the gravity torque)."""
    robot = load_robot(DATA / "slide_arm.urdf", tip="tool")
    dyn, p = dynamics_functions(robot), robot.dynamic_parameters()
    rng = np.random.default_rng(5)
    q, v, tau = rng.uniform(-0.2, 0.2, 4), rng.uniform(-1, 1, 4), rng.uniform(-5, 5, 4)
    qdd = np.asarray(dyn.forward_dynamics(q, v, tau, np.zeros(6), np.zeros(4), p)).ravel()
    M = np.array(dyn.mass_matrix(q, p))
    h = 1e-6
    M_plus, M_minus = (np.array(dyn.mass_matrix(q + s * h * v, p)) for s in (1, -1))
    dM = (M_plus - M_minus) / (2 * h)
    G = np.asarray(dyn.gravity_vector(q, p)).ravel()
    friction = np.asarray(dyn.friction(v, p)).ravel()
    energy_rate = v @ M @ qdd + 0.5 * v @ dM @ v + G @ v
    close(energy_rate, v @ (tau - friction), 1e-7)


def pinocchio_model_of_chain(robot):
    """Pinocchio's model of a ChainRobot of revolute joints, built joint by joint."""
    model = pin.Model()
    parent = 0
    for i in range(robot.n):
        o = robot.origins[i]
        placement = pin.SE3(rpy_to_matrix(*o[3:]), o[:3])
        parent = model.addJoint(parent, pin.JointModelRevoluteUnaligned(*robot.axes[i]),
                                placement, robot.joint_names[i])
        model.appendBodyToJoint(parent, pin.Inertia(robot.mass[i], robot.com[i],
                                                    robot.inertia[i]), pin.SE3.Identity())
    return model


@pytest.mark.parametrize("name", ["kr5_arc", "puma560"])
def test_catalog_dh_robot_dynamics_equal_pinocchio(name):
    """A DH robot of the catalog, given to Pinocchio as its chain of origins and axes: M, RNEA
    and ABA of our DH equations (the ones the catalog robots use) within 1e-10."""
    dh = load_robot(name)
    dh = replace(dh, viscous=np.zeros(dh.n), coulomb=np.zeros(dh.n), armature=np.zeros(dh.n))
    model = pinocchio_model_of_chain(chain_robot_from_dh(dh))
    data = model.createData()
    dyn, p = dynamics_functions(dh), dh.dynamic_parameters()
    for q, v, a, tau in states(dh, 5, seed=6):
        M = pin.crba(model, data, q)
        close(dyn.mass_matrix(q, p), np.triu(M) + np.triu(M, 1).T)
        close(dyn.inverse_dynamics(q, v, a, p), pin.rnea(model, data, q, v, a))
        close(dyn.forward_dynamics(q, v, tau, np.zeros(6), np.zeros(dh.n), p),
              pin.aba(model, data, q, v, tau))


def test_plant_step_trajectory_equals_solve_ivp_on_pinocchio_aba():
    """The plant's RK4 communication step (plant_step_function of the URDF robot) over 0.3 s of
    a UR5 driven by held torques stays within 1e-6 rad of scipy's solve_ivp on Pinocchio's ABA
    with the same held torques."""
    from scipy.integrate import solve_ivp

    from plant.plant_model import input_size, plant_step_function

    path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    robot = frictionless(load_robot(path))
    twin = PinocchioTwin(path, robot)
    step = plant_step_function(robot, 2)
    p, n, h = robot.dynamic_parameters(), robot.n, 0.005
    x = np.concatenate([np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.1]), np.zeros(n)])
    x_ref = x.copy()
    u = np.zeros(input_size(n))
    worst = 0.0
    for k in range(60):
        t = k * h
        u[:n] = 5.0 * np.sin(2 * np.pi * 1.5 * t + np.arange(n)) + [0, -40, -10, 0, 0, 0]
        x = np.asarray(step(x, u, p, h)).ravel()
        tau = u[:n].copy()

        def ode(_t, s, tau=tau):
            return np.concatenate([s[n:], pin.aba(twin.model, twin.data, s[:n], s[n:], tau)])

        x_ref = solve_ivp(ode, (t, t + h), x_ref, rtol=1e-11, atol=1e-12).y[:, -1]
        worst = max(worst, float(np.abs(x[:n] - x_ref[:n]).max()))
    assert np.abs(x_ref[:n] - np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.1])).max() > 0.05  # it moved
    assert worst < 1e-6, worst


@pytest.mark.parametrize("solver", ["ldl", "qr"])
def test_both_linear_solves_of_the_forward_dynamics_equal_pinocchio_aba(case, solver):
    """forward_dynamics_expression with the LDL^T solve (the default) and with casadi.solve."""
    import casadi as ca

    from plant.dynamics import forward_dynamics_expression

    robot, twin = case
    robot = frictionless(robot)
    n = robot.n
    q_s, qd_s, tau_s = (ca.SX.sym(s, n) for s in ("q", "qd", "tau"))
    p_s = ca.SX.sym("p", robot.structure.n_dynamic_parameters)
    qdd = forward_dynamics_expression(q_s, qd_s, tau_s, ca.SX.zeros(6), ca.SX.zeros(n), p_s,
                                      robot, solver=solver)
    fd = ca.Function("fd", [q_s, qd_s, tau_s, p_s], [qdd])
    p = robot.dynamic_parameters()
    order = [j.idx_v for j in twin.joints]
    for q, v, _a, tau in states(robot, 5, seed=7):
        qdd_pin = pin.aba(twin.model, twin.data, twin.q(q), twin.v(v), twin.v(tau))[order]
        close(fd(q, v, tau, p), qdd_pin)
    with pytest.raises(ValueError, match="solver 'lu'"):
        forward_dynamics_expression(q_s, qd_s, tau_s, ca.SX.zeros(6), ca.SX.zeros(n), p_s,
                                    robot, solver="lu")
