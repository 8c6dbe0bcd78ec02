"""Rigid-body dynamics of a serial arm by the recursive Newton–Euler algorithm, built symbolically.

    (M(q) + diag(armature)) q'' + C(q, q') q' + G(q) + tau_friction(q') = tau + J(q)^T f_ext + tau_d

- ``M`` from RNEA columns with unit accelerations (no gravity, no velocity), plus the armature.
- ``C(q, q') q'`` from RNEA with zero acceleration and no gravity; the matrix ``C`` from the
  Christoffel symbols of ``M`` (so that ``dM/dt - 2C`` is skew-symmetric).
- ``G`` from RNEA at rest with gravity.
- Friction ``viscous * q' + coulomb * tanh(q' / COULOMB_SMOOTHING)`` (smooth, for fixed-step RK4).
- ``f_ext = [force; moment]`` [N, N m] in the world frame at the tool point, mapped by the
  geometric Jacobian; ``tau_d`` a joint-space disturbance [N m].

The equations are those of :mod:`plant.chain` for every robot; the chain comes from the packed
dynamic parameter vector ``p_dyn`` (:meth:`plant.robot.Robot.dynamic_parameters`: ``p_kin``
then the inertial entries) through :func:`plant.kinematics.symbolic_chain`. Every function takes
``p_dyn`` as a symbolic input, so one compiled function serves every robot of the same
structure (:mod:`plant.structure`; a joint count means the DH structure). Built once per
structure and cached. :func:`embed_parameters` fixes ``p_dyn`` to one robot's numbers, which
CasADi folds into the expressions (zeros and ones simplify away) for the fastest code.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca

from plant.chain import ChainBodies, chain_jacobian, chain_mass_matrix, chain_rnea, solve_spd
from plant.kinematics import symbolic_chain
from plant.structure import ChainStructure, as_structure

#: Velocity scale of the smooth Coulomb friction model [rad/s].
COULOMB_SMOOTHING = 0.01


@dataclass(frozen=True)
class InertialParameters(ChainBodies):
    """Symbolic views into ``p_dyn``; see :meth:`plant.robot.Robot.dynamic_parameters`.

    Built by :func:`split_dynamic_parameters`; every quantity of body ``i`` is in frame ``i``.
    The fields of :class:`plant.chain.ChainBodies`, and:

    Parameters
    ----------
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
    p_kin : casadi.SX
        The packed kinematic parameters of the structure [m, rad].
    """

    p_kin: ca.SX


def split_dynamic_parameters(p_dyn: ca.SX, n: object) -> InertialParameters:
    """Unpack the symbolic dynamic parameter vector.

    Parameters
    ----------
    p_dyn : casadi.SX
        The packed dynamic parameters (``structure.n_dynamic_parameters`` entries).
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).

    Returns
    -------
    InertialParameters
        Views into ``p_dyn`` (no copies: expressions stay functions of ``p_dyn``).
    """
    structure = as_structure(n)
    n = structure.n
    k = structure.n_kinematic_parameters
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


def rnea(q: ca.SX, qd: ca.SX, qdd: ca.SX, params: InertialParameters, n: object,
         with_gravity: bool) -> ca.SX:
    """Joint torques of the rigid bodies (no armature, no friction) for ``(q, q', q'')``.

    :func:`plant.chain.chain_rnea` on the chain of ``params.p_kin``.

    Parameters
    ----------
    q : casadi.SX
        Joint positions [rad or m], (n,).
    qd : casadi.SX
        Joint velocities [rad/s or m/s], (n,).
    qdd : casadi.SX
        Joint accelerations [rad/s^2 or m/s^2], (n,).
    params : InertialParameters
        The robot's parameters (:func:`split_dynamic_parameters`).
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).
    with_gravity : bool
        Include gravity (as an upward acceleration of the base); False gives ``M q'' + C q'``.

    Returns
    -------
    casadi.SX
        Joint torques [N m] or forces [N], (n,).
    """
    return chain_rnea(symbolic_chain(n, q, params.p_kin), params, qd, qdd, with_gravity)


@dataclass(frozen=True)
class Dynamics:
    """The CasADi functions of one structure; all take ``p_dyn`` as the last argument.

    Built by :func:`dynamics_functions`. Units: ``q`` [rad], ``qd`` [rad/s], ``qdd`` [rad/s^2],
    torques [N m] (m, m/s, m/s^2 and N for a prismatic joint), ``f_ext = [force; moment]``
    [N, N m] in the world frame at the tool point.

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
                                p_dyn: ca.SX, n: object, solver: str = "ldl") -> ca.SX:
    """Symbolic ``q''`` of the equation in the module docstring.

    Parameters
    ----------
    q : casadi.SX
        Joint positions [rad or m], (n,).
    qd : casadi.SX
        Joint velocities [rad/s or m/s], (n,).
    tau : casadi.SX
        Joint torques [N m] or forces [N], (n,).
    f_ext : casadi.SX
        External wrench ``[force; moment]`` [N, N m] in the world frame at the tool point, (6,).
    tau_d : casadi.SX
        Joint-space disturbance torques [N m] or forces [N], (n,).
    p_dyn : casadi.SX
        The packed dynamic parameters.
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).
    solver : str, optional
        The linear solve with ``M + diag(armature)``: ``"ldl"`` (default,
        :func:`plant.chain.solve_spd`: ``M = L D L^T``, which uses the symmetry) or ``"qr"``
        (``casadi.solve``). Measured (bench/bench_dynamics.py, robot numbers as constants): LDL
        has a quarter to a third fewer operations on UR5, Panda and KR5 arc, 1.4-1.7x faster.

    Returns
    -------
    casadi.SX
        Joint accelerations [rad/s^2 or m/s^2], (n,).

    Raises
    ------
    ValueError
        For another ``solver``.
    """
    if solver not in ("qr", "ldl"):
        raise ValueError(f"forward dynamics: solver {solver!r}, expected 'qr' or 'ldl'")
    params = split_dynamic_parameters(p_dyn, n)
    chain = symbolic_chain(n, q, params.p_kin)
    M = chain_mass_matrix(chain, params)
    bias = chain_rnea(chain, params, qd, ca.DM.zeros(chain.n), with_gravity=True)
    friction = _friction_expression(qd, params)
    J = chain_jacobian(chain)
    rhs = tau + J.T @ f_ext + tau_d - bias - friction
    return ca.solve(M, rhs) if solver == "qr" else solve_spd(M, rhs)


