"""Closed-form base and tool frame estimates: the starting point of an identification.

A real instrument measures in its own frame, and the tool (or reflector) on the flange is rarely
known to better than millimetres. Started from identity frames, a local solver can stop in a
wrong basin (e.g. 180 degrees off). Registration estimates the frames from the measurements and
the *nominal* joint geometry first. With ``F_k`` the nominal flange pose of row ``k`` (robot base
frame), ``B`` the base frame and ``X`` the tool frame, the measurements are::

    full pose:      T_k = B F_k X
    position only:  p_k = B F_k X t_k        (t_k the target point in the tool frame)

- Full pose, both frames unknown: hand–eye ``A X = X B`` on pose pairs, ``A = F_i^-1 F_j``,
  ``B_ij = T_i^-1 T_j``: rotation from the rotation vectors (Park & Martin 1994, ``alpha = R_X
  beta``, solved by Kabsch), translation by linear least squares; then ``B`` is the chordal mean
  of ``T_k X^-1 F_k^-1``. One frame unknown: the chordal mean directly.
- Position only, one point per pose, base and tool unknown: ``p_k = R_B (R_Fk u + o_k) + p_B`` is
  linear in ``(R_B, R_B u (x) e_j, p_B)``: 13 unknowns per coordinate, solved by least squares
  (13 or more poses), ``R_B`` projected onto SO(3) (polar decomposition), ``u = X t`` recovered.
  Base only: Kabsch of the nominal points onto the measured ones. Otherwise (several targets)
  Kabsch and the linear tool step alternate.

The estimate is refined by Levenberg–Marquardt over the free frame parameters alone (joint
parameters nominal), then handed to the identification as its start.

Examples
--------
The planar two-link arm measured by an instrument whose frame is 0.5 m, -0.2 m, 0.1 m and
0.4 rad (yaw) away from the robot's: registration of the base frame recovers it exactly from
five noise-free points.

>>> import numpy as np
>>> from plant.catalog import load_robot
>>> from plant.robot import vector_to_frame
>>> from calibration.measurements import Measurements
>>> from calibration.models import dh_model
>>> from calibration.simulate import true_poses
>>> robot = load_robot("planar2")
>>> model = dh_model(robot, base=True)
>>> B = vector_to_frame(np.array([0.5, -0.2, 0.1, 0.0, 0.0, 0.4]))
>>> q = np.array([[0.3, 0.5], [1.0, -0.4], [-0.7, 1.2], [0.2, -1.5], [2.0, 0.3]])
>>> p = np.einsum("ij,njk->nik", B, true_poses(robot, q))[:, :3, 3]
>>> reg = register(model, Measurements(q, p), model.frame_names())
>>> reg.method, bool(np.allclose(reg.base, B)), reg.rms_after < 1e-12
('Kabsch (base)', True, True)
>>> np.round(reg.x0[model.names.index("base.x"):], 6).tolist()
[0.5, -0.2, 0.1, 0.0, 0.0, 0.4]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.measurements import Measurements
from calibration.models import ErrorModel
from calibration.residual import build_problem, selection_matrix
from calibration.solvers import solve_lm
from calibration.stereo import rigid_fit
from plant.kinematics import fk_function
from plant.robot import frame_to_vector, vector_to_frame

_FRAME = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass
class Registration:
    """Estimated base ``B`` and tool ``X`` frames and the start vector ``x0`` of the model.

    Parameters
    ----------
    base : numpy.ndarray
        ``B``, the frame before the chain, 4x4 [m] (closed form, before the frame LM).
    tool : numpy.ndarray
        ``X``, the frame after the chain, 4x4 [m] (closed form, before the frame LM).
    x0 : numpy.ndarray
        The model's error vector with the frame entries registered (after the frame LM),
        shape (nx,).
    method : str
        The closed form used, in words.
    rms_before : float
        Position RMS [m] with the nominal frames.
    rms_after : float
        Position RMS [m] with the registered frames (after the frame LM), joints nominal.
    """

    base: np.ndarray
    tool: np.ndarray
    x0: np.ndarray
    method: str
    rms_before: float
    rms_after: float


def project_rotation(M: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (Frobenius) to ``M``: polar decomposition by SVD, det +1.

    Parameters
    ----------
    M : numpy.ndarray
        A 3x3 matrix.

    Returns
    -------
    numpy.ndarray
        The rotation ``U D V^T`` with ``D = diag(1, 1, sign det(U V^T))``.

    Examples
    --------
    >>> from plant.robot import rpy_to_matrix
    >>> R = rpy_to_matrix(0.1, 0.2, 0.3)
    >>> bool(np.allclose(project_rotation(2.0 * R), R))  # a scaled rotation projects back
    True
    """
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def rotation_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of ``R``, exact also near pi.

    Parameters
    ----------
    R : numpy.ndarray
        A 3x3 rotation matrix.

    Returns
    -------
    numpy.ndarray
        ``axis * angle`` [rad], angle in [0, pi] (near pi the axis comes from the symmetric
        part of ``R``, its sign from the skew part).

    Examples
    --------
    >>> from plant.robot import rpy_to_matrix
    >>> np.round(rotation_log(rpy_to_matrix(0.0, 0.0, 0.3)), 6).tolist()
    [0.0, 0.0, 0.3]
    >>> np.round(rotation_log(rpy_to_matrix(np.pi, 0.0, 0.0)), 6).tolist()
    [3.141593, 0.0, 0.0]
    """
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = np.linalg.norm(v)
    angle = np.arctan2(s, c)
    if angle < 1e-8:
        return v
    if angle < np.pi - 1e-4:
        return v * angle / s
    # near pi: axis from the symmetric part, sign from v
    S = (R + R.T) / 2.0 - c * np.eye(3)
    axis = S[:, int(np.argmax(np.diag(S)))]
    axis /= np.linalg.norm(axis)
    if axis @ v < 0:
        axis = -axis
    return axis * angle


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Rotation angle(s) of ``R``, accurate near 0 and near pi (``atan2`` of sine and cosine).

    Parameters
    ----------
    R : numpy.ndarray
        Rotation matrices, shape (..., 3, 3).

    Returns
    -------
    numpy.ndarray
        Angles [rad] in [0, pi], shape (...).
    """
    R = np.asarray(R)
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    v = 0.5 * np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    return np.arctan2(np.linalg.norm(v, axis=-1), c)


