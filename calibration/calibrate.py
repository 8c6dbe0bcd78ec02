"""The calibration pipeline: identifiability check, registration, solve, checks, calibrated robot.

``calibrate(model, measurements, method)``:

1. identification Jacobian of all model parameters at the nominal, on the given poses;
   :func:`calibration.identifiability.analyse` picks the identifiable subset;
2. the same analysis on generic random poses gives what the model *can* identify; if the given
   poses identify less (too few or degenerate poses), :class:`UnidentifiableError` names the
   parameters and combinations lost (``strict=False``: a warning, and they stay nominal);
3. free base/tool frames are registered in closed form (:mod:`calibration.registration`), the
   start of the solve;
4. the identifiable subset is solved by ``lm``, ``ipopt``, ``pso`` or ``ldpso-bt`` on one CasADi
   residual (unidentifiable parameters stay at their nominal values);
5. checks, each a warning in ``result.warnings``: a parameter std (from the instrument sigmas)
   beyond :data:`STD_WARN_LENGTH` / :data:`STD_WARN_ANGLE`, a condition number beyond
   :data:`COND_WARN`, a swarm result on its search box, a final orientation error beyond
   :data:`ORIENTATION_WARN` (a wrong basin, e.g. 180 degrees off);
6. the calibrated robot: for DH models the parameters directly; for the POE model of a catalog
   robot the catalog parameters (all 5n+12, Hayati beta included) are fitted by LM to the
   calibrated POE poses over random configurations, and the fit residual is kept; for the POE
   model of a URDF robot the joint origins follow exactly
   (:func:`calibration.poe_origins.calibrated_chain_robot`).

Examples
--------
A planar two-link arm whose first link is 10 mm long and whose second joint is 2 mrad off,
measured noise-free at 10 random poses: the identifiable errors are recovered, the parameters
the positions cannot see are named and stay nominal.

>>> import numpy as np
>>> from plant.catalog import load_robot
>>> from calibration.models import dh_model
>>> from calibration.simulate import tracker_measurements
>>> model = dh_model(load_robot("planar2"))
>>> x_true = np.zeros(model.nx)
>>> x_true[model.names.index("a1")] = 0.01
>>> x_true[model.names.index("theta_offset2")] = 0.002
>>> true = model.calibrated_robot(x_true, name="planar2_true")
>>> q = true.random_configurations(10, np.random.default_rng(0))
>>> meas = tracker_measurements(true, q, 0.0, np.random.default_rng(1))
>>> result = calibrate(model, meas, "lm", sigma_position=1e-5)
>>> result.identifiability.null_combinations
['d2 and d1 enter only as d2 + d1', 'alpha2 has no effect on the measurements']
>>> float(np.abs(result.x - x_true).max()) < 1e-9, result.robot.a.tolist(), result.warnings
(True, [1.01, 0.8], [])
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
from calibration.registration import Registration, register, rotation_angle
from calibration.residual import build_problem, selection_matrix
from calibration.solvers import (
    LdpsoBtOptions,
    PsoOptions,
    solve_ipopt,
    solve_ldpso_bt,
    solve_lm,
    solve_pso,
)
from plant.chain_robot import ChainRobot
from plant.robot import Robot, kinematic_parameter_names

METHODS = ("lm", "ipopt", "pso", "ldpso-bt")
#: Warn when a parameter's std (instrument sigmas, training poses) exceeds this [m].
STD_WARN_LENGTH = 1e-3
#: Warn when a parameter's std exceeds this [rad].
STD_WARN_ANGLE = 1e-3
#: Warn when the column-scaled condition number of the identifiable set exceeds this.
COND_WARN = 1e4
#: Warn when the final training orientation RMS exceeds this [rad] (about 3 degrees).
ORIENTATION_WARN = 0.05
#: Warn when the final training position RMS exceeds this [m] and 20 sigma_position.
POSITION_WARN = 1e-3
#: A swarm result within this fraction of the box width of a bound is "on the bound".
BOUND_TOL = 1e-3


@dataclass
class CalibrationResult:
    """Outcome of :func:`calibrate`; ``x`` is the full model error vector (dropped entries 0).

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model calibrated.
    method : str
        The solver, one of :data:`METHODS`.
    identifiability : calibration.identifiability.Identifiability
        The analysis on the training poses.
    free : list of str
        The identified (free) parameters.
    x : numpy.ndarray
        The full model error vector, (model.nx,); dropped parameters are 0 (nominal).
    solver : calibration.problem.SolverResult
        The solver's result (on the free parameters).
    covariance : numpy.ndarray
        Covariance of the free parameters, (len(free),) * 2, with the residual-estimated
        variance (:func:`covariance` with ``sigma=None``).
    robot : plant.robot.Robot
        The calibrated robot.
    problem : calibration.problem.LeastSquaresProblem
        The last problem solved (free parameters, final sigmas).
    conversion_rms : tuple of float or None, optional
        POE models: the RMS (position [m], rotation [rad]) of the fit of the robot-file
        parameters to the calibrated POE poses; ``None`` for DH.
    std : numpy.ndarray or None, optional
        Standard deviation of the free parameters [m, rad] from the instrument sigmas.
    x0 : numpy.ndarray or None, optional
        Start of the solve (the registration), (model.nx,).
    registration : calibration.registration.Registration or None, optional
        The registration of free base/tool frames (``None`` without).
    warnings : list of str, optional
        What the checks found (module docstring, step 5).
    sigma_position : float, optional
        Position sigma [m] the residuals were weighted with (estimated with
        ``estimate_sigma``).
    sigma_rotation : float, optional
        Rotation sigma [rad] the residuals were weighted with.
    bounds : tuple of numpy.ndarray or None, optional
        Swarms: the absolute search box (lower, upper) over the free parameters.
    """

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
    std: np.ndarray | None = None
    x0: np.ndarray | None = None
    registration: Registration | None = None
    warnings: list[str] = field(default_factory=list)
    sigma_position: float = 1.0
    sigma_rotation: float = 1.0
    bounds: tuple[np.ndarray, np.ndarray] | None = None

    def x_free(self) -> np.ndarray:
        """The estimated free parameters.

        Returns
        -------
        numpy.ndarray
            ``x`` restricted to :attr:`free`, in that order [m, rad].
        """
        return selection_matrix(self.model, self.free).T @ self.x


def pose_errors(
    model: ErrorModel, x: np.ndarray, meas: Measurements
) -> tuple[np.ndarray, np.ndarray | None]:
    """Errors of the model at ``x`` on the measured points, predicted - measured.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    x : numpy.ndarray
        Its error vector, (model.nx,) (zero: nominal).
    meas : calibration.measurements.Measurements
        The measurements.

    Returns
    -------
    dp : numpy.ndarray
        Position errors, (N, 3) [m].
    dr : numpy.ndarray or None
        Orientation error angles, (N,) [rad] in [0, pi] (accurate near 0 and near pi);
        ``None`` without measured orientation.
    """
    T = model.predict(meas.q, x)
    p = np.einsum("nij,nj->ni", T[:, :3, :3], meas.points()) + T[:, :3, 3]
    dp = p - meas.position
    if not meas.has_orientation:
        return dp, None
    E = np.einsum("nji,njk->nik", meas.rotations(), T[:, :3, :3])
    return dp, rotation_angle(E)


def random_controller_angles(robot: Robot, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` controller joint vectors whose model angles lie uniformly within the limits.

    Parameters
    ----------
    robot : plant.robot.Robot
        The robot (joint limits, joint map).
    count : int
        Number of joint vectors.
    rng : numpy.random.Generator
        Source of the angles.

    Returns
    -------
    numpy.ndarray
        Controller joint angles [rad], (count, n).
    """
    return robot.to_controller_angles(robot.random_configurations(count, rng))


