"""Levenberg–Marquardt (Gauss–Newton with adaptive damping) with the exact CasADi Jacobian.

Step: minimise ``||J dx + r||^2 + lam ||D dx||^2`` with ``D = diag(sqrt(diag(J^T J)))``
(Marquardt's scale invariance: metres and radians are treated alike), solved as a stacked least-
squares system (no normal equations, so the condition number is not squared). Damping update of
Nielsen (1999): on success ``lam *= max(1/3, 1 - (2 rho - 1)^3)``, on failure
``lam *= nu, nu *= 2``. A step is accepted only if it lowers the cost.

Examples
--------
A linear least squares has the closed-form answer ``x = (A^T A)^-1 A^T b``; LM finds it (the
line through (0, 1), (1, 2), (2, 2): intercept 7/6, slope 1/2):

>>> import casadi as ca, numpy as np
>>> from calibration.problem import LeastSquaresProblem
>>> A = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, 2.0]])
>>> b = np.array([1.0, 2.0, 2.0])
>>> x, d = ca.SX.sym("x", 2), ca.SX.sym("b", 3)
>>> problem = LeastSquaresProblem(x, d, ca.DM(A) @ x - d, b, ["intercept", "slope"])
>>> sol = solve_lm(problem, np.zeros(2))
>>> sol.converged, np.round(sol.x, 9).tolist(), np.round(np.linalg.lstsq(A, b)[0], 9).tolist()
(True, [1.166666667, 0.5], [1.166666667, 0.5])
"""

from __future__ import annotations

import time

import numpy as np

from calibration.problem import LeastSquaresProblem, SolverResult


def solve_lm(
    problem: LeastSquaresProblem,
    x0: np.ndarray,
    max_iterations: int = 100,
    lam0: float = 1e-3,
    gtol: float = 1e-12,
    xtol: float = 1e-12,
    ftol: float = 1e-15,
) -> SolverResult:
    """Minimise ``1/2 ||r(x)||^2`` from ``x0``; stops on gradient, step or cost tolerance.

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The residual and its exact Jacobian.
    x0 : numpy.ndarray
        Start, shape (nx,), in the units of the unknowns.
    max_iterations : int, optional
        Accepted steps at most (default 100).
    lam0 : float, optional
        Initial damping ``lam`` (default 1e-3; relative, the columns are scaled by ``D``).
    gtol : float, optional
        Gradient tolerance: stop when ``max_j |g_j| / D_j <= gtol * max(1, ||r||)``
        (default 1e-12).
    xtol : float, optional
        Step tolerance: stop when ``||dx|| <= xtol (||x|| + xtol)`` (default 1e-12).
    ftol : float, optional
        Cost tolerance: stop when the cost falls by at most ``ftol`` times itself
        (default 1e-15).

    Returns
    -------
    calibration.problem.SolverResult
        ``method = "lm"``; ``converged`` is True when a tolerance was reached or no step could
        lower the cost (a minimum to machine precision), False at ``max_iterations``. The
        histories hold the start and every accepted step.
    """
    t0 = time.perf_counter()
    ev0 = problem.evaluations
    x = np.array(x0, dtype=float).ravel()
    r, J = problem.residual_jacobian(x)
    cost = 0.5 * float(r @ r)
    lam, nu = lam0, 2.0
    hist_c, hist_x, hist_e = [cost], [x.copy()], [problem.evaluations - ev0]
    message, converged = "maximum iterations reached", False
    for _ in range(1, max_iterations + 1):
        g = J.T @ r
        scale = np.sqrt(np.maximum(np.einsum("ij,ij->j", J, J), 1e-300))
        if np.max(np.abs(g) / scale) <= gtol * max(1.0, np.sqrt(2 * cost)):
            message, converged = "gradient tolerance reached", True
            break
        accepted = False
        while not accepted:
            A = np.vstack([J / scale, np.sqrt(lam) * np.eye(problem.nx)])
            b = np.concatenate([-r, np.zeros(problem.nx)])
            dz = np.linalg.lstsq(A, b, rcond=None)[0]
            dx = dz / scale
            x_new = x + dx
            r_new, J_new = problem.residual_jacobian(x_new)
            cost_new = 0.5 * float(r_new @ r_new)
            predicted = -(g @ dx) - 0.5 * float(np.sum((J @ dx) ** 2))
            rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
            if rho > 0:
                accepted = True
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
            else:
                lam *= nu
                nu *= 2.0
                if lam > 1e16:
                    break
        if not accepted:
            message, converged = "no decrease possible (at a minimum to machine precision)", True
            break
        small_step = np.linalg.norm(dx) <= xtol * (np.linalg.norm(x) + xtol)
        small_cost = cost - cost_new <= ftol * max(cost, 1e-300)
        x, r, J, cost = x_new, r_new, J_new, cost_new
        hist_c.append(cost)
        hist_x.append(x.copy())
        hist_e.append(problem.evaluations - ev0)
        if small_step or small_cost:
            message, converged = "step or cost tolerance reached", True
            break
    return SolverResult(
        method="lm",
        x=x,
        cost=cost,
        iterations=len(hist_c) - 1,
        evaluations=problem.evaluations - ev0,
        seconds=time.perf_counter() - t0,
        converged=converged,
        message=message,
        history_cost=hist_c,
        history_x=hist_x,
        history_evaluations=hist_e,
    )