def _friction_expression(qd: ca.SX, params: InertialParameters) -> ca.SX:
    return params.viscous * qd + params.coulomb * ca.tanh(qd / COULOMB_SMOOTHING)


def dynamics_functions(n: object) -> Dynamics:
    """Build (once per structure) the dynamics functions of a serial arm.

    Parameters
    ----------
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: the DH arm of ``n`` joints).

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
    return _dynamics_functions(as_structure(n))


@cache
def _dynamics_functions(structure: ChainStructure) -> Dynamics:
    n = structure.n
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    qdd = ca.SX.sym("qdd", n)
    tau = ca.SX.sym("tau", n)
    f_ext = ca.SX.sym("f_ext", 6)
    tau_d = ca.SX.sym("tau_d", n)
    p_dyn = ca.SX.sym("p_dyn", structure.n_dynamic_parameters)
    params = split_dynamic_parameters(p_dyn, structure)
    chain = symbolic_chain(structure, q, params.p_kin)

    M = chain_mass_matrix(chain, params)
    cqd = chain_rnea(chain, params, qd, ca.DM.zeros(n), with_gravity=False)
    G = chain_rnea(chain, params, ca.DM.zeros(n), ca.DM.zeros(n), with_gravity=True)
    friction = _friction_expression(qd, params)
    # Christoffel symbols: C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) qd_i
    dM = [ca.jacobian(M[:, j], q) for j in range(n)]  # dM[j][k, i] = dM_kj / dq_i
    C = ca.SX.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = 0.5 * sum(
                (dM[j][k, i] + dM[i][k, j] - dM[j][i, k]) * qd[i] for i in range(n)
            )
    qdd_expr = forward_dynamics_expression(q, qd, tau, f_ext, tau_d, p_dyn, structure)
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


def embed_parameters(fn: ca.Function, p: object, name: str | None = None) -> ca.Function:
    """``fn`` with its last input (``p_dyn`` or ``p_kin``) fixed to the numbers ``p``.

    The function is evaluated on symbols for its other inputs and on the constants ``p``, so
    CasADi folds the constants into the expression graph (products with zero vanish, sums of
    constants are computed): the result has fewer operations than ``fn`` and its generated C
    embeds the robot (no parameter input).

    Parameters
    ----------
    fn : casadi.Function
        An SX function whose last input is the parameter vector.
    p : numpy.ndarray
        The parameter values (``robot.dynamic_parameters()`` or ``kinematic_parameters()``).
    name : str or None, optional
        The new function's name; None (default) keeps ``fn``'s name.

    Returns
    -------
    casadi.Function
        The inputs of ``fn`` but the last, the same outputs.

    Examples
    --------
    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from plant.dynamics import dynamics_functions, embed_parameters
    >>> robot = load_robot("planar2")
    >>> M = dynamics_functions(robot).mass_matrix
    >>> M_robot = embed_parameters(M, robot.dynamic_parameters(), "planar2_mass_matrix")
    >>> q = np.array([0.3, 0.5])
    >>> M_q = np.array(M(q, robot.dynamic_parameters()))
    >>> bool(np.allclose(np.array(M_robot(q)), M_q, rtol=1e-14))
    True
    """
    import numpy as np

    n_in = fn.n_in()
    symbols = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(n_in - 1)]
    constants = ca.SX(ca.DM(np.asarray(p, dtype=float).reshape(-1, 1)))
    outputs = fn.call([*symbols, constants])
    return ca.Function(name or fn.name(), symbols, outputs,
                       [fn.name_in(i) for i in range(n_in - 1)],
                       [fn.name_out(i) for i in range(fn.n_out())])