def structural_identifiability(
    model: ErrorModel,
    orientation: bool,
    n_poses: int = 40,
    seed: int = 12345,
    points: np.ndarray | None = None,
    x: np.ndarray | None = None,
) -> Identifiability:
    """What the model can identify at all: the analysis on random poses within the joint
    limits; cached in ``model.cache``.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    orientation : bool
        Full-pose measurements (else positions only).
    n_poses : int, optional
        Random poses (default 40).
    seed : int, optional
        Seed of the poses (default 12345).
    points : numpy.ndarray or None, optional
        Target points in the tool frame (K, 3) [m], each measured at every pose (default
        ``None``: the tool point).
    x : numpy.ndarray or None, optional
        Where the Jacobian is taken (default ``None``: the nominal, 0).

    Returns
    -------
    calibration.identifiability.Identifiability
        The analysis, ranked by :func:`prior_scale`.
    """
    pts = np.zeros((1, 3)) if points is None else np.unique(np.round(points, 12), axis=0)
    x = np.zeros(model.nx) if x is None else np.asarray(x, dtype=float)
    key = ("structural", orientation, n_poses, seed, pts.tobytes(), x.tobytes())
    if key not in model.cache:
        model.cache[key] = _structural(model, orientation, n_poses, seed, pts, x)
    return model.cache[key]