def chordal_mean(Ts: np.ndarray) -> np.ndarray:
    """Chordal mean of rigid transforms: projected mean rotation, mean translation.

    Parameters
    ----------
    Ts : numpy.ndarray
        Transforms, shape (N, 4, 4).

    Returns
    -------
    numpy.ndarray
        The mean, 4x4 (rotation: :func:`project_rotation` of the sum of the rotations).
    """
    T = np.eye(4)
    T[:3, :3] = project_rotation(np.sum(Ts[:, :3, :3], axis=0))
    T[:3, 3] = np.mean(Ts[:, :3, 3], axis=0)
    return T


def nominal_flange_poses(model: ErrorModel, q_controller: np.ndarray) -> np.ndarray:
    """Nominal flange poses in the robot base frame (identity base and tool).

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The model (its nominal robot and joint map).
    q_controller : numpy.ndarray
        Controller joint angles [rad], shape (N, n).

    Returns
    -------
    numpy.ndarray
        ``F_k``, shape (N, 4, 4) [m].
    """
    robot = model.robot
    p = robot.kinematic_parameters().copy()
    p[-12:] = 0.0  # identity base and tool (the last 12 entries of every layout)
    q = robot.to_model_angles(np.atleast_2d(q_controller))
    T = np.asarray(fk_function(robot).map(q.shape[0])(q.T, p))
    return T.reshape(4, q.shape[0], 4).transpose(1, 0, 2)


def hand_eye(F: np.ndarray, T: np.ndarray, max_pairs: int = 400) -> np.ndarray:
    """``X`` from ``T_k = B F_k X`` (B unknown): Park–Martin rotation, least-squares translation.

    Pose pairs whose relative rotation is below 1e-3 rad or within 1e-2 rad of pi are skipped
    (their rotation axis is ill-defined).

    Parameters
    ----------
    F : numpy.ndarray
        Nominal flange poses, (N, 4, 4) [m].
    T : numpy.ndarray
        Measured poses, (N, 4, 4) [m].
    max_pairs : int, optional
        Pose pairs used at most, evenly spread over all ``N (N - 1) / 2`` (default 400).

    Returns
    -------
    numpy.ndarray
        ``X``, 4x4 [m].

    Raises
    ------
    ValueError
        When fewer than two usable pairs remain (the poses must rotate about two axes).

    Examples
    --------
    Six random flange poses, a known base and tool: the tool is recovered.

    >>> from plant.robot import vector_to_frame
    >>> X = vector_to_frame(np.array([0.01, 0.02, 0.1, 0.1, -0.2, 0.3]))
    >>> B = vector_to_frame(np.array([1.0, -0.5, 0.2, 0.0, 0.0, 1.0]))
    >>> rng = np.random.default_rng(0)
    >>> F = np.stack([vector_to_frame(rng.uniform(-1.0, 1.0, 6)) for _ in range(6)])
    >>> bool(np.allclose(hand_eye(F, np.einsum("ij,njk->nik", B, F) @ X), X))
    True
    """
    N = F.shape[0]
    pairs = [(i, j) for i in range(N) for j in range(i + 1, N)]
    if len(pairs) > max_pairs:
        step = len(pairs) / max_pairs
        pairs = [pairs[int(k * step)] for k in range(max_pairs)]
    alphas, betas, As, Bs = [], [], [], []
    for i, j in pairs:
        A = np.linalg.solve(F[i], F[j])
        Bm = np.linalg.solve(T[i], T[j])
        a, b = rotation_log(A[:3, :3]), rotation_log(Bm[:3, :3])
        if np.linalg.norm(a) < 1e-3 or np.linalg.norm(a) > np.pi - 1e-2:
            continue
        alphas.append(a)
        betas.append(b)
        As.append(A)
        Bs.append(Bm)
    if len(alphas) < 2:
        raise ValueError("hand-eye registration needs poses that rotate about two axes")
    # Kabsch without centring: alpha ~ Rx beta
    H = np.array(betas).T @ np.array(alphas)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    Rx = Vt.T @ D @ U.T
    M = np.vstack([A[:3, :3] - np.eye(3) for A in As])
    rhs = np.concatenate([Rx @ Bm[:3, 3] - A[:3, 3] for A, Bm in zip(As, Bs, strict=True)])
    X = np.eye(4)
    X[:3, :3] = Rx
    X[:3, 3] = np.linalg.lstsq(M, rhs, rcond=None)[0]
    return X


