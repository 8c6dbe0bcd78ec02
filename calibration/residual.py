"""The calibration residual: model predictions minus measurements, one CasADi expression.

For row ``k`` with joint angles ``q_k`` (controller angles, see :class:`plant.robot.Robot`),
the target point ``t_k`` in the tool frame (zero: the tool point itself), measured position
``p_k`` [m] and (optionally) measured rotation ``R_k``::

    r_k = [ (T(q_k, x) [t_k; 1] - p_k) / sigma_position ;
            vec(R(q_k, x) - R_k) / sqrt(2) / sigma_rotation ]  (if used)

The rotation part is the chordal (Frobenius) difference: its norm is ``2 sin(angle / 2)``, which is
the angle to first order and grows monotonically up to 180 degrees, where it is largest. (The
skew-part residual ``sin(angle) * axis`` is also zero at 180 degrees, so a fit could settle there.)
The 9 rotation rows of a pose have rank 3; :attr:`LeastSquaresProblem.equations` counts 3.
``x`` holds the *free* error parameters; the others stay at zero (nominal).

Examples
--------
Three positions of a planar two-link arm whose first link is 10 mm longer than nominal
(``a1 = 1.01`` m, closed-form FK): the residual is zero at the true error ``a1 = +0.01`` and
not at the nominal.

>>> import numpy as np
>>> from plant.catalog import load_robot
>>> from calibration.measurements import Measurements
>>> from calibration.models import dh_model
>>> model = dh_model(load_robot("planar2"))
>>> q = np.array([[0.3, 0.5], [1.0, -0.4], [-0.7, 1.2]])
>>> p = np.array([[1.01 * np.cos(a) + 0.8 * np.cos(a + b),
...                1.01 * np.sin(a) + 0.8 * np.sin(a + b), 0.0] for a, b in q])
>>> problem = build_problem(model, Measurements(q, p), free=["a1", "a2"])
>>> problem.nx, problem.nr
(2, 9)
>>> float(np.abs(problem.residual(np.array([0.01, 0.0]))).max()) < 1e-12
True
>>> round(float(np.linalg.norm(problem.residual(np.zeros(2)))), 6)  # sqrt(3) * 0.01
0.017321
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from calibration.measurements import Measurements
from calibration.models import ErrorModel
from calibration.problem import LeastSquaresProblem


def selection_matrix(model: ErrorModel, free: list[str]) -> np.ndarray:
    """The matrix placing the free parameters in the model's error vector.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    free : list of str
        Names of :attr:`ErrorModel.names`, in the order of the free vector.

    Returns
    -------
    numpy.ndarray
        ``S``, shape (model.nx, len(free)), with ``x_model = S @ x_free`` (one 1 per column).

    Raises
    ------
    ValueError
        When ``free`` names a parameter the model does not have.
    """
    unknown = [f for f in free if f not in model.names]
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(unknown)} for model {model.kind!r}; "
            f"expected some of {', '.join(model.names)}"
        )
    S = np.zeros((model.nx, len(free)))
    for k, name in enumerate(free):
        S[model.names.index(name), k] = 1.0
    return S


def residual_data(meas: Measurements, orientation: bool) -> np.ndarray:
    """The data vector of :func:`build_problem`.

    Assign it to ``problem.data`` to re-use a problem on new measurements of the same shape.

    Parameters
    ----------
    meas : calibration.measurements.Measurements
        The measurements.
    orientation : bool
        Include the measured rotations.

    Returns
    -------
    numpy.ndarray
        All q [rad], then per row the position [m], the target point [m] and (with
        ``orientation``) the rotation column-major: ``N (n + 6 (+ 9))`` entries.
    """
    cols = [meas.position, meas.points()]
    if orientation:
        cols.append(meas.rotations().transpose(0, 2, 1).reshape(meas.count, 9))
    return np.concatenate([meas.q.ravel(), np.hstack(cols).ravel()])


def build_problem(
    model: ErrorModel,
    meas: Measurements,
    free: list[str] | None = None,
    sigma_position: float = 1.0,
    sigma_rotation: float = 1.0,
    use_orientation: bool | None = None,
) -> LeastSquaresProblem:
    """The least-squares problem of ``meas`` for ``model`` in the ``free`` parameters.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    meas : calibration.measurements.Measurements
        The measurements (their joint count must be the robot's).
    free : list of str or None, optional
        The unknowns (default ``None``: every model parameter); the others stay nominal.
    sigma_position : float, optional
        Position noise per axis [m] dividing the position rows (default 1: unweighted).
    sigma_rotation : float, optional
        Rotation noise per axis [rad] dividing the rotation rows (default 1).
    use_orientation : bool or None, optional
        Include the rotation rows (default ``None``: when the measurements carry orientation).

    Returns
    -------
    calibration.problem.LeastSquaresProblem
        The problem; ``equations`` counts 3 per position and 3 per rotation.

    Raises
    ------
    ValueError
        When the joint counts differ, orientation is asked for but not measured, or ``free``
        names an unknown parameter.
    """
    t0 = time.perf_counter()
    if meas.n_joints != model.robot.n:
        raise ValueError(
            f"measurements {meas.source or ''} have {meas.n_joints} joints, "
            f"robot {model.robot.name!r} has {model.robot.n}"
        )
    free = list(model.names) if free is None else list(free)
    orient = meas.has_orientation if use_orientation is None else use_orientation
    if orient and not meas.has_orientation:
        raise ValueError("orientation residuals requested but the measurements have no orientation")
    N, n = meas.count, meas.n_joints
    S = ca.DM(selection_matrix(model, free))
    x = ca.SX.sym("x", len(free))
    k = 6 + (9 if orient else 0)
    D = ca.SX.sym("data", N * (n + k))
    Q = ca.reshape(D[: N * n], n, N)
    Y = ca.reshape(D[N * n :], k, N)
    xe = S @ x
    parts = []
    for i in range(N):
        T = model.pose(Q[:, i], xe)
        p = T[0:3, 0:3] @ Y[3:6, i] + T[0:3, 3]
        parts.append((p - Y[0:3, i]) / sigma_position)
        if orient:
            Rm = ca.reshape(Y[6:15, i], 3, 3)
            parts.append(ca.reshape(T[0:3, 0:3] - Rm, 9, 1) / (np.sqrt(2.0) * sigma_rotation))
    r = ca.vertcat(*parts)
    data = residual_data(meas, orient)
    build = time.perf_counter() - t0
    problem = LeastSquaresProblem(x, D, r, data, free, equations=N * (6 if orient else 3))
    problem.build_seconds += build
    return problem
