"""Learning-stage data of the IOIC (seed 002 eqs. 7-8): exploration and interval integrals.

Per axis and per learning interval ``[t_j, t_{j+1}]`` the rows are

    δ_xx = X⊗X(t_{j+1}) − X⊗X(t_j),   I_xx = ∫ X⊗X dτ,   I_xu = ∫ X⊗u_e dτ,

with ``X⊗X = kron(X, X)`` (length 9, column-major vec convention) and ``X⊗u_e`` (length 3).

Sampled data. The controller only sees ``X`` at communication points ``t_i`` and holds its own
output ``u_i`` over ``[t_i, t_{i+1})`` (zero-order hold). Each interval is a sum of communication
steps of length ``h_i``; per step (method ``"zoh"``, the default):

    ∫ X⊗X ≈ h_i (X_i⊗X_i + X_{i+1}⊗X_{i+1}) / 2          (trapezoid, O(h³) per step)
    ∫ X⊗u ≈ [h_i (X_i + X_{i+1}) / 2] ⊗ u_i               (exact hold; trapezoid on ∫X only)

The integrand ``X⊗u`` is smooth inside a step because ``u`` is constant there; a trapezoid over
the samples ``X_i⊗u_i`` and ``X_{i+1}⊗u_{i+1}`` (method ``"naive"``, kept for comparison only)
mixes the next step's input into this step and is O(h²) wrong per step: it biases the learned
gain by several per cent at h = 10 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

P = 3  # state size per axis
NXX = P * P
METHODS = ("zoh", "naive")


@dataclass(frozen=True)
class ExplorationParameters:
    """Sum-of-sinusoids exploration ``v_e(t)`` [m/s²] added to the behaviour policy (eq. 8).

    ``n_tones`` frequencies per axis, one drawn uniformly in each of ``n_tones`` equal sub-bands of
    ``band`` = (ω_min, ω_max) [rad/s]; random phases; each tone has amplitude
    ``amplitude / n_tones`` so ``|v_e| <= amplitude``. ``seed`` makes it reproducible.
    """

    amplitude: float = 1.0
    band: tuple[float, float] = (0.5, 10.0)
    n_tones: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        lo, hi = self.band
        if not (self.amplitude > 0 and np.isfinite(self.amplitude)):
            raise ValueError(f"exploration amplitude must be > 0 m/s², got {self.amplitude}")
        if not (0 < lo < hi and np.isfinite(hi)):
            raise ValueError(f"exploration band must be 0 < ω_min < ω_max rad/s, got {self.band}")
        if int(self.n_tones) != self.n_tones or self.n_tones < 1:
            raise ValueError(f"exploration n_tones must be a positive integer, got {self.n_tones}")


class Exploration:
    """The exploration signal for ``n_axes`` axes; all its state is plain arrays (get/set_state)."""

    def __init__(self, params: ExplorationParameters, n_axes: int) -> None:
        rng = np.random.default_rng(params.seed)
        lo, hi = params.band
        edges = np.linspace(lo, hi, params.n_tones + 1)
        u = rng.uniform(size=(n_axes, params.n_tones))
        self.omega = edges[:-1] + u * np.diff(edges)  # (n_axes, n_tones) rad/s
        self.phase = rng.uniform(0.0, 2 * np.pi, size=(n_axes, params.n_tones))
        self.weight = np.full((n_axes, params.n_tones), params.amplitude / params.n_tones)

    def __call__(self, t: float) -> np.ndarray:
        """``v_e(t)`` per axis, shape (n_axes,), m/s²."""
        return np.sum(self.weight * np.sin(self.omega * t + self.phase), axis=1)

    def get_state(self) -> dict:
        return {
            "omega": self.omega.copy(),
            "phase": self.phase.copy(),
            "weight": self.weight.copy(),
        }

    def set_state(self, state: dict) -> None:
        for key in ("omega", "phase", "weight"):
            value = np.array(state[key], dtype=float)
            if value.shape != getattr(self, key).shape:
                raise ValueError(
                    f"exploration state '{key}' must have shape {getattr(self, key).shape}, "
                    f"got {value.shape}"
                )
            setattr(self, key, value)


class IntervalCollector:
    """Streams sampled ``(X_i, u_i)`` into the rows δ_xx, I_xx, I_xu for ``n_axes`` axes.

    Call :meth:`start` with the first sample, then :meth:`add_step` once per communication step;
    :meth:`close_interval` ends the current interval (a new one starts at the last sample).
    """

    _KEYS = ("delta_xx", "I_xx", "I_xu", "acc_xx", "acc_xu", "xx_start", "n_rows")

    def __init__(self, n_axes: int, n_intervals: int, method: str = "zoh") -> None:
        if method not in METHODS:
            raise ValueError(f"integration method must be one of {METHODS}, got '{method}'")
        self.method = method
        self.n_axes = n_axes
        self.n_intervals = n_intervals
        self.delta_xx = np.zeros((n_axes, n_intervals, NXX))
        self.I_xx = np.zeros((n_axes, n_intervals, NXX))
        self.I_xu = np.zeros((n_axes, n_intervals, P))
        self.acc_xx = np.zeros((n_axes, NXX))
        self.acc_xu = np.zeros((n_axes, P))
        self.xx_start = np.zeros((n_axes, NXX))
        self.n_rows = 0

    @staticmethod
    def _kron(X: np.ndarray) -> np.ndarray:
        """Row-wise X⊗X for X of shape (n_axes, 3) -> (n_axes, 9)."""
        return (X[:, :, None] * X[:, None, :]).reshape(X.shape[0], NXX)

    def start(self, X0: np.ndarray) -> None:
        self.xx_start = self._kron(X0)
        self.acc_xx[:] = 0.0
        self.acc_xu[:] = 0.0

    def add_step(
        self, X0: np.ndarray, X1: np.ndarray, u0: np.ndarray, u1: np.ndarray, h: float
    ) -> None:
        """Add one step ``[t_i, t_i + h]``: samples X0, X1 (n_axes, 3), held input u0 (n_axes,).

        ``u1`` (the input computed at ``t_i + h``) is used only by the ``"naive"`` method.
        """
        self.acc_xx += 0.5 * h * (self._kron(X0) + self._kron(X1))
        if self.method == "zoh":
            self.acc_xu += 0.5 * h * (X0 + X1) * u0[:, None]
        else:
            self.acc_xu += 0.5 * h * (X0 * u0[:, None] + X1 * u1[:, None])

    def close_interval(self, X_end: np.ndarray) -> None:
        """Store the row of the interval that ends at sample ``X_end`` and start the next one."""
        if self.n_rows >= self.n_intervals:
            raise RuntimeError(f"all {self.n_intervals} learning intervals are already collected")
        xx_end = self._kron(X_end)
        j = self.n_rows
        self.delta_xx[:, j] = xx_end - self.xx_start
        self.I_xx[:, j] = self.acc_xx
        self.I_xu[:, j] = self.acc_xu
        self.n_rows += 1
        self.xx_start = xx_end
        self.acc_xx[:] = 0.0
        self.acc_xu[:] = 0.0

    @property
    def full(self) -> bool:
        return self.n_rows >= self.n_intervals

    def rows(self, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(δ_xx (l, 9), I_xx (l, 9), I_xu (l, 3))`` of one axis (rows collected so far)."""
        n = self.n_rows
        return (
            self.delta_xx[axis, :n].copy(),
            self.I_xx[axis, :n].copy(),
            self.I_xu[axis, :n].copy(),
        )

    def get_state(self) -> dict:
        return {k: np.array(getattr(self, k), dtype=float) for k in self._KEYS}

    def set_state(self, state: dict) -> None:
        for key in self._KEYS:
            if key == "n_rows":
                self.n_rows = int(state[key])
                continue
            value = np.array(state[key], dtype=float)
            if value.shape != getattr(self, key).shape:
                raise ValueError(
                    f"collector state '{key}' must have shape {getattr(self, key).shape}, "
                    f"got {value.shape}"
                )
            setattr(self, key, value)