def _frames_from_points(
    F: np.ndarray,
    p: np.ndarray,
    t: np.ndarray,
    B0: np.ndarray,
    X0: np.ndarray,
    base: bool,
    tool: bool,
) -> tuple[np.ndarray, np.ndarray, str]:
    B, X = B0.copy(), X0.copy()
    single = np.allclose(t, t[0])
    if base and tool and single and F.shape[0] >= 13:
        Phi = np.hstack([F[:, :3, 3], F[:, :3, :3].reshape(-1, 9), np.ones((F.shape[0], 1))])
        if np.linalg.matrix_rank(Phi, tol=1e-9 * np.linalg.norm(Phi)) == 13:
            Theta = np.linalg.lstsq(Phi, p, rcond=None)[0]
            Rb = project_rotation(Theta[0:3].T)
            C = Theta[3:12].reshape(3, 3, 3)  # C[i, j, :] = R_B[:, i] u_j
            u = np.einsum("ai,ija->j", Rb, C) / 3.0
            B = np.eye(4)
            B[:3, :3] = Rb
            B[:3, 3] = Theta[12]
            X = X0.copy()
            X[:3, 3] = u - X0[:3, :3] @ t[0]
            return B, X, "linear closed form (base rotation, base and tool translation)"
    method = "Kabsch (base)" if base else "linear least squares (tool)"
    for _ in range(20 if (base and tool) else 1):
        if base:
            c = np.einsum("nij,nj->ni", F[:, :3, :3], t @ X[:3, :3].T + X[:3, 3]) + F[:, :3, 3]
            B = rigid_fit(c, p)
        if tool:
            # R_B R_Fk (R_X t_k + p_X) = p_k - p_B - R_B o_k, linear in (vec R_X, p_X)
            RbRf = np.einsum("ij,njk->nik", B[:3, :3], F[:, :3, :3])
            rhs = (p - B[:3, 3] - F[:, :3, 3] @ B[:3, :3].T).ravel()
            cols_r = np.einsum("nab,nc->nabc", RbRf, t).reshape(-1, 9)  # vec row-major R_X
            A = np.hstack([cols_r, RbRf.reshape(-1, 3)])
            if np.allclose(t, 0.0):
                X[:3, 3] = np.linalg.lstsq(RbRf.reshape(-1, 3), rhs, rcond=None)[0]
            else:
                sol = np.linalg.lstsq(A, rhs, rcond=None)[0]
                X[:3, :3] = project_rotation(sol[:9].reshape(3, 3))
                X[:3, 3] = sol[9:]
    if base and tool:
        method = "alternating Kabsch (base) and linear least squares (tool)"
    return B, X, method


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def nominal_frames(model: ErrorModel) -> tuple[np.ndarray, np.ndarray]:
    """The frames before and after the chain at ``x = 0``.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        A DH model, or a camera–board model (:mod:`calibration.handeye`).

    Returns
    -------
    left : numpy.ndarray
        4x4: the robot's base, or ``W0^-1 base`` for a camera–board model.
    right : numpy.ndarray
        4x4: the robot's tool, or ``tool X0``.
    """
    robot = model.robot
    if not model.frames:
        return robot.base.copy(), robot.tool.copy()
    W0, X0 = vector_to_frame(model.frames["w0"]), vector_to_frame(model.frames["h0"])
    return np.linalg.solve(W0, robot.base), robot.tool @ X0


