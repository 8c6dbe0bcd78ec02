"""IPOPT through ``casadi.nlpsol`` on the same residual (cost ``1/2 ||r||^2``, exact Hessian)."""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from calibration.problem import LeastSquaresProblem, SolverResult


def solve_ipopt(
    problem: LeastSquaresProblem,
    x0: np.ndarray,
    lbx: np.ndarray | None = None,
    ubx: np.ndarray | None = None,
    max_iterations: int = 200,
    tol: float = 1e-14,
) -> SolverResult:
    """Solve with IPOPT; optional bounds ``lbx``/``ubx``. History: the objective per iteration."""
    opts = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.max_iter": max_iterations,
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": tol,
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
    return SolverResult(
        method="ipopt",
        x=x,
        cost=float(sol["f"]),
        iterations=int(stats.get("iter_count", len(obj))),
        evaluations=int(stats.get("n_call_nlp_f", 0) or len(obj)),
        seconds=seconds,
        converged=bool(stats.get("success", False)),
        message=str(stats.get("return_status", "")),
        history_cost=obj,
        history_x=[x],
        history_evaluations=[],
    )