def _structural(
    model: ErrorModel, orientation: bool, n_poses: int, seed: int, pts: np.ndarray, x: np.ndarray
) -> Identifiability:
    rng = np.random.default_rng(seed)
    q = random_controller_angles(model.robot, n_poses, rng)
    T = model.predict(q, x)
    qq = np.repeat(q, len(pts), axis=0)
    TT = np.repeat(T, len(pts), axis=0)
    tt = np.tile(pts, (n_poses, 1))
    pos = np.einsum("nij,nj->ni", TT[:, :3, :3], tt) + TT[:, :3, 3]
    meas = Measurements(qq, pos, None, rotation=TT[:, :3, :3] if orientation else None, point=tt)
    problem = build_problem(model, meas)
    _, J = problem.residual_jacobian(x)
    return analyse(J, problem.names, n_poses=n_poses, prior_scale=prior_scale(model))


def check_identifiable(
    model: ErrorModel,
    meas: Measurements,
    sigma_position: float = 1.0,
    sigma_rotation: float = 1.0,
    strict: bool = True,
    warnings: list[str] | None = None,
    x: np.ndarray | None = None,
) -> Identifiability:
    """Identifiability on the poses of ``meas``, compared with what the model can identify.

    Of parameters that enter only as a combination, the one with the larger expected effect
    (:func:`prior_scale`) is kept.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    meas : calibration.measurements.Measurements
        The training measurements.
    sigma_position : float, optional
        Position sigma [m] weighting the Jacobian (default 1).
    sigma_rotation : float, optional
        Rotation sigma [rad] weighting the Jacobian (default 1).
    strict : bool, optional
        Raise when the poses identify less than :func:`structural_identifiability` (default
        True); with False, append the message to ``warnings``.
    warnings : list of str or None, optional
        Where the message goes with ``strict=False`` (default ``None``: dropped).
    x : numpy.ndarray or None, optional
        Where the Jacobian is taken (default ``None``: the nominal; :func:`calibrate` passes
        the registered frames when base/tool are free).

    Returns
    -------
    calibration.identifiability.Identifiability
        The analysis on these poses.

    Raises
    ------
    calibration.identifiability.UnidentifiableError
        With ``strict``, when the poses identify fewer parameters than the model can (too few
        or degenerate poses); the message names them and their combinations.
    """
    x = np.zeros(model.nx) if x is None else np.asarray(x, dtype=float)
    problem = build_problem(
        model, meas, sigma_position=sigma_position, sigma_rotation=sigma_rotation
    )
    _, J = problem.residual_jacobian(x)
    ident = analyse(J, problem.names, n_poses=meas.pose_count, prior_scale=prior_scale(model))
    generic = structural_identifiability(
        model, meas.has_orientation, points=None if meas.point is None else meas.point, x=x
    )
    if ident.rank < generic.rank:
        lost = [p for p in ident.dropped if p not in generic.dropped]
        combos = [
            c for c, p in zip(ident.null_combinations, ident.dropped, strict=True) if p in lost
        ]
        where = f"{meas.source}: " if meas.source else ""
        message = (
            f"{where}the {meas.pose_count} poses identify only {ident.rank} of the "
            f"{generic.rank} parameters model {model.kind!r} can identify ({problem.equations} "
            f"equations); not identifiable with these poses: {', '.join(lost)} "
            f"({'; '.join(combos)}). Add poses that move every joint."
        )
        if strict:
            raise UnidentifiableError(message)
        if warnings is not None:
            warnings.append(message + " They stay at their nominal values.")
    return ident


