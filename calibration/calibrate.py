"""The calibration pipeline: identifiability check, solve, calibrated robot, errors.

``calibrate(model, measurements, method)``:

1. identification Jacobian of all model parameters at the nominal, on the given poses;
   :func:`calibration.identifiability.analyse` picks the identifiable subset;
2. the same analysis on generic random poses gives what the model *can* identify; if the given
   poses identify less (too few or degenerate poses), :class:`UnidentifiableError` names the
   parameters and combinations lost;
3. the identifiable subset is solved by ``lm``, ``ipopt``, ``pso`` or ``ldpso-bt`` on one CasADi
   residual (unidentifiable parameters stay at their nominal values);
4. the calibrated robot: for DH models the parameters directly; for the POE model the catalog
   parameters (all 5n+12, Hayati beta included) are fitted by LM to the calibrated POE poses over
   random configurations, and the fit residual is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.identifiability import (
    Identifiability,
    UnidentifiableError,
    analyse,
    greedy_d_optimal,
)
from calibration.measurements import Measurements
from calibration.models import ErrorModel, dh_model
from calibration.problem import LeastSquaresProblem, SolverResult
from calibration.residual import build_problem, selection_matrix
from calibration.solvers import (
    LdpsoBtOptions,
    PsoOptions,
    solve_ipopt,
    solve_ldpso_bt,
    solve_lm,
    solve_pso,
)
from plant.robot import Robot, kinematic_parameter_names

METHODS = ("lm", "ipopt", "pso", "ldpso-bt")


@dataclass
class CalibrationResult:
    """Outcome of :func:`calibrate`; ``x`` is the full model error vector (dropped entries 0)."""

    model: ErrorModel
    method: str
    identifiability: Identifiability
    free: list[str]
    x: np.ndarray
    solver: SolverResult
    covariance: np.ndarray
    robot: Robot
    problem: LeastSquaresProblem
    conversion_rms: tuple[float, float] | None = None  # POE -> robot fit (m, rad)

    def x_free(self) -> np.ndarray:
        """The estimated free parameters."""
        return selection_matrix(self.model, self.free).T @ self.x


def pose_errors(
    model: ErrorModel, x: np.ndarray, meas: Measurements
) -> tuple[np.ndarray, np.ndarray | None]:
    """Position errors (N, 3) [m], predicted - measured; orientation errors (N,) [rad]."""
    T = model.predict(meas.q, x)
    dp = T[:, :3, 3] - meas.position
    if not meas.has_orientation:
        return dp, None
    E = np.einsum("nji,njk->nik", meas.rotations(), T[:, :3, :3])
    cos = np.clip((np.trace(E, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return dp, np.arccos(cos)


def structural_identifiability(
    model: ErrorModel, orientation: bool, n_poses: int = 40, seed: int = 12345
) -> Identifiability:
    """What the model can identify at all: the analysis on random poses within the joint limits
    (cached on the model)."""
    key = ("structural", orientation, n_poses, seed)
    if key not in model.cache:
        model.cache[key] = _structural(model, orientation, n_poses, seed)
    return model.cache[key]


def _structural(model: ErrorModel, orientation: bool, n_poses: int, seed: int) -> Identifiability:
    rng = np.random.default_rng(seed)
    q = model.robot.random_configurations(n_poses, rng)
    T = model.predict(q, np.zeros(model.nx))
    meas = Measurements.from_poses(q, T, orientation)
    problem = build_problem(model, meas)
    _, J = problem.residual_jacobian(np.zeros(model.nx))
    return analyse(J, problem.names, n_poses=n_poses)


def check_identifiable(
    model: ErrorModel, meas: Measurements, sigma_position: float = 1.0, sigma_rotation: float = 1.0
) -> Identifiability:
    """Identifiability on the poses of ``meas``; raises :class:`UnidentifiableError` if they
    identify fewer parameters than the model can (too few or degenerate poses). Of parameters
    that enter only as a combination, the one with the larger effect over the default search box
    (:func:`default_bounds`) is kept."""
    problem = build_problem(
        model, meas, sigma_position=sigma_position, sigma_rotation=sigma_rotation
    )
    _, J = problem.residual_jacobian(np.zeros(model.nx))
    prior = default_bounds(model, model.names)[1]
    ident = analyse(J, problem.names, n_poses=meas.count, prior_scale=prior)
    generic = structural_identifiability(model, meas.has_orientation)
    if ident.rank < generic.rank:
        lost = [p for p in ident.dropped if p not in generic.dropped]
        combos = [
            c for c, p in zip(ident.null_combinations, ident.dropped, strict=True) if p in lost
        ]
        where = f"{meas.source}: " if meas.source else ""
        raise UnidentifiableError(
            f"{where}the {meas.count} poses identify only {ident.rank} of the {generic.rank} "
            f"parameters model {model.kind!r} can identify ({problem.nr} equations); "
            f"not identifiable with these poses: {', '.join(lost)} "
            f"({'; '.join(combos)}). Add poses that move every joint."
        )
    return ident


def select_poses(model: ErrorModel, candidates: Measurements, count: int) -> np.ndarray:
    """Indices of ``count`` candidate poses chosen greedily for D-optimality (log det J^T J of
    the identifiable, unit-scaled columns at the nominal); only ``candidates.q`` is used."""
    if count > candidates.count:
        raise ValueError(f"cannot select {count} poses from {candidates.count} candidates")
    problem = build_problem(model, candidates)
    _, J = problem.residual_jacobian(np.zeros(model.nx))
    prior = default_bounds(model, model.names)[1]
    idx = analyse(J, problem.names, prior_scale=prior).identifiable_index
    Js = J[:, idx] / np.linalg.norm(J[:, idx], axis=0)
    k = problem.nr // candidates.count
    blocks = [Js[k * i : k * (i + 1)] for i in range(candidates.count)]
    return np.array(greedy_d_optimal(blocks, count), dtype=int)


def default_bounds(
    model: ErrorModel, free: list[str], length: float = 1e-3, angle: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """Search box for the swarm solvers: ``±length`` [m] and ``±angle`` [rad] around nominal."""
    half = np.array([angle if model.units[model.names.index(f)] == "rad" else length for f in free])
    return -half, half


def run_solver(
    problem: LeastSquaresProblem,
    method: str,
    seed: int = 0,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
    pso: PsoOptions | None = None,
    ldpso: LdpsoBtOptions | None = None,
    max_iterations: int = 100,
) -> SolverResult:
    """Solve ``problem`` from the nominal (x = 0) with one of :data:`METHODS`."""
    x0 = np.zeros(problem.nx)
    if method == "lm":
        return solve_lm(problem, x0, max_iterations=max_iterations)
    if method == "ipopt":
        return solve_ipopt(problem, x0, max_iterations=max(max_iterations, 200))
    if bounds is None:
        raise ValueError(f"method {method!r} needs a search box (bounds)")
    if method == "pso":
        return solve_pso(problem, *bounds, options=pso, seed=seed)
    if method == "ldpso-bt":
        return solve_ldpso_bt(problem, *bounds, options=ldpso, seed=seed)
    raise ValueError(f"unknown method {method!r}, expected one of {', '.join(METHODS)}")


def covariance(
    problem: LeastSquaresProblem, x: np.ndarray, sigma: float | None = 1.0
) -> np.ndarray:
    """Parameter covariance ``s^2 (J^T J)^-1`` at ``x``; ``s = sigma`` (residual units) or, if
    ``None``, estimated from the residuals as ``||r||^2 / (m - p)``."""
    r, J = problem.residual_jacobian(x)
    if sigma is None:
        dof = max(r.size - problem.nx, 1)
        s2 = float(r @ r) / dof
    else:
        s2 = sigma**2
    return s2 * np.linalg.pinv(J.T @ J)


def robot_from_poe(
    result_model: ErrorModel, x: np.ndarray, n_samples: int = 60, seed: int = 7
) -> tuple[Robot, tuple[float, float]]:
    """Catalog parameters (5n+12, beta included) fitted to the poses of a calibrated POE model."""
    robot = result_model.robot
    rng = np.random.default_rng(seed)
    q = robot.random_configurations(n_samples, rng)
    meas = Measurements.from_poses(q, result_model.predict(q, x), orientation=True)
    full = dh_model(robot, free=kinematic_parameter_names(robot.n))
    problem = build_problem(full, meas, sigma_rotation=0.1)  # 1 rad weighs like 0.1 m
    _, J = problem.residual_jacobian(np.zeros(full.nx))
    ident = analyse(J, problem.names, n_poses=n_samples)
    sub = build_problem(full, meas, free=ident.identifiable, sigma_rotation=0.1)
    sol = solve_lm(sub, np.zeros(sub.nx), max_iterations=200)
    xf = selection_matrix(full, ident.identifiable) @ sol.x
    dp, dr = pose_errors(full, xf, meas)
    fitted = full.calibrated_robot(xf, name=f"{robot.name}_calibrated")
    return fitted, (float(np.sqrt(np.mean(np.sum(dp**2, 1)))), float(np.sqrt(np.mean(dr**2))))


def calibrate(
    model: ErrorModel,
    meas: Measurements,
    method: str = "lm",
    seed: int = 0,
    sigma_position: float = 1.0,
    sigma_rotation: float = 1.0,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
    pso: PsoOptions | None = None,
    ldpso: LdpsoBtOptions | None = None,
    max_iterations: int = 100,
    name: str | None = None,
) -> CalibrationResult:
    """Calibrate ``model`` on ``meas``; see the module docstring. ``sigma_*`` weight the
    residuals (position in m, rotation in rad); covariance uses the residual-estimated variance."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}, expected one of {', '.join(METHODS)}")
    ident = check_identifiable(model, meas, sigma_position, sigma_rotation)
    free = ident.identifiable
    problem = build_problem(
        model, meas, free=free, sigma_position=sigma_position, sigma_rotation=sigma_rotation
    )
    if bounds is None and method in ("pso", "ldpso-bt"):
        bounds = default_bounds(model, free)
    sol = run_solver(problem, method, seed, bounds, pso, ldpso, max_iterations)
    x = selection_matrix(model, free) @ sol.x
    cov = covariance(problem, sol.x, sigma=None)
    conversion = None
    if model.selection is not None:
        robot = model.calibrated_robot(x, name=name or f"{model.robot.name}_calibrated")
    else:
        robot, conversion = robot_from_poe(model, x)
        if name:
            robot = robot.with_kinematic_parameters(robot.kinematic_parameters(), name=name)
    return CalibrationResult(model, method, ident, free, x, sol, cov, robot, problem, conversion)
