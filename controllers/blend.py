"""Soft auxiliary gain blend of Liu et al. (2025), eq. 10, written once in CasADi.

Over ``T_s = T_1 - T_0`` seconds the gain moves from ``K_old`` to ``K_new`` as

    K(t) = (K_old + K_new)/2 + (K_old - K_new)/2 · cos(π (t - T_0)/T_s),

held at ``K_old`` before ``T_0`` and at ``K_new`` after ``T_0 + T_s``. ``K̇(t)`` (1/s times the gain
unit) is the CasADi derivative of the same expression; it is zero at both ends, so the extended
``K(t)`` is C¹.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np


@cache
def blend_function(n: int = 3) -> ca.Function:
    """``blend(K_old(n), K_new(n), t, T0, Ts) -> (K(n), Kdot(n))`` (eq. 10, clamped outside).

    Parameters
    ----------
    n : int, optional
        Number of gain entries blended elementwise (default 3: one axis of the IOIC).

    Returns
    -------
    casadi.Function
        Inputs ``K_old``, ``K_new`` (n, any gain unit), ``t``, ``T0``, ``Ts`` [s]; outputs ``K``
        (n, the gain unit) and ``Kdot`` (n, gain unit per s). Built once per ``n``.
    """
    K_old, K_new = ca.SX.sym("K_old", n), ca.SX.sym("K_new", n)
    t, T0, Ts = ca.SX.sym("t"), ca.SX.sym("T0"), ca.SX.sym("Ts")
    s = ca.fmin(ca.fmax((t - T0) / Ts, 0), 1)
    K = (K_old + K_new) / 2 + (K_old - K_new) / 2 * ca.cos(ca.pi * s)
    Kdot = ca.jacobian(K, t)
    return ca.Function(
        "blend",
        [K_old, K_new, t, T0, Ts],
        [K, Kdot],
        ["K_old", "K_new", "t", "T0", "Ts"],
        ["K", "Kdot"],
    )


def blend(K_old, K_new, t: float, T0: float, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Blended gain ``K(t)`` and its rate ``K̇(t)``, both shaped like ``K_old`` (eq. 10).

    Parameters
    ----------
    K_old : array_like
        The gain before ``T0`` (any shape, any unit).
    K_new : array_like
        The gain after ``T0 + Ts``, same shape as ``K_old``.
    t : float
        Time [s].
    T0 : float
        Start of the blend [s].
    Ts : float
        Duration of the blend [s], > 0.

    Returns
    -------
    K : numpy.ndarray
        ``K(t)``, shaped like ``K_old``.
    Kdot : numpy.ndarray
        ``dK/dt`` [gain unit / s], shaped like ``K_old``; zero outside ``(T0, T0 + Ts)``.

    Raises
    ------
    ValueError
        When ``Ts`` is not positive or ``K_old`` and ``K_new`` differ in shape.

    Examples
    --------
    Half-way the gain is the mean, moving at its fastest, ``π/2 (K_new − K_old)/T_s``:

    >>> import numpy as np
    >>> from controllers.blend import blend
    >>> K, Kdot = blend([40.0, 10.0], [260.0, 23.0], t=1.5, T0=1.0, Ts=1.0)
    >>> K.round(9).tolist(), Kdot.round(9).tolist()
    ([150.0, 16.5], [345.575191895, 20.420352248])
    >>> (np.pi / 2 * np.array([220.0, 13.0])).round(9).tolist()
    [345.575191895, 20.420352248]
    >>> [v.tolist() for v in blend([40.0, 10.0], [260.0, 23.0], t=2.5, T0=1.0, Ts=1.0)]
    [[260.0, 23.0], [0.0, 0.0]]
    """
    if not Ts > 0:
        raise ValueError(f"blend duration T_s must be > 0 s, got {Ts}")
    K_old = np.asarray(K_old, dtype=float)
    K_new = np.asarray(K_new, dtype=float)
    if K_old.shape != K_new.shape:
        raise ValueError(
            f"K_old and K_new must have the same shape, got {K_old.shape}, {K_new.shape}"
        )
    K, Kdot = blend_function(K_old.size)(K_old.ravel(), K_new.ravel(), t, T0, Ts)
    return K.full().reshape(K_old.shape), Kdot.full().reshape(K_old.shape)


class BlendEvaluator:
    """Fast repeated evaluation of :func:`blend_function` on preallocated buffers (~1 µs a call).

    Uses CasADi's ``Function.buffer()``; the returned arrays are reused by the next call, so copy
    them to keep them.

    Parameters
    ----------
    n : int
        Number of gain entries (``3 n_axes`` for the IOIC).
    """

    def __init__(self, n: int) -> None:
        self._args = [np.zeros(n), np.zeros(n), np.zeros(1), np.zeros(1), np.zeros(1)]
        self._res = [np.zeros(n), np.zeros(n)]
        self._buf, self._eval = blend_function(n).buffer()
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, K_old, K_new, t: float, T0: float, Ts: float):
        """``(K(t), K̇(t))`` as flat arrays of length n (see :func:`blend`).

        Parameters
        ----------
        K_old : array_like
            The gain before ``T0``, ``n`` entries.
        K_new : array_like
            The gain after ``T0 + Ts``, ``n`` entries.
        t : float
            Time [s].
        T0 : float
            Start of the blend [s].
        Ts : float
            Duration of the blend [s], > 0 (not checked here).

        Returns
        -------
        K : numpy.ndarray
            ``K(t)``, (n,), a buffer reused by the next call.
        Kdot : numpy.ndarray
            ``dK/dt``, (n,), a buffer reused by the next call.
        """
        self._args[0][:] = np.ravel(K_old)
        self._args[1][:] = np.ravel(K_new)
        self._args[2][0], self._args[3][0], self._args[4][0] = t, T0, Ts
        self._eval()
        return self._res[0], self._res[1]
