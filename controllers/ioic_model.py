"""The IOIC outer-loop model of Liu et al. (2025), per task-space axis: impedance (eq. 1), its
state-feedback form (eq. 5) and the augmented error dynamics (eqs. 3-4) derived from the human
arm model.

Conventions (SI): ``e`` tracking error [m], ``ė`` [m/s], ``f`` interaction force [N]; the augmented
state is ``X = [e, ė, f]`` and the outer-loop input is ``u_e = ë`` [m/s²]. Impedance parameters:
``M_d`` [kg], ``B_d`` [N·s/m], ``K_d`` [N/m]. Gains ``K = [K_d/M_d, B_d/M_d, 1/M_d]`` with
``u_e = -K X`` (eq. 5).

The impedance model (eq. 1) is written once, as a CasADi expression; the gain of eq. 5 is its
Jacobian (not a second formula). The outer-loop ``A, B`` are the Jacobians of ``Ẋ = [ė, u_e,
ḟ(f, e)]`` with ``ḟ`` taken from :mod:`plant.human` (``e`` enters as the human's position error
``x_d - x``), which reproduces eq. 4: ``A = [[0,1,0],[0,0,0],[K_c/K_h, 0, -K_f/K_h]]``,
``B = [0, 1, 0]ᵀ``.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from plant.human import human_force_rate_function

N_STATE = 3  # p: X = [e, ė, f]
N_INPUT = 1  # r: u_e = ë


@cache
def impedance_functions() -> tuple[ca.Function, ca.Function, ca.Function]:
    """CasADi functions of the scalar impedance model (one axis).

    - ``impedance_acceleration(X, M_d, B_d, K_d) -> edd``: eq. 1 solved for ë,
      ``M_d ë + B_d ė + K_d e = -f``.
    - ``gain_from_impedance(M_d, B_d, K_d) -> K (1x3)``: ``K = -∂ë/∂X`` of eq. 1 (eq. 5).
    - ``impedance_from_gain(K) -> [M_d, B_d, K_d]``: the inverse of eq. 5.

    Returns
    -------
    tuple of casadi.Function
        ``(impedance_acceleration, gain_from_impedance, impedance_from_gain)``, built once.
    """
    X = ca.SX.sym("X", N_STATE)
    M_d, B_d, K_d = ca.SX.sym("M_d"), ca.SX.sym("B_d"), ca.SX.sym("K_d")
    e, ed, f = X[0], X[1], X[2]
    edd = -(B_d * ed + K_d * e + f) / M_d
    acc = ca.Function(
        "impedance_acceleration", [X, M_d, B_d, K_d], [edd], ["X", "M_d", "B_d", "K_d"], ["edd"]
    )
    K = -ca.jacobian(edd, X)  # independent of X: eq. 1 is linear in X
    gain = ca.Function(
        "gain_from_impedance", [M_d, B_d, K_d], [ca.densify(K)], ["M_d", "B_d", "K_d"], ["K"]
    )
    Ks = ca.SX.sym("K", 1, N_STATE)
    mbk = ca.vertcat(1 / Ks[2], Ks[1] / Ks[2], Ks[0] / Ks[2])
    inv = ca.Function("impedance_from_gain", [Ks], [mbk], ["K"], ["M_B_K"])
    return acc, gain, inv


def gain_from_impedance(M_d, B_d, K_d) -> np.ndarray:
    """Feedback gain(s) ``K = [K_d/M_d, B_d/M_d, 1/M_d]`` of eq. 5.

    Parameters
    ----------
    M_d : float or array_like
        Apparent mass [kg], > 0; a scalar or one per axis (n_axes,).
    B_d : float or array_like
        Damping [N·s/m], broadcast with ``M_d``.
    K_d : float or array_like
        Stiffness [N/m], broadcast with ``M_d``.

    Returns
    -------
    numpy.ndarray
        ``K`` [1/s², 1/s, m/(N·s²)]: shape (3,) for scalars, (n_axes, 3) for arrays.

    Raises
    ------
    ValueError
        When an ``M_d`` is not a finite positive mass.

    Examples
    --------
    The initial impedance of the HRI scenario, 5 kg, 50 N·s/m, 200 N/m, and back:

    >>> from controllers.ioic_model import gain_from_impedance, impedance_from_gain
    >>> K0 = gain_from_impedance(5.0, 50.0, 200.0)
    >>> K0.round(12).tolist()
    [40.0, 10.0, 0.2]
    >>> [round(v, 9) for v in impedance_from_gain(K0)]
    [5.0, 50.0, 200.0]
    """
    M_d, B_d, K_d = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (M_d, B_d, K_d)))
    if np.any(~np.isfinite(M_d)) or np.any(M_d <= 0):
        raise ValueError(f"M_d must be a positive mass in kg, got {M_d.tolist()}")
    _, gain, _ = impedance_functions()
    flat = [
        gain(m, b, k).full().ravel()
        for m, b, k in zip(M_d.ravel(), B_d.ravel(), K_d.ravel(), strict=True)
    ]
    return np.array(flat).reshape(M_d.shape + (N_STATE,))


def impedance_from_gain(K) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(M_d, B_d, K_d)`` from gain(s) ``K`` of shape (3,) or (n_axes, 3): the inverse of eq. 5.

    Parameters
    ----------
    K : array_like
        Gain(s) ``[K_d/M_d, B_d/M_d, 1/M_d]``, shape (3,) or (n_axes, 3); ``K[..., 2] = 1/M_d``
        must be > 0.

    Returns
    -------
    M_d : float or numpy.ndarray
        Apparent mass [kg]: a float for a single gain, (n_axes,) otherwise.
    B_d : float or numpy.ndarray
        Damping [N·s/m].
    K_d : float or numpy.ndarray
        Stiffness [N/m].

    Raises
    ------
    ValueError
        When ``K`` does not end in 3 entries, is not finite, or has ``K[..., 2] <= 0``.
    """
    K = np.asarray(K, dtype=float)
    if K.shape[-1:] != (N_STATE,):
        raise ValueError(f"K must have shape (3,) or (n_axes, 3), got {K.shape}")
    if np.any(K[..., 2] <= 0) or not np.all(np.isfinite(K)):
        raise ValueError(
            f"K[2] = 1/M_d must be positive (a positive apparent mass), got K = {K.tolist()}"
        )
    _, _, inv = impedance_functions()
    out = np.array([inv(k.reshape(1, N_STATE)).full().ravel() for k in K.reshape(-1, N_STATE)])
    if K.ndim == 1:
        return float(out[0, 0]), float(out[0, 1]), float(out[0, 2])
    out = out.reshape(K.shape[:-1] + (3,))
    return out[..., 0], out[..., 1], out[..., 2]


