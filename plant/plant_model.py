"""The robot plant as a state-space model: ``x = [q; qd]``, ``u = [tau(n); f_ext(6); tau_d(n)]``,
``p = p_dyn`` (see :mod:`plant.dynamics`), and its fixed-step communication-step function."""

from __future__ import annotations

from functools import cache

import casadi as ca

from plant.dynamics import forward_dynamics_expression
from plant.integrators import rk4_step_function
from plant.robot import n_dynamic_parameters


def input_size(n: int) -> int:
    """Length of the plant input vector ``u = [tau; f_ext; tau_d]``."""
    return 2 * n + 6


@cache
def plant_ode_function(n: int) -> ca.Function:
    """``plant_ode(x, u, p) -> xdot`` with ``xdot = [qd; qdd]``."""
    x = ca.SX.sym("x", 2 * n)
    u = ca.SX.sym("u", input_size(n))
    p = ca.SX.sym("p", n_dynamic_parameters(n))
    q, qd = x[:n], x[n:]
    tau, f_ext, tau_d = u[:n], u[n : n + 6], u[n + 6 :]
    qdd = forward_dynamics_expression(q, qd, tau, f_ext, tau_d, p, n)
    return ca.Function("plant_ode", [x, u, p], [ca.vertcat(qd, qdd)], ["x", "u", "p"], ["xdot"])


@cache
def plant_step_function(n: int, substeps: int = 1) -> ca.Function:
    """``plant_step(x, u, p, h) -> x_next``: RK4 over one communication step ``h`` [s]."""
    return rk4_step_function(plant_ode_function(n), substeps, name="plant_step")
