"""Learning-stage data of the IOIC (Liu et al. 2025, eqs. 7-8): exploration and the data rule.

Per axis the rows of each learning interval are those of :mod:`controllers.pi_data` for ``n = 3``
states ``X = [e, ė, f]`` and ``m = 1`` input, collected with the ``"zoh"`` rule.

The input in the data is the **realised** error acceleration, not the commanded one. The IOIC
commands ``u_e`` at ``t_i``, but the robot follows it through the inner loop (IK + NTSM, one or
two communication steps of delay in a co-simulation, and its tracking lag), so the acceleration
that drives ``X`` over ``[t_i, t_{i+1}]`` differs from the command. The learner needs the input
that makes ``Ẋ = A X + B u`` true; with ``B = [0, 1, 0]ᵀ`` that input is ``ë``, and its mean over
the step is known from two samples without a model::

    u_i = (ė_{i+1} − ė_i) / h_i          (realised, held over the step)

With it the Bellman equations of the data hold to the trapezoid's ``O(h²)``, whatever the inner
loop does (delays, lag, model error); with the command instead, the learned gain is off by
2-6 % at 10 ms (differently on each axis, as each axis' inner-loop response differs) and can fail.
On an ideal inner loop (``x = x_r``) the two inputs are equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers import defaults


@dataclass(frozen=True)
class ExplorationParameters:
    """Sum-of-sinusoids exploration ``v_e(t)`` [m/s²] added to the behaviour policy (eq. 8).

    ``n_tones`` frequencies per axis, one drawn uniformly in each of ``n_tones`` equal sub-bands of
    ``band`` = (ω_min, ω_max) [rad/s]; random phases; each tone has amplitude
    ``amplitude / n_tones`` so ``|v_e| <= amplitude``; ``amplitude`` is one value for every axis
    or a tuple with one per axis. ``seed`` makes it reproducible.

    Parameters
    ----------
    amplitude : float or tuple of float, optional
        Peak of ``v_e`` [m/s²], > 0, for every axis or one per axis (default 1 m/s²).
    band : tuple of float, optional
        ``(ω_min, ω_max)`` [rad/s], ``0 < ω_min < ω_max`` (default 0.5-10 rad/s).
    n_tones : int, optional
        Tones per axis, >= 1 (default 8).
    seed : int, optional
        Seed of the frequencies and phases (default 0).

    Raises
    ------
    ValueError
        When a value is out of its range (the message names it).
    """

    amplitude: float | tuple[float, ...] = defaults.EXPLORATION["amplitude"]
    band: tuple[float, float] = defaults.EXPLORATION["band"]
    n_tones: int = defaults.EXPLORATION["n_tones"]
    seed: int = defaults.EXPLORATION["seed"]

    def __post_init__(self) -> None:
        lo, hi = self.band
        amp = np.atleast_1d(np.asarray(self.amplitude, dtype=float))
        if amp.ndim != 1 or not (np.all(amp > 0) and np.all(np.isfinite(amp))):
            raise ValueError(f"exploration amplitude must be > 0 m/s², got {self.amplitude}")
        if not (0 < lo < hi and np.isfinite(hi)):
            raise ValueError(f"exploration band must be 0 < ω_min < ω_max rad/s, got {self.band}")
        if int(self.n_tones) != self.n_tones or self.n_tones < 1:
            raise ValueError(f"exploration n_tones must be a positive integer, got {self.n_tones}")


class Exploration:
    """The exploration signal for ``n_axes`` axes; all its state is plain arrays (get/set_state).

    Calling it at ``t`` [s] gives ``v_e(t)`` per axis [m/s²], shape (n_axes,).

    Parameters
    ----------
    params : ExplorationParameters
        Amplitude, band, tone count and seed.
    n_axes : int
        Number of axes (each gets its own frequencies and phases).

    Raises
    ------
    ValueError
        When ``params.amplitude`` has neither 1 nor ``n_axes`` values.

    Examples
    --------
    The signal never exceeds its amplitude, and the same seed gives the same signal:

    >>> import numpy as np
    >>> from controllers.ioic_data import Exploration, ExplorationParameters
    >>> v_e = Exploration(ExplorationParameters(amplitude=(1.0, 0.5)), n_axes=2)
    >>> samples = np.array([v_e(t) for t in np.arange(0.0, 20.0, 0.01)])
    >>> bool(np.all(np.abs(samples) <= [1.0, 0.5]))
    True
    >>> again = Exploration(ExplorationParameters(amplitude=(1.0, 0.5)), n_axes=2)
    >>> bool(np.array_equal(again(3.7), v_e(3.7)))
    True
    """

    def __init__(self, params: ExplorationParameters, n_axes: int) -> None:
        rng = np.random.default_rng(params.seed)
        lo, hi = params.band
        edges = np.linspace(lo, hi, params.n_tones + 1)
        u = rng.uniform(size=(n_axes, params.n_tones))
        self.omega = edges[:-1] + u * np.diff(edges)  # (n_axes, n_tones) rad/s
        self.phase = rng.uniform(0.0, 2 * np.pi, size=(n_axes, params.n_tones))
        amp = np.atleast_1d(np.asarray(params.amplitude, dtype=float))
        if amp.size not in (1, n_axes):
            raise ValueError(
                f"exploration amplitude has {amp.size} values, expected 1 or {n_axes} "
                "(one per axis)"
            )
        self.weight = np.repeat(
            (np.broadcast_to(amp, (n_axes,)) / params.n_tones)[:, None], params.n_tones, axis=1
        )

    def __call__(self, t: float) -> np.ndarray:
        """``v_e(t)`` per axis, shape (n_axes,), m/s²."""
        return np.sum(self.weight * np.sin(self.omega * t + self.phase), axis=1)

    def get_state(self) -> dict:
        """The signal's arrays: tone frequencies, phases and amplitudes.

        Returns
        -------
        dict of str to numpy.ndarray
            ``omega`` [rad/s], ``phase`` [rad] and ``weight`` [m/s²], each (n_axes, n_tones).
        """
        return {
            "omega": self.omega.copy(),
            "phase": self.phase.copy(),
            "weight": self.weight.copy(),
        }

    def set_state(self, state: dict) -> None:
        """Restore the arrays of :meth:`get_state`.

        Parameters
        ----------
        state : dict
            ``omega``, ``phase`` and ``weight``, each of shape (n_axes, n_tones).

        Raises
        ------
        ValueError
            When an array has another shape.
        """
        for key in ("omega", "phase", "weight"):
            value = np.array(state[key], dtype=float)
            if value.shape != getattr(self, key).shape:
                raise ValueError(
                    f"exploration state '{key}' must have shape {getattr(self, key).shape}, "
                    f"got {value.shape}"
                )
            setattr(self, key, value)


def realised_input(X_prev, X, h: float):
    """Mean error acceleration ``(ė(t+h) − ė(t)) / h`` per axis [m/s²] (module docstring).

    Parameters
    ----------
    X_prev : numpy.ndarray
        Samples ``[e, ė, f]`` per axis at ``t``, shape (n_axes, 3) [m, m/s, N].
    X : numpy.ndarray
        Samples at ``t + h``, same shape.
    h : float
        The step between them [s].

    Returns
    -------
    numpy.ndarray
        The realised ``ë`` held over the step [m/s²], (n_axes,).

    Examples
    --------
    >>> import numpy as np
    >>> from controllers.ioic_data import realised_input
    >>> realised_input(np.array([[0.0, 0.10, 0.0]]), np.array([[0.0, 0.12, 0.0]]), 0.01)
    array([2.])
    """
    return (X[:, 1] - X_prev[:, 1]) / h
