"""Human arm model of seed 002 (eq. 2), one independent model per task-space axis.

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
    """CasADi function ``fdot = human_force_rate(f, x_d, x, K_h, K_f, K_c)`` for ``n_axes`` axes."""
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
