"""Rigid-body dynamics of a serial arm by the recursive Newton–Euler algorithm, built symbolically.

    (M(q) + diag(armature)) q'' + C(q, q') q' + G(q) + tau_friction(q') = tau + J(q)^T f_ext + tau_d

- ``M`` from RNEA columns with unit accelerations (no gravity, no velocity), plus the armature.
- ``C(q, q') q'`` from RNEA with zero acceleration and no gravity; the matrix ``C`` from the
  Christoffel symbols of ``M`` (so that ``dM/dt - 2C`` is skew-symmetric).
- ``G`` from RNEA at rest with gravity.
- Friction ``viscous * q' + coulomb * tanh(q' / COULOMB_SMOOTHING)`` (smooth, for fixed-step RK4).
- ``f_ext = [force; moment]`` [N, N m] in the world frame at the tool point, mapped by the
  geometric Jacobian; ``tau_d`` a joint-space disturbance [N m].

Every function takes the packed dynamic parameter vector ``p_dyn`` of
:meth:`plant.robot.Robot.dynamic_parameters` as a symbolic input, so one compiled function serves
every robot with the same joint count. Built once per joint count and cached.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca

from plant.kinematics import (
    frame_transform,
    geometric_jacobian,
    joint_transform,
    split_kinematic_parameters,
)
from plant.robot import n_dynamic_parameters, n_kinematic_parameters

#: Velocity scale of the smooth Coulomb friction model [rad/s].
COULOMB_SMOOTHING = 0.01


@dataclass(frozen=True)
class InertialParameters:
    """Symbolic views into ``p_dyn``; see :meth:`plant.robot.Robot.dynamic_parameters`.

    Built by :func:`split_dynamic_parameters`; every quantity of link ``i`` is in frame ``i``.

    Parameters
    ----------
    p_kin : casadi.SX
        The packed kinematic parameters (``5 n + 12``) [m, rad].
    mass : list of casadi.SX
        Link masses [kg], one scalar per link.
    com : list of casadi.SX
        Link centres of mass in the link frame [m], one 3-vector per link.
    inertia : list of casadi.SX
        Link inertia tensors about the COM in the link frame [kg m^2], one 3x3 per link.
    viscous : casadi.SX
        Viscous friction coefficients [N m s/rad], (n,).
    coulomb : casadi.SX
        Coulomb friction torques [N m], (n,).
    armature : casadi.SX
        Reflected rotor inertias [kg m^2], (n,).
    gravity : casadi.SX
        Gravity in the world frame [m/s^2], (3,).
    """

    p_kin: ca.SX
    mass: list[ca.SX]
    com: list[ca.SX]
    inertia: list[ca.SX]
    viscous: ca.SX
    coulomb: ca.SX
    armature: ca.SX
    gravity: ca.SX


def split_dynamic_parameters(p_dyn: ca.SX, n: int) -> InertialParameters:
    """Unpack the symbolic dynamic parameter vector.

    Parameters
    ----------
    p_dyn : casadi.SX
        The packed dynamic parameters (:func:`plant.robot.n_dynamic_parameters` entries).
    n : int
        Number of joints.

    Returns
    -------
    InertialParameters
        Views into ``p_dyn`` (no copies: expressions stay functions of ``p_dyn``).
    """
    k = n_kinematic_parameters(n)
    mass = p_dyn[k : k + n]
    com = p_dyn[k + n : k + 4 * n]
    iv = p_dyn[k + 4 * n : k + 10 * n]
    rest = k + 10 * n
    inertia = []
    for i in range(n):
        ixx, iyy, izz, ixy, ixz, iyz = (iv[6 * i + j] for j in range(6))
        inertia.append(ca.vertcat(ca.horzcat(ixx, ixy, ixz), ca.horzcat(ixy, iyy, iyz),
                                  ca.horzcat(ixz, iyz, izz)))
    return InertialParameters(
        p_kin=p_dyn[0:k],
        mass=[mass[i] for i in range(n)],
        com=[com[3 * i : 3 * i + 3] for i in range(n)],
        inertia=inertia,
        viscous=p_dyn[rest : rest + n],
        coulomb=p_dyn[rest + n : rest + 2 * n],
        armature=p_dyn[rest + 2 * n : rest + 3 * n],
        gravity=p_dyn[rest + 3 * n : rest + 3 * n + 3],
    )


def rnea(q: ca.SX, qd: ca.SX, qdd: ca.SX, params: InertialParameters, n: int,
         with_gravity: bool) -> ca.SX:
    """Joint torques of the rigid bodies (no armature, no friction) for ``(q, q', q'')``.

    Luh–Walker–Paul recursion with every quantity of link ``i`` expressed in frame ``i``.

    Parameters
    ----------
    q : casadi.SX
        Joint angles [rad], (n,).
    qd : casadi.SX
        Joint velocities [rad/s], (n,).
    qdd : casadi.SX
        Joint accelerations [rad/s^2], (n,).
    params : InertialParameters
        The robot's parameters (:func:`split_dynamic_parameters`).
    n : int
        Number of joints.
    with_gravity : bool
        Include gravity (as an upward acceleration of the base); False gives ``M q'' + C q'``.

    Returns
    -------
    casadi.SX
        Joint torques [N m], (n,).
    """
    joints, base, _tool = split_kinematic_parameters(params.p_kin, n)
    R_base = frame_transform(base)[0:3, 0:3]
    z = ca.vertcat(0, 0, 1)
    omega = ca.SX.zeros(3)
    omega_dot = ca.SX.zeros(3)
    # Gravity as a fictitious upward acceleration of the base, in base coordinates.
    accel = -R_base.T @ params.gravity if with_gravity else ca.SX.zeros(3)
    rotations, offsets, forces, moments = [], [], [], []
    for i in range(n):
        T = joint_transform(q[i], *[joints[i][k] for k in range(5)])
        R = T[0:3, 0:3]  # frame i -> frame i-1
        p_star = R.T @ T[0:3, 3]  # origin i-1 -> origin i, in frame i
        omega_prev = omega
        omega = R.T @ (omega_prev + z * qd[i])
        omega_dot = R.T @ (omega_dot + z * qdd[i] + ca.cross(omega_prev, z * qd[i]))
        accel = (R.T @ accel + ca.cross(omega_dot, p_star)
                 + ca.cross(omega, ca.cross(omega, p_star)))
        r_c = params.com[i]
        accel_com = accel + ca.cross(omega_dot, r_c) + ca.cross(omega, ca.cross(omega, r_c))
        inertia = params.inertia[i]
        forces.append(params.mass[i] * accel_com)
        moments.append(inertia @ omega_dot + ca.cross(omega, inertia @ omega))
        rotations.append(R)
        offsets.append(p_star)
    tau = []
    f_next = ca.SX.zeros(3)
    n_next = ca.SX.zeros(3)
    R_next = ca.SX.eye(3)
    for i in reversed(range(n)):
        f_child = R_next @ f_next
        f_i = f_child + forces[i]
        n_i = (R_next @ n_next + ca.cross(offsets[i], f_child)
               + ca.cross(offsets[i] + params.com[i], forces[i]) + moments[i])
        axis = rotations[i].T @ z  # joint i's axis (z of frame i-1) in frame i
        tau.insert(0, ca.dot(n_i, axis))
        f_next, n_next, R_next = f_i, n_i, rotations[i]
    return ca.vertcat(*tau)


@dataclass(frozen=True)
class Dynamics:
    """The CasADi functions of one joint count; all take ``p_dyn`` as the last argument.

    Built by :func:`dynamics_functions`. Units: ``q`` [rad], ``qd`` [rad/s], ``qdd`` [rad/s^2],
    torques [N m], ``f_ext = [force; moment]`` [N, N m] in the world frame at the tool point.

    Parameters
    ----------
    n : int
        Number of joints.
    mass_matrix : casadi.Function
        ``(q, p_dyn) -> M`` (n x n), armature included.
    coriolis_vector : casadi.Function
        ``(q, qd, p_dyn) -> C(q, qd) qd``.
    coriolis_matrix : casadi.Function
        ``(q, qd, p_dyn) -> C`` (Christoffel symbols: ``dM/dt - 2C`` is skew-symmetric).
    gravity_vector : casadi.Function
        ``(q, p_dyn) -> G``.
    friction : casadi.Function
        ``(qd, p_dyn) -> tau_f``, the friction torque.
    forward_dynamics : casadi.Function
        ``(q, qd, tau, f_ext, tau_d, p_dyn) -> qdd``, the equation of the module docstring.
    inverse_dynamics : casadi.Function
        ``(q, qd, qdd, p_dyn) -> tau`` (armature, friction and gravity included).
    """

    n: int
    mass_matrix: ca.Function
    coriolis_vector: ca.Function
    coriolis_matrix: ca.Function
    gravity_vector: ca.Function
    friction: ca.Function
    forward_dynamics: ca.Function
    inverse_dynamics: ca.Function


def forward_dynamics_expression(q: ca.SX, qd: ca.SX, tau: ca.SX, f_ext: ca.SX, tau_d: ca.SX,
                                p_dyn: ca.SX, n: int) -> ca.SX:
    """Symbolic ``q''`` of the equation in the module docstring.

    Parameters
    ----------
    q : casadi.SX
        Joint angles [rad], (n,).
    qd : casadi.SX
        Joint velocities [rad/s], (n,).
    tau : casadi.SX
        Joint torques [N m], (n,).
    f_ext : casadi.SX
        External wrench ``[force; moment]`` [N, N m] in the world frame at the tool point, (6,).
    tau_d : casadi.SX
        Joint-space disturbance torques [N m], (n,).
    p_dyn : casadi.SX
        The packed dynamic parameters.
    n : int
        Number of joints.

    Returns
    -------
    casadi.SX
        Joint accelerations [rad/s^2], (n,), from a linear solve with ``M + diag(armature)``.
    """
    params = split_dynamic_parameters(p_dyn, n)
    M = _mass_matrix_expression(q, params, n)
    bias = rnea(q, qd, ca.SX.zeros(n), params, n, with_gravity=True)
    friction = _friction_expression(qd, params)
    J = geometric_jacobian(q, params.p_kin, n)
    rhs = tau + J.T @ f_ext + tau_d - bias - friction
    return ca.solve(M, rhs)


def _mass_matrix_expression(q: ca.SX, params: InertialParameters, n: int) -> ca.SX:
    zeros = ca.SX.zeros(n)
    columns = [rnea(q, zeros, ca.DM.eye(n)[:, j], params, n, with_gravity=False)
               for j in range(n)]
    return ca.horzcat(*columns) + ca.diag(params.armature)


def _friction_expression(qd: ca.SX, params: InertialParameters) -> ca.SX:
    return params.viscous * qd + params.coulomb * ca.tanh(qd / COULOMB_SMOOTHING)


@cache
def dynamics_functions(n: int) -> Dynamics:
    """Build (once per joint count) the dynamics functions of an ``n``-joint arm.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    Dynamics
        The functions of ``M``, ``C q'``, ``C``, ``G``, friction, forward and inverse dynamics.

    Examples
    --------
    One link of length l = 0.5 m with a point mass m = 2 kg at its tip, turning about z, gravity
    along -y: the gravity torque is ``m g l cos q`` and the inertia ``m l^2``:

    >>> import numpy as np
    >>> from plant.dynamics import dynamics_functions
    >>> from plant.robot import Robot
    >>> one, zero = np.ones(1), np.zeros(1)
    >>> arm = Robot("one_link", theta_offset=zero, d=zero, a=0.5 * one, alpha=zero, beta=zero,
    ...             joint_min=-np.pi * one, joint_max=np.pi * one, mass=2.0 * one,
    ...             com=np.zeros((1, 3)), inertia=np.zeros((1, 3, 3)), viscous=zero,
    ...             coulomb=zero, armature=zero, gravity=np.array([0.0, -9.81, 0.0]))
    >>> dyn = dynamics_functions(1)
    >>> q = np.array([0.3])
    >>> round(float(dyn.gravity_vector(q, arm.dynamic_parameters())), 9)
    9.371850958
    >>> round(float(2.0 * 9.81 * 0.5 * np.cos(0.3)), 9)
    9.371850958
    >>> round(float(dyn.mass_matrix(q, arm.dynamic_parameters())), 12)
    0.5
    """
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    qdd = ca.SX.sym("qdd", n)
    tau = ca.SX.sym("tau", n)
    f_ext = ca.SX.sym("f_ext", 6)
    tau_d = ca.SX.sym("tau_d", n)
    p_dyn = ca.SX.sym("p_dyn", n_dynamic_parameters(n))
    params = split_dynamic_parameters(p_dyn, n)

    M = _mass_matrix_expression(q, params, n)
    cqd = rnea(q, qd, ca.SX.zeros(n), params, n, with_gravity=False)
    G = rnea(q, ca.SX.zeros(n), ca.SX.zeros(n), params, n, with_gravity=True)
    friction = _friction_expression(qd, params)
    # Christoffel symbols: C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i
    dM = [ca.jacobian(M[:, j], q) for j in range(n)]  # dM[j][k, i] = dM_kj / dq_i
    C = ca.SX.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = 0.5 * sum(
                (dM[j][k, i] + dM[i][k, j] - dM[j][i, k]) * qd[i] for i in range(n)
            )
    qdd_expr = forward_dynamics_expression(q, qd, tau, f_ext, tau_d, p_dyn, n)
    tau_id = M @ qdd + cqd + G + friction
    return Dynamics(
        n=n,
        mass_matrix=ca.Function("mass_matrix", [q, p_dyn], [M], ["q", "p_dyn"], ["M"]),
        coriolis_vector=ca.Function("coriolis_vector", [q, qd, p_dyn], [cqd],
                                    ["q", "qd", "p_dyn"], ["c"]),
        coriolis_matrix=ca.Function("coriolis_matrix", [q, qd, p_dyn], [C],
                                    ["q", "qd", "p_dyn"], ["C"]),
        gravity_vector=ca.Function("gravity_vector", [q, p_dyn], [G], ["q", "p_dyn"], ["G"]),
        friction=ca.Function("friction", [qd, p_dyn], [friction], ["qd", "p_dyn"], ["tau_f"]),
        forward_dynamics=ca.Function(
            "forward_dynamics", [q, qd, tau, f_ext, tau_d, p_dyn], [qdd_expr],
            ["q", "qd", "tau", "f_ext", "tau_d", "p_dyn"], ["qdd"],
        ),
        inverse_dynamics=ca.Function("inverse_dynamics", [q, qd, qdd, p_dyn], [tau_id],
                                     ["q", "qd", "qdd", "p_dyn"], ["tau"]),
    )
