"""Solvers for :class:`calibration.problem.LeastSquaresProblem`: LM, IPOPT, PSO, LDPSO-BT."""

from calibration.solvers.ipopt import solve_ipopt
from calibration.solvers.lm import solve_lm
from calibration.solvers.swarm import LdpsoBtOptions, PsoOptions, solve_ldpso_bt, solve_pso

__all__ = [
    "LdpsoBtOptions",
    "PsoOptions",
    "solve_ipopt",
    "solve_ldpso_bt",
    "solve_lm",
    "solve_pso",
]
