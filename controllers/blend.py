"""Soft auxiliary gain blend of seed 002 (eq. 10), written once in CasADi.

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
    """``blend(K_old(n), K_new(n), t, T0, Ts) -> (K(n), Kdot(n))`` (eq. 10, clamped outside)."""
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
    """Blended gain ``K(t)`` and its rate ``K̇(t)``, both shaped like ``K_old``; ``Ts`` > 0 s."""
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
        """``(K(t), K̇(t))`` as flat arrays of length n (see :func:`blend`)."""
        self._args[0][:] = np.ravel(K_old)
        self._args[1][:] = np.ravel(K_new)
        self._args[2][0], self._args[3][0], self._args[4][0] = t, T0, Ts
        self._eval()
        return self._res[0], self._res[1]
