"""Fixed-step integration as one CasADi function, so a whole communication step is one call."""

from __future__ import annotations

import casadi as ca


def rk4_step_function(ode: ca.Function, substeps: int = 1, name: str = "step") -> ca.Function:
    """``step(x, u, p, h) -> x_next``: classical RK4 with ``substeps`` equal substeps.

    ``ode(x, u, p) -> xdot`` must have three inputs; ``u`` and ``p`` are held constant over the
    step (zero-order hold, as at an FMI communication point).
    """
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    x = ca.SX.sym("x", ode.size1_in(0))
    u = ca.SX.sym("u", ode.size1_in(1))
    p = ca.SX.sym("p", ode.size1_in(2))
    h = ca.SX.sym("h")
    dt = h / substeps
    xk = x
    for _ in range(substeps):
        k1 = ode(xk, u, p)
        k2 = ode(xk + dt / 2 * k1, u, p)
        k3 = ode(xk + dt / 2 * k2, u, p)
        k4 = ode(xk + dt * k3, u, p)
        xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(name, [x, u, p, h], [xk], ["x", "u", "p", "h"], ["x_next"])
