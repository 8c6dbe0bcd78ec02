"""Human arm model of Liu et al. (2025), eq. 2, one independent model per task-space axis.

    K_h * df/dt + K_f * f = K_c * (x_d - x)

``f`` is the force the human applies on the end effector [N], ``x_d`` the position the human
intends [m], ``x`` the end-effector position [m]. ``K_h`` [s·N/N = s], ``K_f`` [-] and ``K_c``
[N/m] are the human's constants. All arguments may be vectors of equal length (one entry per axis).
"""

from __future__ import annotations

from functools import cache

import casadi as ca


@cache
def human_force_rate_function(n_axes: int = 3) -> ca.Function:
    """CasADi function ``fdot = human_force_rate(f, x_d, x, K_h, K_f, K_c)`` for ``n_axes`` axes.

    ``fdot = (K_c (x_d - x) - K_f f) / K_h`` elementwise, eq. 2 solved for ``df/dt``.

    Parameters
    ----------
    n_axes : int, optional
        Number of independent task-space axes (default 3: x, y, z).

    Returns
    -------
    casadi.Function
        Inputs ``f`` [N], ``x_d`` [m], ``x`` [m], ``K_h`` [s], ``K_f`` [-], ``K_c`` [N/m], each of
        length ``n_axes``; output ``fdot`` [N/s]. Built once per ``n_axes``.

    Examples
    --------
    At rest (f = 0) 1 cm short of the intended position, a human with K_c = 500 N/m and
    K_h = 0.2 s starts pushing at K_c (x_d - x) / K_h = 25 N/s:

    >>> from plant.human import human_force_rate_function
    >>> fdot = human_force_rate_function(1)(0.0, 0.01, 0.0, 0.2, 1.0, 500.0)
    >>> round(float(fdot), 9)
    25.0
    """
    f = ca.SX.sym("f", n_axes)
    x_d = ca.SX.sym("x_d", n_axes)
    x = ca.SX.sym("x", n_axes)
    K_h = ca.SX.sym("K_h", n_axes)
    K_f = ca.SX.sym("K_f", n_axes)
    K_c = ca.SX.sym("K_c", n_axes)
    fdot = (K_c * (x_d - x) - K_f * f) / K_h
    return ca.Function(
        "human_force_rate",
        [f, x_d, x, K_h, K_f, K_c],
        [fdot],
        ["f", "x_d", "x", "K_h", "K_f", "K_c"],
        ["fdot"],
    )
