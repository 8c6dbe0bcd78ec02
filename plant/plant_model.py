"""The robot plant as a state-space model: ``x = [q; qd]``, ``u = [tau(n); f_ext(6); tau_d(n)]``,
``p = p_dyn`` (see :mod:`plant.dynamics`), and its fixed-step communication-step function."""

from __future__ import annotations

from functools import cache

import casadi as ca

from plant.dynamics import forward_dynamics_expression
from plant.integrators import rk4_step_function
from plant.structure import ChainStructure, as_structure


def input_size(n: int) -> int:
    """Length of the plant input vector ``u = [tau; f_ext; tau_d]``.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    int
        ``2 n + 6``: joint torques (n), the tool wrench (6), joint disturbances (n).
    """
    return 2 * n + 6


def plant_ode_function(n: object) -> ca.Function:
    """``plant_ode(x, u, p) -> xdot`` with ``xdot = [qd; qdd]``.

    Parameters
    ----------
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (:func:`plant.structure.as_structure`; a joint count: DH).

    Returns
    -------
    casadi.Function
        ``x = [q (rad); qd (rad/s)]`` (2n), ``u = [tau (N m); f_ext (N, N m, world frame at the
        tool); tau_d (N m)]`` (:func:`input_size`), ``p = p_dyn``; ``xdot`` (2n) with ``qdd``
        [rad/s^2] from :func:`plant.dynamics.forward_dynamics_expression`. Built once per
        structure.
    """
    return _plant_ode_function(as_structure(n))


@cache
def _plant_ode_function(structure: ChainStructure) -> ca.Function:
    n = structure.n
    x = ca.SX.sym("x", 2 * n)
    u = ca.SX.sym("u", input_size(n))
    p = ca.SX.sym("p", structure.n_dynamic_parameters)
    q, qd = x[:n], x[n:]
    tau, f_ext, tau_d = u[:n], u[n : n + 6], u[n + 6 :]
    qdd = forward_dynamics_expression(q, qd, tau, f_ext, tau_d, p, structure)
    return ca.Function("plant_ode", [x, u, p], [ca.vertcat(qd, qdd)], ["x", "u", "p"], ["xdot"])


def plant_step_function(n: object, substeps: int = 1) -> ca.Function:
    """``plant_step(x, u, p, h) -> x_next``: RK4 over one communication step ``h`` [s].

    ``u`` and ``p`` are held over the step (:func:`plant.integrators.rk4_step_function`).

    Parameters
    ----------
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (:func:`plant.structure.as_structure`; a joint count: DH).
    substeps : int, optional
        RK4 substeps per communication step (default 1).

    Returns
    -------
    casadi.Function
        ``plant_step(x, u, p, h) -> x_next`` on the state and inputs of
        :func:`plant_ode_function`. Built once per ``(structure, substeps)``.

    Examples
    --------
    The planar two-link arm (vertical plane, no friction) held at rest by its gravity torque
    ``tau = G(q)`` stays at rest; one more N m on joint 1 accelerates it by ``M⁻¹ [1, 0]``:

    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from plant.dynamics import dynamics_functions
    >>> from plant.plant_model import input_size, plant_step_function
    >>> robot = load_robot("planar2")
    >>> p, q = robot.dynamic_parameters(), np.array([0.3, 0.5])
    >>> dyn = dynamics_functions(2)
    >>> x0 = np.concatenate([q, np.zeros(2)])
    >>> u = np.zeros(input_size(2))
    >>> u[:2] = np.asarray(dyn.gravity_vector(q, p)).ravel()
    >>> step = plant_step_function(2)
    >>> bool(np.allclose(np.asarray(step(x0, u, p, 0.01)).ravel(), x0, rtol=0, atol=1e-12))
    True
    >>> u[0] += 1.0
    >>> h = 1e-4
    >>> qd = np.asarray(step(x0, u, p, h)).ravel()[2:]
    >>> M = np.array(dyn.mass_matrix(q, p))
    >>> bool(np.allclose(qd / h, np.linalg.solve(M, [1.0, 0.0]), rtol=1e-3))
    True
    """
    return _plant_step_function(as_structure(n), int(substeps))


@cache
def _plant_step_function(structure: ChainStructure, substeps: int) -> ca.Function:
    return rk4_step_function(_plant_ode_function(structure), substeps, name="plant_step")
