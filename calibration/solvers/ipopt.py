"""IPOPT through ``casadi.nlpsol`` on the same residual (cost ``1/2 ||r||^2``, exact Hessian).

Tolerances are relative: IPOPT's ``tol`` applies to its scaled NLP error, and the result is
judged afterwards by the first-order test of the least-squares problem itself,
``max_j |g_j| / ||J_j|| <= gtol * ||r||`` (the gradient ``g = J^T r`` per column, relative to the
residual size, unit free). ``converged`` is True when IPOPT reports success or when that test
holds at the point where it stopped (IPOPT can stop with "Search_Direction_Becomes_Too_Small" or
at its iteration limit *at* a minimum); the message says which, with IPOPT's own status.

Examples
--------
The Rosenbrock function as a least squares, ``r = [1 - x, 10 (y - x^2)]``: its minimum is
``(1, 1)`` with zero cost.

>>> import casadi as ca, numpy as np
>>> from calibration.problem import LeastSquaresProblem
>>> x = ca.SX.sym("x", 2)
>>> r = ca.vertcat(1 - x[0], 10 * (x[1] - x[0] ** 2))
>>> problem = LeastSquaresProblem(x, ca.SX.sym("d", 0), r, np.zeros(0), ["x", "y"])
>>> sol = solve_ipopt(problem, np.array([-1.2, 1.0]))
>>> sol.converged, np.round(sol.x, 6).tolist(), relative_gradient(problem, sol.x) < 1e-6
(True, [1.0, 1.0], True)
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from calibration.problem import LeastSquaresProblem, SolverResult

_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def relative_gradient(problem: LeastSquaresProblem, x: np.ndarray) -> float:
    """The first-order test of the least squares, ``max_j |(J^T r)_j| / (||J_j|| ||r||)``.

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The problem (one residual-and-Jacobian evaluation is counted).
    x : numpy.ndarray
        Point, shape (nx,).

    Returns
    -------
    float
        0 at a stationary point, at most 1 (Cauchy-Schwarz); unit free. 0 when there are no
        unknowns.
    """
    r, J = problem.residual_jacobian(x)
    g = J.T @ r
    scale = np.linalg.norm(J, axis=0) * max(float(np.linalg.norm(r)), 1e-300)
    return float(np.max(np.abs(g) / np.maximum(scale, 1e-300))) if g.size else 0.0


def solve_ipopt(
    problem: LeastSquaresProblem,
    x0: np.ndarray,
    lbx: np.ndarray | None = None,
    ubx: np.ndarray | None = None,
    max_iterations: int = 200,
    tol: float = 1e-10,
    gtol: float = 1e-6,
) -> SolverResult:
    """Solve with IPOPT; optional bounds ``lbx``/``ubx``. History: the objective per iteration.

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The problem; the time of building the ``nlpsol`` solver is added to its
        ``build_seconds``.
    x0 : numpy.ndarray
        Start, shape (nx,).
    lbx, ubx : numpy.ndarray or None, optional
        Lower and upper bounds on the unknowns, shape (nx,) (default ``None``: unbounded).
    max_iterations : int, optional
        IPOPT's ``max_iter`` (default 200).
    tol : float, optional
        IPOPT's (scaled, relative) tolerance (default 1e-10; ``acceptable_tol`` is
        ``max(tol, 1e-8)``).
    gtol : float, optional
        Bound on :func:`relative_gradient` that also counts as converged (module docstring;
        default 1e-6).

    Returns
    -------
    calibration.problem.SolverResult
        ``method = "ipopt"``; ``history_cost`` is IPOPT's objective per iteration,
        ``history_x`` the solution only, ``seconds`` the solve without the build.
    """
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.max_iter": max_iterations,
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": max(tol, 1e-8),
        "ipopt.sb": "yes",
    }
    t0 = time.perf_counter()
    solver = ca.nlpsol("calibration_ipopt", "ipopt", problem.nlp(), opts)
    build = time.perf_counter() - t0
    args = {"x0": np.asarray(x0, dtype=float), "p": problem.data}
    if lbx is not None:
        args["lbx"] = lbx
    if ubx is not None:
        args["ubx"] = ubx
    t1 = time.perf_counter()
    sol = solver(**args)
    seconds = time.perf_counter() - t1
    stats = solver.stats()
    obj = [float(v) for v in stats.get("iterations", {}).get("obj", [])]
    x = np.asarray(sol["x"]).ravel()
    problem.build_seconds += build
    status = str(stats.get("return_status", ""))
    rg = relative_gradient(problem, x)
    if status in _SUCCESS:
        converged, message = True, f"converged to tolerance (IPOPT: {status})"
    elif rg <= gtol:
        converged = True
        message = (
            f"converged to tolerance: relative gradient {rg:.2g} <= {gtol:g} "
            f"(IPOPT stopped with {status} at the minimum)"
        )
    else:
        converged = False
        message = f"stopped: IPOPT {status}, relative gradient {rg:.2g} > {gtol:g}"
    return SolverResult(
        method="ipopt",
        x=x,
        cost=float(sol["f"]),
        iterations=int(stats.get("iter_count", len(obj))),
        evaluations=int(stats.get("n_call_nlp_f", 0) or len(obj)),
        seconds=seconds,
        converged=converged,
        message=message,
        history_cost=obj,
        history_x=[x],
        history_evaluations=[],
    )
