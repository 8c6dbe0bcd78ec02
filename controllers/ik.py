"""Damped least-squares (DLS) resolved-rate inverse kinematics, position only (3 of 6 DOF).

Turns the outer loop's Cartesian reference ``(x_r [m], v_r [m/s], a_r [m/s²])`` (world frame, tool
point) into the joint reference ``(q_r [rad], q̇_r [rad/s], q̈_r [rad/s²])`` with the *controller's*
kinematic model (``p_kin``, see :mod:`plant.kinematics`). The rate law (closed-loop IK)::

    q̇ = J# (v + K (x - p(q))) + (I - J# J) z(q),     J# = Jᵀ (J Jᵀ + λ² I)⁻¹
    z(q) = -k_null (q - q_rest) - k_limit (max(0, q - q_hi) - max(0, q_lo - q))

with ``J`` the 3×n linear rows of the geometric Jacobian, ``λ`` [m] the damping, ``K`` [1/s] the
position-error gain, ``z`` a null-space velocity [rad/s] pulling toward the rest posture
``q_rest`` and pushing out of the margin bands near the joint limits (``q_hi = q_max - margin``,
``q_lo = q_min + margin``). The DLS null-space projector ``I - J# J`` is not exact; the resulting
static position bias is ``≈ λ² (J Jᵀ)⁻¹ J z / K`` (µm for the defaults).

Joint limits are respected strictly: after every integration substep ``q`` is clamped to
``[q_min, q_max]``, and a joint at a limit gets zero reference velocity/acceleration outward.

Integration over a communication step ``h``: the inputs are held (sampled at ``t_k``) and define
the Cartesian reference inside the step as its Taylor polynomial ``x(τ) = x_r + v_r τ + a_r τ²/2``,
``v(τ) = v_r + a_r τ``; the law is integrated with :func:`plant.integrators.rk4_step_function`
(state ``[q; τ]``, ``τ̇ = 1``) over ``substeps`` substeps. Given the derivative of the
acceleration input, ``j_r = ȧ_r`` [m/s³] (an FMI input derivative: the acceleration extrapolated
over the step as ``a_r + j_r τ``), the polynomial is the integral of that ramp,
``x(τ) = x_r + v_r τ + a_r τ²/2 + j_r τ³/6``, ``v(τ) = v_r + a_r τ + j_r τ²/2``
(``ik_ode_function(n, jerk=True)``); the derivatives of ``x_r`` and ``v_r`` are ``v_r`` and
``a_r`` themselves, already in it.

``q̈_r`` is the exact time derivative of the DLS law along the reference,
``q̈ = ∂q̇/∂q · q̇ + ∂q̇/∂x · v_r + ∂q̇/∂v · a_r``, taken by CasADi (forward mode) from the same
expression: no finite difference, hence no filter lag and no noise amplification. It is
consistent with the integrated ``q_r`` up to the CLIK correction (a filtered difference of the
sampled ``q̇_r`` would lag by half a step and amplify the reference's jumps at communication
points).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from controllers import defaults
from plant.integrators import rk4_step_function
from plant.kinematics import jacobian_function, position_function
from plant.robot import Robot
from plant.structure import as_structure

#: Scalar IK settings, in the order they are packed at the head of the parameter vector.
IK_SCALARS = ("damping", "gain", "k_null", "k_limit", "margin")


def n_ik_parameters(n: int) -> int:
    """Length of the packed IK parameter vector: scalars, then ``q_rest, q_min, q_max`` (n each).

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).

    Returns
    -------
    int
        ``len(IK_SCALARS) + 3 n`` (5 + 3n).
    """
    return len(IK_SCALARS) + 3 * n


@dataclass(frozen=True, eq=False)
class IkParameters:
    """Settings of the IK rate law (module docstring); defaults :data:`controllers.defaults.IK`.

    Parameters
    ----------
    damping : float, optional
        DLS damping λ [m], > 0 (default 0.01 m).
    gain : float, optional
        Position-error gain K [1/s], > 0 (default 20 /s).
    k_null : float, optional
        Null-space pull toward ``q_rest`` [1/s], >= 0 (default 1 /s).
    k_limit : float, optional
        Push out of the margin bands near the limits [1/s], >= 0 (default 10 /s).
    margin : float, optional
        Width of those bands [rad], >= 0 (default 0.1 rad).
    q_rest : numpy.ndarray or None, optional
        Rest posture [rad], (n,); None (default) is the mid-range of the joint limits.
    substeps : int, optional
        RK4 substeps per communication step, >= 1 (default 2).

    Raises
    ------
    ValueError
        When a setting is not finite or out of its range (the message names it).
    """

    damping: float = defaults.IK["damping"]
    gain: float = defaults.IK["gain"]
    k_null: float = defaults.IK["k_null"]
    k_limit: float = defaults.IK["k_limit"]
    margin: float = defaults.IK["margin"]
    q_rest: np.ndarray | None = None
    substeps: int = defaults.IK["substeps"]

    def __post_init__(self) -> None:
        for name in IK_SCALARS:
            value = getattr(self, name)
            ok = np.isfinite(value) and (value > 0 if name in ("damping", "gain") else value >= 0)
            if not ok:
                need = "> 0" if name in ("damping", "gain") else ">= 0"
                raise ValueError(f"IK parameter {name} = {value!r}: expected a finite value {need}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"IK parameter substeps = {self.substeps!r}: expected an integer >= 1")
        if self.q_rest is not None:
            q_rest = np.array(self.q_rest, dtype=float).ravel()
            q_rest.flags.writeable = False
            object.__setattr__(self, "q_rest", q_rest)

    def packed(self, robot: Robot) -> np.ndarray:
        """The packed parameter vector for ``robot`` (its joint limits and rest posture).

        Parameters
        ----------
        robot : Robot
            The controller's robot model (its joint limits).

        Returns
        -------
        numpy.ndarray
            ``[damping, gain, k_null, k_limit, margin, q_rest (n), q_min (n), q_max (n)]``
            (:func:`n_ik_parameters` entries) [m, 1/s, 1/s, 1/s, rad, rad...].

        Raises
        ------
        ValueError
            When ``q_rest`` does not have ``robot.n`` entries or the margin leaves no free range
            between the limits of a joint.
        """
        lo, hi = np.asarray(robot.joint_min, float), np.asarray(robot.joint_max, float)
        q_rest = (lo + hi) / 2 if self.q_rest is None else self.q_rest
        if q_rest.shape != (robot.n,):
            raise ValueError(
                f"IK parameter q_rest has {q_rest.size} entries, robot {robot.name!r} has "
                f"{robot.n} joints"
            )
        if np.any(hi - lo <= 2 * self.margin):
            raise ValueError(
                f"IK parameter margin = {self.margin} rad leaves no free range between the joint "
                f"limits of robot {robot.name!r}"
            )
        scalars = [float(getattr(self, name)) for name in IK_SCALARS]
        return np.concatenate([scalars, q_rest, lo, hi])


def _split(p_ik: ca.SX, n: int):
    k = len(IK_SCALARS)
    scalars = [p_ik[i] for i in range(k)]
    return scalars, p_ik[k : k + n], p_ik[k + n : k + 2 * n], p_ik[k + 2 * n : k + 3 * n]


def rate_expression(q: ca.SX, x: ca.SX, v: ca.SX, p_kin: ca.SX, p_ik: ca.SX, n: object) -> ca.SX:
    """The DLS resolved-rate law ``q̇(q, x, v)`` of the module docstring (limits not applied).

    Parameters
    ----------
    q : casadi.SX
        Joint angles [rad], (n,).
    x : casadi.SX
        Cartesian reference position of the tool point, world frame [m], (3,).
    v : casadi.SX
        Cartesian reference velocity [m/s], (3,).
    p_kin : casadi.SX
        The controller's packed kinematic parameters (5n + 12).
    p_ik : casadi.SX
        Packed IK parameters (:meth:`IkParameters.packed`).
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).

    Returns
    -------
    casadi.SX
        ``q̇`` [rad/s], (n,).
    """
    chain = as_structure(n)
    n = chain.n
    (damping, gain, k_null, k_limit, margin), q_rest, q_min, q_max = _split(p_ik, n)
    J = jacobian_function(chain)(q, p_kin)[0:3, :]
    p = position_function(chain)(q, p_kin)
    J_sharp = J.T @ ca.solve(J @ J.T + damping**2 * ca.SX.eye(3), ca.SX.eye(3))
    z = -k_null * (q - q_rest) - k_limit * (
        ca.fmax(0, q - (q_max - margin)) - ca.fmax(0, (q_min + margin) - q)
    )
    return J_sharp @ (v + gain * (x - p)) + (ca.SX.eye(n) - J_sharp @ J) @ z


def _outward_mask(q: ca.SX, qd: ca.SX, q_min: ca.SX, q_max: ca.SX) -> ca.SX:
    """1 where a joint may move (not pushing out of a limit it sits on), else 0."""
    blocked = ca.logic_or(ca.logic_and(q >= q_max, qd > 0), ca.logic_and(q <= q_min, qd < 0))
    return 1 - blocked


@cache
def ik_ode_function(n: object, jerk: bool = False) -> ca.Function:
    """``ik_ode(x=[q; τ], u=[x_r; v_r; a_r], p=[p_kin; p_ik]) -> [q̇; 1]`` (Taylor reference).

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).
    jerk : bool, optional
        ``True``: ``u = [x_r; v_r; a_r; j_r]`` (12), the reference polynomial one degree
        higher with the acceleration's derivative ``j_r`` [m/s³] (module docstring); default
        ``False`` (9 inputs, the acceleration held).

    Returns
    -------
    casadi.Function
        The ODE for :func:`plant.integrators.rk4_step_function`: ``q`` [rad], ``τ`` [s] since
        ``t_k``; the reference at ``τ`` is the Taylor polynomial of the module docstring and
        outward motion at a limit is zeroed.
    """
    chain = as_structure(n)
    n, nk = chain.n, chain.n_kinematic_parameters
    xs = ca.SX.sym("x", n + 1)
    u = ca.SX.sym("u", 12 if jerk else 9)
    p = ca.SX.sym("p", nk + n_ik_parameters(n))
    q, tau = xs[:n], xs[n]
    x_r, v_r, a_r = u[0:3], u[3:6], u[6:9]
    x = x_r + v_r * tau + a_r * tau**2 / 2
    v = v_r + a_r * tau
    if jerk:
        x = x + u[9:12] * tau**3 / 6
        v = v + u[9:12] * tau**2 / 2
    qd = rate_expression(q, x, v, p[:nk], p[nk:], chain)
    _, _, q_min, q_max = _split(p[nk:], n)
    qd = qd * _outward_mask(q, qd, q_min, q_max)
    return ca.Function("ik_ode", [xs, u, p], [ca.vertcat(qd, 1)], ["x", "u", "p"], ["xdot"])


@cache
def ik_reference_function(n: object) -> ca.Function:
    """``ik_reference(q, x_r, v_r, a_r, p_kin, p_ik) -> (qd_r, qdd_r)``: the law at ``t_k`` and its
    exact time derivative (CasADi forward mode), outward motion at a limit zeroed.

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).

    Returns
    -------
    casadi.Function
        Inputs ``q`` [rad], ``x_r`` [m], ``v_r`` [m/s], ``a_r`` [m/s²], ``p_kin``, ``p_ik``;
        outputs ``qd_r`` [rad/s] and ``qdd_r`` [rad/s²], (n,) each.
    """
    chain = as_structure(n)
    n, nk = chain.n, chain.n_kinematic_parameters
    q, x, v, a = ca.SX.sym("q", n), ca.SX.sym("x_r", 3), ca.SX.sym("v_r", 3), ca.SX.sym("a_r", 3)
    p_kin, p_ik = ca.SX.sym("p_kin", nk), ca.SX.sym("p_ik", n_ik_parameters(n))
    _, _, q_min, q_max = _split(p_ik, n)
    qd = rate_expression(q, x, v, p_kin, p_ik, chain)
    qdd = ca.jtimes(qd, q, qd) + ca.jtimes(qd, x, v) + ca.jtimes(qd, v, a)
    mask = _outward_mask(q, qd, q_min, q_max)
    return ca.Function(
        "ik_reference",
        [q, x, v, a, p_kin, p_ik],
        [qd * mask, qdd * mask],
        ["q", "x_r", "v_r", "a_r", "p_kin", "p_ik"],
        ["qd_r", "qdd_r"],
    )


def ik_expressions(
    q_ik, x_r, v_r, a_r, p_kin, p_ik, h, n: object, substeps: int, j_r=None
) -> tuple:
    """Symbolic ``(q_r, qd_r, qdd_r, q_ik_next)`` of one IK step from the state ``q_ik``.

    Parameters
    ----------
    q_ik : casadi.SX
        IK state at ``t_k`` [rad], (n,).
    x_r : casadi.SX
        Cartesian reference position at ``t_k``, world frame [m], (3,).
    v_r : casadi.SX
        Reference velocity [m/s], (3,).
    a_r : casadi.SX
        Reference acceleration [m/s²], (3,).
    p_kin : casadi.SX
        The controller's packed kinematic parameters (5n + 12).
    p_ik : casadi.SX
        Packed IK parameters (:meth:`IkParameters.packed`).
    h : casadi.SX
        Communication step [s].
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).
    substeps : int
        RK4 substeps over ``h``; ``q`` is clamped to the limits after each.
    j_r : casadi.SX or None, optional
        Derivative of ``a_r`` [m/s³], (3,): the integrated reference then follows the
        extrapolated acceleration ``a_r + j_r τ`` (:func:`ik_ode_function` with ``jerk``);
        default ``None``: ``a_r`` held.

    Returns
    -------
    tuple of casadi.SX
        ``q_r = q_ik`` [rad], ``qd_r`` [rad/s], ``qdd_r`` [rad/s²] at ``t_k`` and ``q_ik_next``
        [rad] at ``t_k + h``.
    """
    chain = as_structure(n)
    n = chain.n
    _, _, q_min, q_max = _split(p_ik, n)
    qd_r, qdd_r = ik_reference_function(chain)(q_ik, x_r, v_r, a_r, p_kin, p_ik)
    jerk = j_r is not None
    step = rk4_step_function(ik_ode_function(chain, jerk), 1, name="ik_substep")
    xk = ca.vertcat(q_ik, 0)
    u = ca.vertcat(x_r, v_r, a_r, j_r) if jerk else ca.vertcat(x_r, v_r, a_r)
    p = ca.vertcat(p_kin, p_ik)
    for _ in range(substeps):
        xk = step(xk, u, p, h / substeps)
        xk = ca.vertcat(ca.fmin(ca.fmax(xk[:n], q_min), q_max), xk[n])
    return q_ik, qd_r, qdd_r, xk[:n]


@cache
def ik_function(n: object, substeps: int = 2) -> ca.Function:
    """``ik(q_ik, x_r, v_r, a_r, p_kin, p_ik, h) -> (q_r, qd_r, qdd_r, q_ik_next)``.

    ``q_ik`` [rad] is the IK state at ``t_k``; ``q_r = q_ik``; ``qd_r``, ``qdd_r`` the law and its
    derivative there; ``q_ik_next`` the state at ``t_k + h`` (RK4, ``substeps`` substeps, clamped).

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).
    substeps : int, optional
        RK4 substeps per step (default 2).

    Returns
    -------
    casadi.Function
        :func:`ik_expressions` as one function, ``h`` [s] an input. Built once per
        ``(n, substeps)``.
    """
    chain = as_structure(n)
    n, nk = chain.n, chain.n_kinematic_parameters
    q_ik = ca.SX.sym("q_ik", n)
    x_r, v_r, a_r = ca.SX.sym("x_r", 3), ca.SX.sym("v_r", 3), ca.SX.sym("a_r", 3)
    p_kin = ca.SX.sym("p_kin", nk)
    p_ik = ca.SX.sym("p_ik", n_ik_parameters(n))
    h = ca.SX.sym("h")
    outs = ik_expressions(q_ik, x_r, v_r, a_r, p_kin, p_ik, h, chain, substeps)
    return ca.Function(
        "ik",
        [q_ik, x_r, v_r, a_r, p_kin, p_ik, h],
        list(outs),
        ["q_ik", "x_r", "v_r", "a_r", "p_kin", "p_ik", "h"],
        ["q_r", "qd_r", "qdd_r", "q_ik_next"],
    )


class InverseKinematics:
    """Step-wise DLS IK for one robot model (numpy in, numpy out); state: ``q_ik`` [rad].

    Parameters
    ----------
    robot : Robot
        The controller's robot model (kinematics and joint limits).
    params : IkParameters or None, optional
        IK settings; None (default) is ``IkParameters()``.
    q0 : array_like or None, optional
        Initial state [rad], (n,), clamped to the limits; None (default) is the rest posture.

    Raises
    ------
    ValueError
        As :meth:`IkParameters.packed`.

    Examples
    --------
    The planar two-link arm (a = 1 m, 0.8 m) led to the point its forward kinematics gives at
    q = (30°, 60°) (a fixed reference, ``v_r = a_r = 0``) settles there, elbow up as it started:

    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from controllers.ik import InverseKinematics
    >>> ik = InverseKinematics(load_robot("planar2"), q0=[0.5, 0.5])
    >>> x = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6) + 0.8, 0.0])
    >>> for _ in range(100):  # 1 s at h = 10 ms; the gain is 20 /s
    ...     q_r, qd_r, qdd_r = ik.step(x, np.zeros(3), np.zeros(3), 0.01)
    >>> np.degrees(ik.q_ik).round(2).tolist()
    [30.0, 60.0]
    >>> bool(np.linalg.norm(ik.position(ik.q_ik) - x) < 1e-5)  # µm: the DLS bias
    True
    """

    def __init__(self, robot: Robot, params: IkParameters | None = None, q0=None) -> None:
        self.robot = robot
        self.params = params or IkParameters()
        self.p_kin = robot.kinematic_parameters()
        self.p_ik = self.params.packed(robot)
        self._fn = ik_function(robot.structure, self.params.substeps)
        q0 = self.p_ik[len(IK_SCALARS) : len(IK_SCALARS) + robot.n] if q0 is None else q0
        self.q_ik = np.clip(np.array(q0, dtype=float).ravel(), robot.joint_min, robot.joint_max)

    def step(self, x_r, v_r, a_r, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_r, qd_r, qdd_r)`` at the current state, then advance the state by ``h`` [s].

        The reference is held over the step as its Taylor polynomial (module docstring).

        Parameters
        ----------
        x_r : array_like
            Cartesian reference position of the tool point, world frame [m], (3,).
        v_r : array_like
            Reference velocity [m/s], (3,).
        a_r : array_like
            Reference acceleration [m/s²], (3,).
        h : float
            Communication step [s].

        Returns
        -------
        q_r : numpy.ndarray
            Joint reference [rad], (n,): the state before the step.
        qd_r : numpy.ndarray
            Joint reference velocity [rad/s], (n,).
        qdd_r : numpy.ndarray
            Joint reference acceleration [rad/s²], (n,).
        """
        out = self._fn(self.q_ik, x_r, v_r, a_r, self.p_kin, self.p_ik, h)
        q_r, qd_r, qdd_r, nxt = (np.asarray(o).ravel() for o in out)
        self.q_ik = nxt
        return q_r, qd_r, qdd_r

    def position(self, q) -> np.ndarray:
        """Tool position [m] of the controller's model at ``q``.

        Parameters
        ----------
        q : array_like
            Joint angles [rad], (n,).

        Returns
        -------
        numpy.ndarray
            Tool point in the world frame [m], (3,).
        """
        return np.asarray(position_function(self.robot.structure)(q, self.p_kin)).ravel()