def frame_increments(model: ErrorModel, B: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Model error vector with the frame entries set so the frames before and after the chain
    become ``B`` and ``X`` (see :func:`nominal_frames`).

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The model; only its frame parameters that exist are set.
    B : numpy.ndarray
        Wanted frame before the chain, 4x4 [m].
    X : numpy.ndarray
        Wanted frame after the chain, 4x4 [m].

    Returns
    -------
    numpy.ndarray
        Error vector, shape (nx,): zero except the frame entries (angles wrapped to
        [-pi, pi)).
    """
    robot = model.robot
    x = np.zeros(model.nx)
    left, right = model.frame_prefixes
    if model.frames:
        pairs = (
            (left, robot.base @ np.linalg.inv(B), model.frames["w0"]),
            (right, np.linalg.solve(robot.tool, X), model.frames["h0"]),
        )
    else:
        pairs = ((left, B, frame_to_vector(robot.base)), (right, X, frame_to_vector(robot.tool)))
    for prefix, T, v0 in pairs:
        dv = frame_to_vector(T) - v0
        dv[3:] = _wrap(dv[3:])
        for k, p in enumerate(_FRAME):
            name = f"{prefix}{p}"
            if name in model.names:
                x[model.names.index(name)] = dv[k]
    return x


def register(
    model: ErrorModel,
    meas: Measurements,
    free: list[str],
    sigma_position: float = 1.0,
    sigma_rotation: float = 1.0,
) -> Registration:
    """Closed-form base/tool estimate for the frame parameters in ``free``, refined by LM over
    those parameters alone; see the module docstring.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The model (DH with base/tool, or camera–board).
    meas : calibration.measurements.Measurements
        The measurements (positions, or full poses).
    free : list of str
        The free parameters; only the frame ones (prefixes of
        :attr:`ErrorModel.frame_prefixes`) are registered.
    sigma_position : float, optional
        Position noise per axis [m] weighting the frame LM (default 1).
    sigma_rotation : float, optional
        Rotation noise per axis [rad] weighting the frame LM (default 1).

    Returns
    -------
    Registration
        Frames, the start vector, the method and the RMS before and after.

    Raises
    ------
    ValueError
        From :func:`hand_eye` when full poses with both frames free do not rotate about two
        axes.
    """
    left, right = model.frame_prefixes
    frames = [f for f in free if f.startswith((left, right))]
    base = any(f.startswith(left) for f in frames)
    tool = any(f.startswith(right) for f in frames)
    F = nominal_flange_poses(model, meas.q)
    B, X = nominal_frames(model)
    t = meas.points()
    pred0 = np.einsum("ij,njk->nik", B, F) @ X
    p0 = np.einsum("nij,nj->ni", pred0[:, :3, :3], t) + pred0[:, :3, 3]
    rms_before = float(np.sqrt(np.mean(np.sum((p0 - meas.position) ** 2, axis=1))))
    method = "none (no free frame parameters)"
    if frames:
        if meas.has_orientation:
            T = np.repeat(np.eye(4)[None], meas.count, axis=0)
            T[:, :3, :3] = meas.rotations()
            T[:, :3, 3] = meas.position - np.einsum("nij,nj->ni", T[:, :3, :3], t)
            if tool and base:
                X = hand_eye(F, T)
                method = "hand-eye AX = XB (Park-Martin) + chordal mean (base)"
            if tool and not base:
                X = chordal_mean(np.linalg.solve(np.einsum("ij,njk->nik", B, F), T))
                method = "chordal mean (tool)"
            if base:
                B = chordal_mean(T @ np.linalg.inv(X) @ np.linalg.inv(F))
                method = method if tool else "chordal mean (base)"
        else:
            B, X, method = _frames_from_points(F, meas.position, t, B, X, base, tool)
    x0 = frame_increments(model, B, X)
    if frames:
        S = selection_matrix(model, frames)
        sub = build_problem(model, meas, free=frames, sigma_position=sigma_position,
                            sigma_rotation=sigma_rotation)
        # the frame-only problem: joints nominal, frames from the closed form
        sol = solve_lm(sub, S.T @ x0, max_iterations=50)
        x0 = S @ sol.x
    pred = model.predict(meas.q, x0)
    p1 = np.einsum("nij,nj->ni", pred[:, :3, :3], t) + pred[:, :3, 3]
    rms_after = float(np.sqrt(np.mean(np.sum((p1 - meas.position) ** 2, axis=1))))
    return Registration(B, X, x0, method, rms_before, rms_after)
