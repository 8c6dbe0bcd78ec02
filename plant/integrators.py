"""Fixed-step integration as one CasADi function, so a whole communication step is one call."""

from __future__ import annotations

import casadi as ca


def rk4_step_function(ode: ca.Function, substeps: int = 1, name: str = "step") -> ca.Function:
    """``step(x, u, p, h) -> x_next``: classical RK4 with ``substeps`` equal substeps.

    ``u`` and ``p`` are held constant over the step (zero-order hold, as at an FMI communication
    point). The local error of one substep of length ``h/substeps`` is fifth order in it.

    Parameters
    ----------
    ode : casadi.Function
        ``ode(x, u, p) -> xdot``, exactly three inputs (column vectors; ``u`` and ``p`` may have
        size 0) and the state derivative as its first output.
    substeps : int, optional
        RK4 substeps per call (default 1), at least 1.
    name : str, optional
        Name of the returned function (default ``"step"``).

    Returns
    -------
    casadi.Function
        ``step(x, u, p, h) -> x_next`` with ``h`` the step length in the time unit of ``ode``
        (seconds throughout robocosim).

    Raises
    ------
    ValueError
        When ``substeps`` is below 1.

    Examples
    --------
    On ``ẋ = -x`` one step of ``h`` should multiply ``x`` by ``exp(-h)``; RK4 gives the Taylor
    polynomial of degree 4, ``1 - h + h²/2 - h³/6 + h⁴/24``:

    >>> import casadi as ca
    >>> import numpy as np
    >>> from plant.integrators import rk4_step_function
    >>> x, u, p = ca.SX.sym("x"), ca.SX.sym("u", 0), ca.SX.sym("p", 0)
    >>> step = rk4_step_function(ca.Function("decay", [x, u, p], [-x]))
    >>> h = 0.1
    >>> x1 = float(step(1.0, [], [], h))
    >>> round(x1, 12), round(1 - h + h**2 / 2 - h**3 / 6 + h**4 / 24, 12)
    (0.9048375, 0.9048375)
    >>> bool(abs(x1 - np.exp(-h)) < h**5 / 120)  # the local error: the next Taylor term
    True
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