def select_poses(model: ErrorModel, candidates: Measurements, count: int) -> np.ndarray:
    """Candidate poses chosen greedily for D-optimality.

    The criterion is ``log det J^T J`` of the identifiable, unit-scaled columns at the nominal
    (:func:`calibration.identifiability.greedy_d_optimal`).

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    candidates : calibration.measurements.Measurements
        The candidate poses; only ``candidates.q`` (and whether they carry orientation) is
        used.
    count : int
        Poses to choose.

    Returns
    -------
    numpy.ndarray
        Indices of the chosen candidates, in the order chosen.

    Raises
    ------
    ValueError
        When ``count`` exceeds the number of candidates.
    """
    if count > candidates.count:
        raise ValueError(f"cannot select {count} poses from {candidates.count} candidates")
    problem = build_problem(model, candidates)
    _, J = problem.residual_jacobian(np.zeros(model.nx))
    idx = analyse(J, problem.names, prior_scale=prior_scale(model)).identifiable_index
    Js = J[:, idx] / np.linalg.norm(J[:, idx], axis=0)
    k = problem.nr // candidates.count
    blocks = [Js[k * i : k * (i + 1)] for i in range(candidates.count)]
    return np.array(greedy_d_optimal(blocks, count), dtype=int)


#: Expected size of an unknown base/tool frame for the identifiability ranking [m], [rad].
FRAME_PRIOR = (1.0, 1.0)


def prior_scale(model: ErrorModel) -> np.ndarray:
    """Expected size of each parameter's error, for the identifiability ranking.

    Ranking by it keeps the frames and drops the joint-1 / joint-n parameters they absorb
    exactly (e.g. ``theta_offset1`` and ``d1`` against a full base frame), which stays valid
    however far the frames are from the nominal.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.

    Returns
    -------
    numpy.ndarray
        Per model parameter [m or rad]: the default swarm box half-width for joint
        parameters (1 mm, 0.05 rad), :data:`FRAME_PRIOR` for base/tool frames (unknown
        frames can be metres and radians off).
    """
    prior = default_bounds(model, model.names)[1]
    for k, name in enumerate(model.names):
        if name.startswith(model.frame_prefixes):
            prior[k] = FRAME_PRIOR[1] if model.units[k] == "rad" else FRAME_PRIOR[0]
    return prior


def default_bounds(
    model: ErrorModel, free: list[str], length: float = 1e-3, angle: float = 0.05
) -> tuple[np.ndarray, np.ndarray]:
    """Search box for the swarm solvers: ``±length`` [m] and ``±angle`` [rad] around nominal.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model (the unit of each parameter).
    free : list of str
        The free parameters.
    length : float, optional
        Half-width for length parameters [m] (default 1e-3).
    angle : float, optional
        Half-width for angle parameters [rad] (default 0.05).

    Returns
    -------
    lower, upper : numpy.ndarray
        ``-half`` and ``+half`` per free parameter.

    Examples
    --------
    >>> from plant.catalog import load_robot
    >>> from calibration.models import dh_model
    >>> lower, upper = default_bounds(dh_model(load_robot("planar2")), ["a1", "alpha1"])
    >>> upper.tolist()
    [0.001, 0.05]
    """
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
    x0: np.ndarray | None = None,
    progress: bool = False,
) -> SolverResult:
    """Solve ``problem`` with one of :data:`METHODS`.

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The problem (free parameters).
    method : str
        ``"lm"``, ``"ipopt"``, ``"pso"`` or ``"ldpso-bt"``.
    seed : int, optional
        Seed of the swarms (default 0).
    bounds : tuple of numpy.ndarray or None, optional
        The swarms' absolute search box (lower, upper) (default ``None``; required for them).
    pso : calibration.solvers.PsoOptions or None, optional
        PSO knobs (default ``None``: defaults).
    ldpso : calibration.solvers.LdpsoBtOptions or None, optional
        LDPSO-BT knobs (default ``None``: defaults).
    max_iterations : int, optional
        LM iterations; IPOPT gets at least 200 (default 100).
    x0 : numpy.ndarray or None, optional
        Start of LM and IPOPT (default ``None``: the nominal, 0).
    progress : bool, optional
        Progress bar of the swarms (default False).

    Returns
    -------
    calibration.problem.SolverResult
        The solver's result.

    Raises
    ------
    ValueError
        For an unknown method, or a swarm without ``bounds``.
    """
    x0 = np.zeros(problem.nx) if x0 is None else np.asarray(x0, dtype=float)
    if method == "lm":
        return solve_lm(problem, x0, max_iterations=max_iterations)
    if method == "ipopt":
        return solve_ipopt(problem, x0, max_iterations=max(max_iterations, 200))
    if bounds is None:
        raise ValueError(f"method {method!r} needs a search box (bounds)")
    if method == "pso":
        return solve_pso(problem, *bounds, options=pso, seed=seed, progress=progress)
    if method == "ldpso-bt":
        return solve_ldpso_bt(problem, *bounds, options=ldpso, seed=seed, progress=progress)
    raise ValueError(f"unknown method {method!r}, expected one of {', '.join(METHODS)}")