@cache
def outer_loop_function() -> ca.Function:
    """CasADi ``outer_loop(K_h, K_f, K_c, d) -> (A 3x3, B 3x1)``: Jacobians of the dynamics.

    ``d`` [s] is a delay of the human's perception, to first order: the human reacts to
    ``e(t − d) ≈ e − d ė`` (``d = 0``: eq. 4).

    Returns
    -------
    casadi.Function
        Inputs ``K_h`` [s], ``K_f`` [-], ``K_c`` [N/m], ``d`` [s]; outputs ``A`` (3x3) and ``B``
        (3x1) on ``X = [e, ė, f]``, ``u_e = ë``. Built once.
    """
    X = ca.SX.sym("X", N_STATE)
    u = ca.SX.sym("u_e", N_INPUT)
    K_h, K_f, K_c, d = ca.SX.sym("K_h"), ca.SX.sym("K_f"), ca.SX.sym("K_c"), ca.SX.sym("d")
    fdot = human_force_rate_function(1)(X[2], X[0] - d * X[1], 0.0, K_h, K_f, K_c)
    Xdot = ca.vertcat(X[1], u, fdot)
    A = ca.densify(ca.jacobian(Xdot, X))
    B = ca.densify(ca.jacobian(Xdot, u))
    return ca.Function(
        "outer_loop", [K_h, K_f, K_c, d], [A, B], ["K_h", "K_f", "K_c", "d"], ["A", "B"]
    )


def outer_loop_matrices(
    K_h: float, K_f: float, K_c: float, human_delay: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Outer-loop ``(A (3,3), B (3,1))`` of one axis; human K_h [s], K_f [-], K_c [N/m].

    Parameters
    ----------
    K_h : float
        Human time constant [s], > 0.
    K_f : float
        Human force feedback [-], >= 0.
    K_c : float
        Human arm stiffness [N/m], > 0.
    human_delay : float, optional
        The human perceives the error that late [s] (first order, :func:`outer_loop_function`);
        a simulated human that samples and holds the robot position over a communication step
        ``h`` has, on average, ``h/2``. Default 0 (eq. 4).

    Returns
    -------
    A : numpy.ndarray
        (3, 3) on ``X = [e (m), ė (m/s), f (N)]``.
    B : numpy.ndarray
        (3, 1) for ``u_e = ë`` [m/s²].

    Raises
    ------
    ValueError
        When a constant is not finite or out of its range, or ``human_delay`` is negative.

    Examples
    --------
    Eq. 4 for ``K_h = 0.2 s``, ``K_f = 1``, ``K_c = 500 N/m``: the last row is
    ``[K_c/K_h, 0, -K_f/K_h]``:

    >>> from controllers.ioic_model import outer_loop_matrices
    >>> A, B = outer_loop_matrices(0.2, 1.0, 500.0)
    >>> (A + 0.0).tolist(), B.ravel().tolist()
    ([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [2500.0, 0.0, -5.0]], [0.0, 1.0, 0.0])
    """
    if not (np.isfinite(human_delay) and human_delay >= 0):
        raise ValueError(f"human_delay must be finite and >= 0 s, got {human_delay}")
    for name, v, ok in (
        ("K_h", K_h, K_h > 0),
        ("K_f", K_f, K_f >= 0),
        ("K_c", K_c, K_c > 0),
    ):
        if not (np.isfinite(v) and ok):
            need = "> 0" if name != "K_f" else ">= 0"
            raise ValueError(f"human constant {name} must be finite and {need}, got {v}")
    A, B = outer_loop_function()(K_h, K_f, K_c, human_delay)
    return A.full(), B.full()
