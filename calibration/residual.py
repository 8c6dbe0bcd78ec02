"""The calibration residual: model predictions minus measurements, one CasADi expression.

For pose ``k`` with joint angles ``q_k``, measured position ``p_k`` [m] and (optionally) measured
rotation ``R_k``::

    r_k = [ (p(q_k, x) - p_k) / sigma_position ;
            vee(R_k^T R(q_k, x) - R(q_k, x)^T R_k) / 2 / sigma_rotation ]  (if used)

``vee`` of the skew part is ``sin(angle) * axis`` of the rotation error, smooth and exact to first
order. ``x`` holds the *free* error parameters; the others stay at zero (nominal). Position is
the tool point (the flange centre when the tool frame is identity).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from calibration.measurements import Measurements
from calibration.models import ErrorModel
from calibration.problem import LeastSquaresProblem


def selection_matrix(model: ErrorModel, free: list[str]) -> np.ndarray:
    """(nx_model, len(free)) matrix placing the free parameters in the model's error vector."""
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


def build_problem(
    model: ErrorModel,
    meas: Measurements,
    free: list[str] | None = None,
    sigma_position: float = 1.0,
    sigma_rotation: float = 1.0,
    use_orientation: bool | None = None,
) -> LeastSquaresProblem:
    """The least-squares problem of ``meas`` for ``model`` in the ``free`` parameters (default all).

    ``use_orientation`` defaults to whether the measurements carry orientation.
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
    k = 3 + (9 if orient else 0)
    D = ca.SX.sym("data", N * (n + k))
    Q = ca.reshape(D[: N * n], n, N)
    Y = ca.reshape(D[N * n :], k, N)
    xe = S @ x
    parts = []
    for i in range(N):
        T = model.pose(Q[:, i], xe)
        parts.append((T[0:3, 3] - Y[0:3, i]) / sigma_position)
        if orient:
            Rm = ca.reshape(Y[3:12, i], 3, 3)
            E = Rm.T @ T[0:3, 0:3]
            parts.append(
                0.5
                * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
                / sigma_rotation
            )
    r = ca.vertcat(*parts)
    cols = [meas.position]
    if orient:
        cols.append(meas.rotations().transpose(0, 2, 1).reshape(N, 9))  # column-major per pose
    data = np.concatenate([meas.q.ravel(), np.hstack(cols).ravel()])
    build = time.perf_counter() - t0
    problem = LeastSquaresProblem(x, D, r, data, free)
    problem.build_seconds += build
    return problem