def covariance(
    problem: LeastSquaresProblem, x: np.ndarray, sigma: float | None = 1.0
) -> np.ndarray:
    """Parameter covariance ``s^2 (J^T J)^-1`` at ``x`` (pseudo-inverse).

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The (weighted) problem.
    x : numpy.ndarray
        The estimate, (nx,).
    sigma : float or None, optional
        ``s`` in residual units (default 1: the residuals are already divided by the
        instrument sigmas); ``None``: ``s^2 = ||r||^2 / (m - p)`` with ``m`` the number of
        independent equations and ``p = nx``.

    Returns
    -------
    numpy.ndarray
        Covariance, (nx, nx), in the units of the unknowns squared.
    """
    r, J = problem.residual_jacobian(x)
    if sigma is None:
        dof = max(problem.equations - problem.nx, 1)
        s2 = float(r @ r) / dof
    else:
        s2 = sigma**2
    return s2 * np.linalg.pinv(J.T @ J)


def robot_from_poe(
    result_model: ErrorModel, x: np.ndarray, n_samples: int = 60, seed: int = 7
) -> tuple[Robot, tuple[float, float]]:
    """Catalog parameters (5n+12, beta included) fitted to the poses of a calibrated POE model.

    The identifiable catalog parameters are fitted by LM to full poses (1 rad weighted like
    0.1 m) at random configurations.

    Parameters
    ----------
    result_model : calibration.models.ErrorModel
        The POE model.
    x : numpy.ndarray
        Its calibrated error vector.
    n_samples : int, optional
        Random configurations of the fit (default 60).
    seed : int, optional
        Their seed (default 7).

    Returns
    -------
    robot : plant.robot.Robot
        The fitted robot, named ``<name>_calibrated``.
    rms : tuple of float
        RMS of the fit: position [m], orientation [rad].
    """
    robot = result_model.robot
    rng = np.random.default_rng(seed)
    q = random_controller_angles(robot, n_samples, rng)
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


def chain_robot_from_poe(
    result_model: ErrorModel, x: np.ndarray, name: str | None = None, n_samples: int = 60,
    seed: int = 7,
) -> tuple[ChainRobot, tuple[float, float]]:
    """The URDF chain robot of a calibrated POE model: new joint origins, exact.

    The origins come from :func:`calibration.poe_origins.calibrated_chain_robot` (no fit); the
    returned RMS compares the plant's forward kinematics of the new robot with the POE poses
    at random configurations, a check of the conversion (rounding, about 1e-15 m).

    Parameters
    ----------
    result_model : calibration.models.ErrorModel
        The POE model of a :class:`plant.chain_robot.ChainRobot`.
    x : numpy.ndarray
        Its calibrated error vector.
    name : str or None, optional
        Name of the calibrated robot (default ``None``: ``<name>_calibrated``).
    n_samples : int, optional
        Random configurations of the check (default 60).
    seed : int, optional
        Their seed (default 7).

    Returns
    -------
    robot : plant.chain_robot.ChainRobot
        The calibrated robot.
    rms : tuple of float
        RMS of the difference: position [m], orientation [rad].
    """
    from calibration.poe_origins import calibrated_chain_robot
    from calibration.simulate import true_poses

    twists, home = (np.asarray(v) for v in result_model.screws(np.asarray(x, dtype=float)))
    robot = calibrated_chain_robot(result_model.robot, twists.reshape(-1, 6), home, name)
    q = random_controller_angles(robot, n_samples, np.random.default_rng(seed))
    meas = Measurements.from_poses(q, result_model.predict(q, x), orientation=True)
    T = true_poses(robot, robot.to_model_angles(q))
    dp = T[:, :3, 3] - meas.position
    dr = rotation_angle(np.einsum("nji,njk->nik", meas.rotations(), T[:, :3, :3]))
    return robot, (float(np.sqrt(np.mean(np.sum(dp**2, 1)))), float(np.sqrt(np.mean(dr**2))))


def _on_bound(
    model: ErrorModel, free: list[str], x: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]
) -> list[str]:
    lb, ub = bounds
    tol = BOUND_TOL * (ub - lb)
    out = []
    for k, name in enumerate(free):
        side = "lower" if x[k] <= lb[k] + tol[k] else "upper" if x[k] >= ub[k] - tol[k] else ""
        if side:
            unit = model.units[model.names.index(name)]
            out.append(f"{name} = {x[k]:.6g} {unit} ({side} bound)")
    return out


def parameter_warnings(
    model: ErrorModel, free: list[str], std: np.ndarray, ident: Identifiability, where: str = ""
) -> list[str]:
    """Warnings for a large condition number and for parameters with a large std.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model (units of the parameters).
    free : list of str
        The free parameters.
    std : numpy.ndarray
        Their standard deviations [m, rad].
    ident : calibration.identifiability.Identifiability
        The analysis (its condition number).
    where : str, optional
        Prefix of the message (default empty).

    Returns
    -------
    list of str
        No entry, or one naming what is beyond its limit: the condition number (beyond
        :data:`COND_WARN`), the parameters whose std exceeds :data:`STD_WARN_LENGTH` /
        :data:`STD_WARN_ANGLE` (in mm and mrad), or both.
    """
    out = []
    big = []
    for k, name in enumerate(free):
        unit = model.units[model.names.index(name)]
        limit = STD_WARN_ANGLE if unit == "rad" else STD_WARN_LENGTH
        if std[k] > limit:
            shown = f"{std[k] * 1e3:.3g} mrad" if unit == "rad" else f"{std[k] * 1e3:.3g} mm"
            big.append(f"{name} (std {shown})")
    reasons = []
    if ident.condition_number > COND_WARN:
        reasons.append(
            f"condition number {ident.condition_number:.3g} (warning above {COND_WARN:g})"
        )
    if big:
        reasons.append(
            f"parameter std from the instrument sigmas beyond {STD_WARN_LENGTH * 1e3:g} mm "
            f"/ {STD_WARN_ANGLE * 1e3:g} mrad: {', '.join(big)}"
        )
    if reasons:
        out.append(
            f"{where}weakly identifiable training set: {'; '.join(reasons)}. Add poses that "
            "move the joints these parameters belong to."
        )
    return out


def frame_hint(model: ErrorModel, meas: Measurements) -> str:
    """A hint when the measurements look like they are in another frame than the robot's world.

    Given when no frame is free, the nominal robot misses by more than 10 mm RMS and a
    closed-form base registration would cut that tenfold.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    meas : calibration.measurements.Measurements
        The measurements (at least 4 poses, else no hint).

    Returns
    -------
    str
        The hint (suggesting ``--base`` and ``--tool``), or empty.
    """
    from calibration.registration import nominal_flange_poses
    from calibration.stereo import rigid_fit

    if model.frames or meas.pose_count < 4:
        return ""
    F = nominal_flange_poses(model, meas.q)
    T = np.einsum("ij,njk->nik", model.robot.base, F) @ model.robot.tool
    pred = np.einsum("nij,nj->ni", T[:, :3, :3], meas.points()) + T[:, :3, 3]
    rms0 = float(np.sqrt(np.mean(np.sum((pred - meas.position) ** 2, axis=1))))
    B = rigid_fit(pred, meas.position)
    moved = pred @ B[:3, :3].T + B[:3, 3]
    rms1 = float(np.sqrt(np.mean(np.sum((moved - meas.position) ** 2, axis=1))))
    if rms0 > 0.01 and rms1 < rms0 / 10.0:
        return (
            f"the nominal robot misses the measurements by {rms0 * 1e3:.4g} mm RMS, a rigid "
            f"transform of the measurement frame by only {rms1 * 1e3:.4g} mm: the instrument "
            "frame is not the robot's world frame; identify it with --base (and --tool)"
        )
    return ""


def frame_set(model: ErrorModel, meas: Measurements, frames: list[str]) -> list[str]:
    """The frame parameters the measurements can see, joints nominal (e.g. no tool rotation
    from a single measured point): the frames-only identifiability at the nominal.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    meas : calibration.measurements.Measurements
        The measurements.
    frames : list of str
        The model's frame parameters.

    Returns
    -------
    list of str
        The identifiable ones.
    """
    sub = build_problem(model, meas, free=frames)
    _, J = sub.residual_jacobian(np.zeros(len(frames)))
    return analyse(J, frames).identifiable


def estimate_sigmas(
    model: ErrorModel, x: np.ndarray, meas: Measurements, n_free: int
) -> tuple[float, float | None]:
    """Per-axis noise estimates from the residuals at ``x``.

    The variance components ``s^2 = RSS / (m (1 - p / M))`` with ``m`` the equations of the
    component and ``M`` all equations (the degrees of freedom shared in proportion).

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    x : numpy.ndarray
        The estimate, (model.nx,).
    meas : calibration.measurements.Measurements
        The training measurements.
    n_free : int
        Number of free parameters ``p``.

    Returns
    -------
    sigma_position : float
        Position noise per axis [m] (at least 1e-12).
    sigma_rotation : float or None
        Rotation noise per axis [rad] (at least 1e-12); ``None`` without orientation.
    """
    dp, dr = pose_errors(model, x, meas)
    m_p = dp.size
    m_r = 0 if dr is None else 3 * dr.size
    frac = max(1.0 - n_free / max(m_p + m_r, 1), 1e-3)
    sp = float(np.sqrt(np.sum(dp**2) / (m_p * frac)))
    sr = None if dr is None else float(np.sqrt(np.sum(dr**2) / (m_r * frac)))
    return max(sp, 1e-12), (None if sr is None else max(sr, 1e-12))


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
    strict: bool = True,
    registration: bool = True,
    estimate_sigma: bool = False,
    progress: bool = False,
    box: tuple[float, float] | None = None,
) -> CalibrationResult:
    """Calibrate ``model`` on ``meas``; see the module docstring.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    meas : calibration.measurements.Measurements
        The training measurements.
    method : str, optional
        One of :data:`METHODS` (default ``"lm"``).
    seed : int, optional
        Seed of the swarms (default 0).
    sigma_position : float, optional
        Instrument noise per axis [m]; weights the position residuals (default 1).
    sigma_rotation : float, optional
        Instrument noise per axis [rad]; weights the rotation residuals (default 1).
    bounds : tuple of numpy.ndarray or None, optional
        Swarm search box as (lower, upper) offsets from the start, arrays over the free
        parameters (default ``None``: ``box``).
    pso : calibration.solvers.PsoOptions or None, optional
        PSO knobs (default ``None``: defaults).
    ldpso : calibration.solvers.LdpsoBtOptions or None, optional
        LDPSO-BT knobs (default ``None``: defaults).
    max_iterations : int, optional
        LM iterations (IPOPT: at least 200; default 100).
    name : str or None, optional
        Name of the calibrated robot (default ``None``: ``<name>_calibrated``).
    strict : bool, optional
        Raise when the poses identify less than the model can (default True); with False a
        warning, and those parameters stay nominal.
    registration : bool, optional
        Start free base/tool frames at their closed-form registration (default True);
        False: at the robot file's values.
    estimate_sigma : bool, optional
        Re-estimate both sigmas from the residuals (variance components, three rounds) and
        repeat the fit (default False).
    progress : bool, optional
        Progress bar of the swarms (default False).
    box : tuple of float or None, optional
        ``(length, angle)`` half-widths [m, rad] of the swarm box around the start for every
        free parameter (default ``None``: those of :func:`default_bounds`).

    Returns
    -------
    CalibrationResult
        The estimate, its uncertainty, the calibrated robot and the warnings.

    Raises
    ------
    ValueError
        For an unknown method, or measurements that do not fit the model.
    calibration.identifiability.UnidentifiableError
        With ``strict``, when the poses identify fewer parameters than the model can.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}, expected one of {', '.join(METHODS)}")
    warnings: list[str] = []
    reg = None
    x_start = np.zeros(model.nx)
    frames = model.frame_names()
    if registration and frames:
        reg = register(model, meas, frame_set(model, meas, frames), sigma_position,
                       sigma_rotation)
        x_start = reg.x0
    hint = "" if frames else frame_hint(model, meas)
    if hint:
        warnings.append(hint)
    try:
        ident = check_identifiable(
            model, meas, sigma_position, sigma_rotation, strict, warnings, x=x_start
        )
    except UnidentifiableError as exc:
        raise UnidentifiableError(f"{exc} {hint}".strip()) from None
    free = ident.identifiable
    S = selection_matrix(model, free)
    rounds = 3 if estimate_sigma else 1
    search = None
    for _ in range(rounds):
        problem = build_problem(
            model, meas, free=free, sigma_position=sigma_position, sigma_rotation=sigma_rotation
        )
        z0 = S.T @ x_start
        if method in ("pso", "ldpso-bt"):
            if bounds is None:
                lo, half = default_bounds(model, free, *(box or ()))
            else:
                lo, half = np.asarray(bounds[0]), np.asarray(bounds[1])
            search = (z0 + lo, z0 + half)
        sol = run_solver(problem, method, seed, search, pso, ldpso, max_iterations, z0, progress)
        x = S @ sol.x
        if estimate_sigma:
            sp, sr = estimate_sigmas(model, x, meas, len(free))
            sigma_position = sp
            sigma_rotation = sr if sr is not None else sigma_rotation
    cov = covariance(problem, sol.x, sigma=None)
    std = np.sqrt(np.maximum(np.diag(covariance(problem, sol.x, sigma=1.0)), 0.0))
    warnings += parameter_warnings(model, free, std, ident)
    if search is not None:
        hits = _on_bound(model, free, sol.x, search)
        if hits:
            sol.converged = False
            sol.message += "; result on the search box"
            warnings.append(
                f"{method} result on the search box for {', '.join(hits)}: the optimum may "
                "lie outside it; widen it (--bounds LENGTH,ANGLE) or use --method lm"
            )
    dp, dr = pose_errors(model, x, meas)
    p_rms = float(np.sqrt(np.mean(np.sum(dp**2, axis=1))))
    if p_rms > max(POSITION_WARN, 20.0 * sigma_position):
        warnings.append(
            f"final position error RMS {p_rms * 1e3:.4g} mm on the training poses, "
            f"{p_rms / sigma_position:.3g} x sigma-position: the fit is in a wrong basin, the "
            "data have outliers, or the model misses an effect (frames, units, joint map)"
        )
    if dr is not None and float(np.sqrt(np.mean(dr**2))) > ORIENTATION_WARN:
        rms = float(np.sqrt(np.mean(dr**2)))
        warnings.append(
            f"final orientation error RMS {rms * 1e3:.4g} mrad ({np.degrees(rms):.3g} deg) on the "
            "training poses: the fit is in a wrong basin or the frames/conventions do not match "
            "(rotation columns, base and tool frames; try --base --tool)"
        )
    if not sol.converged and method in ("lm", "ipopt"):
        warnings.append(f"{method} did not converge: {sol.message}")
    conversion = None
    if model.selection is not None:
        robot = model.calibrated_robot(x, name=name or f"{model.robot.name}_calibrated")
    elif isinstance(model.robot, ChainRobot):
        robot, conversion = chain_robot_from_poe(model, x, name)
    else:
        robot, conversion = robot_from_poe(model, x)
        if name:
            robot = robot.with_kinematic_parameters(robot.kinematic_parameters(), name=name)
    return CalibrationResult(
        model, method, ident, free, x, sol, cov, robot, problem, conversion, std,
        x_start, reg, warnings, sigma_position, sigma_rotation, search,
    )
