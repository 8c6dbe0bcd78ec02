"""Iterative optimal impedance controller (IOIC), the outer loop of Liu et al. (2025), eqs. 1-10.

Per task-space axis the controller feeds back ``X = [e (m), ė (m/s), f (N)]`` and outputs the
error acceleration ``u_e = ë`` [m/s²] that the impedance trajectory follows (held by the caller
until the next communication point). Axes are independent (three by default).

It is a sampled, step-wise object, driven at communication points as an FMU would drive it:

1. ``LEARNING`` for ``n_intervals`` intervals of ``interval`` seconds: ``u_e = −K₀X + v_e(t)``
   (behaviour policy, eq. 8). Per step the rows δ_xx, I_xx, I_xu take the samples ``X_i,
   X_{i+1}`` and the *realised* input ``(ė_{i+1} − ė_i)/h`` with the ``"zoh"`` rule
   (:mod:`controllers.ioic_data`, :mod:`controllers.pi_data`); an interval closes at the first
   sample with ``t − t_start >= interval − h/2``.
2. ``ITERATE``: per axis the data-driven policy iteration of :mod:`controllers.policy_iteration`
   (rank check, column-scaled least squares, stop on ``‖ΔP‖ <= tol ‖P‖``, verdict from the
   Bellman residual), at most ``iterations_per_step`` iterations per call (default: all at once,
   so this phase lasts no communication step); ``u_e = −K₀X`` meanwhile.
3. ``BLENDING`` over ``T_s`` seconds from ``K₀`` to the accepted gain (eq. 10,
   :mod:`controllers.blend`); ``u_e = −K(t)X``; ends at the first sample with
   ``t >= T₀ + T_s − h/2``.
4. ``CONVERGED``: ``u_e = −K*X``.

Fallback: an axis whose iteration does not converge (``PolicyIterationResult.converged``) or
whose learned gain does not stabilise its nominal model keeps ``K₀``; the reason goes to
:attr:`IoicController.messages` (the FMU logs them at warning level), to a Python warning and to
:attr:`IoicController.learning_failed` (an FMU output).

Time: the controller counts its steps. With the step ``h`` of its first step, the ``k``-th
sample is taken at ``t₀ + k h`` when the host's ``t`` is within ``1e-6 h`` of it, so a host that
accumulates ``t += h`` and one that passes ``t = k h`` give bit-identical results; a host with
varying steps is used with its own ``t``.

:meth:`IoicController.get_state` / :meth:`set_state` capture everything (buffers, indices, phase,
blend start, exploration tones, iteration history) as plain numpy arrays and numbers, so an FMU's
state get/set/serialise is exact. The controller is model-free: the human constants in
:class:`AxisParameters` are the nominal model used only to check ``K₀`` and for reports.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from controllers import defaults, lqr
from controllers.blend import BlendEvaluator, blend
from controllers.ioic_data import Exploration, ExplorationParameters, realised_input
from controllers.ioic_model import (
    gain_from_impedance,
    impedance_from_gain,
    outer_loop_matrices,
)
from controllers.pi_data import DataCollector
from controllers.policy_iteration import (
    IterationStep,
    PolicyIteration,
    PolicyIterationWarning,
)

__all__ = [
    "AxisParameters",
    "blend",
    "ExplorationParameters",
    "IoicController",
    "IoicParameters",
    "Phase",
    "gain_from_impedance",
    "impedance_from_gain",
    "outer_loop_matrices",
]


def _frozen_array(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"IOIC parameter {name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"IOIC parameter {name} contains NaN or infinite entries")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class AxisParameters:
    """One task-space axis: nominal human (eq. 2), cost (eq. 6) and initial gain (eq. 8).

    Defaults (the HRI scenario's outer loop): a human with time constant ``K_h = 0.2 s``,
    ``K_f = 1`` and arm stiffness ``K_c = 500 N/m`` (the ranges of Modares et al. 2016 and the HRI
    literature: K_h 0.1-1 s, K_c 100-1000 N/m); ``Q = diag(100, 1, 0.1)`` on ``[e, ė, f]``
    (tracking error in m, its rate, human force in N: effort dominates) and ``R = 0.1`` on ``ë``.
    The optimal impedance of these is ``M_d ≈ 2.09 kg, B_d ≈ 48.2 N·s/m, K_d ≈ 545 N/m``
    (K* ≈ [261.3, 23.08, 0.4793]). ``K₀`` is the impedance ``M_d = 5 kg, B_d = 50 N·s/m,
    K_d = 200 N/m`` (K₀ = [40, 10, 0.2]), stabilising with closed-loop poles −1.35 ± 7.42j, −12.3.

    Parameters
    ----------
    K_h : float, optional
        Nominal human time constant [s] (default 0.2 s).
    K_f : float, optional
        Nominal human force feedback [-] (default 1).
    K_c : float, optional
        Nominal human arm stiffness [N/m] (default 500 N/m).
    Q : numpy.ndarray, optional
        Cost weight (3, 3) on ``X = [e (m), ė (m/s), f (N)]``, symmetric PSD (default
        ``diag(100, 1, 0.1)``).
    R : float, optional
        Cost weight on ``u_e = ë`` (in m/s²), > 0 (default 0.1).
    K0 : numpy.ndarray, optional
        Initial gain (3,) [1/s², 1/s, m/(N·s²)] (default that of 5 kg, 50 N·s/m, 200 N/m); it
        must stabilise the nominal model.

    Raises
    ------
    ValueError
        When ``Q`` or ``K0`` has the wrong shape or NaN, ``Q``/``R`` are not valid weights, or
        ``K0`` does not stabilise the nominal outer loop.
    """

    K_h: float = defaults.HUMAN["K_h"]
    K_f: float = defaults.HUMAN["K_f"]
    K_c: float = defaults.HUMAN["K_c"]
    Q: np.ndarray = field(default_factory=lambda: np.diag(defaults.COST_Q_DIAG))
    R: float = defaults.COST_R
    K0: np.ndarray = field(default_factory=lambda: gain_from_impedance(*defaults.K0_IMPEDANCE))

    def __post_init__(self) -> None:
        object.__setattr__(self, "Q", _frozen_array(self.Q, (3, 3), "Q"))
        object.__setattr__(self, "K0", _frozen_array(np.ravel(self.K0), (3,), "K0"))
        object.__setattr__(self, "R", float(self.R))
        A, B = outer_loop_matrices(self.K_h, self.K_f, self.K_c)
        lqr.check_weights(self.Q, np.array([[self.R]]))
        lqr.check_stabilising_gain(A, B, self.K0.reshape(1, 3), "K0")

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Nominal outer-loop ``(A, B)`` of this axis (from :mod:`plant.human`).

        Returns
        -------
        A : numpy.ndarray
            (3, 3), eq. 4.
        B : numpy.ndarray
            (3, 1), ``[0, 1, 0]ᵀ``.
        """
        return outer_loop_matrices(self.K_h, self.K_f, self.K_c)

    def optimal_gain(self, human_delay: float = 0.0) -> np.ndarray:
        """python-control's continuous K* (shape (3,)) for the nominal model.

        python-control is imported on the first call (:func:`controllers.lqr.lqr_reference`).

        Parameters
        ----------
        human_delay : float, optional
            For the model with the human perceiving ``e`` that late [s]
            (:func:`controllers.ioic_model.outer_loop_matrices`); default 0.

        Returns
        -------
        numpy.ndarray
            ``K*`` (3,) [1/s², 1/s, m/(N·s²)].
        """
        A, B = outer_loop_matrices(self.K_h, self.K_f, self.K_c, human_delay)
        K, _, _ = lqr.lqr_reference(A, B, self.Q, np.array([[self.R]]))
        return K.ravel()

    def sampled_gain(self, h: float) -> np.ndarray:
        """The sampled-data optimum (shape (3,)) at the step ``h`` [s].

        See :func:`controllers.lqr.sampled_data_lqr`.

        Parameters
        ----------
        h : float
            Sampling step [s], > 0.

        Returns
        -------
        numpy.ndarray
            ``K_d`` (3,) for ``u_e`` held over each step.
        """
        A, B = self.matrices()
        K, _ = lqr.sampled_data_lqr(A, B, self.Q, np.array([[self.R]]), h)
        return K.ravel()

    def references(self, h: float) -> dict[str, np.ndarray]:
        """The gains a learner in a loop sampled at ``h`` [s] is compared with.

        - ``"continuous"``: the continuous LQR gain K* of the nominal model;
        - ``"sampled"``: the sampled-data optimum (ZOH plant, exactly discretised cost);
        - ``"data"``: the continuous LQR gain of the plant the data come from in a co-simulation
          whose human samples and holds the robot position (a perception delay of ``h/2``):
          what the data-driven iteration converges to (it learns the continuous optimum of the
          plant that produced the data, off-policy, whatever the held input).

        Parameters
        ----------
        h : float
            Communication step of the loop [s], > 0.

        Returns
        -------
        dict of str to numpy.ndarray
            ``"continuous"``, ``"sampled"`` and ``"data"``, gains of shape (3,).
        """
        return {
            "continuous": self.optimal_gain(),
            "sampled": self.sampled_gain(h),
            "data": self.optimal_gain(human_delay=h / 2),
        }


@dataclass(frozen=True, eq=False)
class IoicParameters:
    """All IOIC settings; defaults from :mod:`controllers.defaults`.

    ``interval`` [s] × ``n_intervals`` is the learning window (default 0.1 s × 40 = 4 s, 9 needed
    for the rank condition); ``exploration`` the sum of sinusoids (default 1 m/s² peak, 8 tones in
    0.5-10 rad/s); ``T_s`` [s] the blend duration; ``tol`` the relative stop criterion
    ``‖P_k − P_{k−1}‖_F <= tol ‖P_k‖_F``; ``rank_rtol``, ``residual_tol`` and ``cond_warn`` those
    of :class:`controllers.policy_iteration.PolicyIteration`.

    Parameters
    ----------
    axes : tuple of AxisParameters, optional
        One per task-space axis, at least one (default three default axes).
    interval : float, optional
        Length of a learning interval [s], > 0 (default 0.1 s).
    n_intervals : int, optional
        Learning intervals, >= 9 (default 40).
    exploration : ExplorationParameters, optional
        The exploration signal (default 1 m/s², 8 tones in 0.5-10 rad/s).
    T_s : float, optional
        Blend duration [s], > 0 (default 1 s).
    tol : float, optional
        Relative stop criterion of the iteration (default 1e-6).
    max_iter : int, optional
        Most iterations, >= 2 (default 30).
    iterations_per_step : int, optional
        Iterations per communication step in the ITERATE phase, >= 1 (default 30: all at
        once).
    rank_rtol : float, optional
        Relative rank tolerance, in (0, 1) (default 1e-12).
    residual_tol : float, optional
        Largest Bellman residual of an accepted gain (default 1e-2).
    cond_warn : float, optional
        Data condition number above which to warn, > 1 (default 1e8).

    Raises
    ------
    ValueError
        When a setting is out of its range (the message names it and what was expected).
    """

    axes: tuple[AxisParameters, ...] = tuple(AxisParameters() for _ in range(defaults.N_AXES))
    interval: float = defaults.IOIC["interval"]
    n_intervals: int = defaults.IOIC["n_intervals"]
    exploration: ExplorationParameters = ExplorationParameters()
    T_s: float = defaults.IOIC["T_s"]
    tol: float = defaults.IOIC["tol"]
    max_iter: int = defaults.IOIC["max_iter"]
    iterations_per_step: int = defaults.IOIC["iterations_per_step"]
    rank_rtol: float = defaults.IOIC["rank_rtol"]
    residual_tol: float = defaults.IOIC["residual_tol"]
    cond_warn: float = defaults.IOIC["cond_warn"]

    def __post_init__(self) -> None:
        object.__setattr__(self, "axes", tuple(self.axes))
        checks = (
            ("axes", len(self.axes) >= 1, "at least one AxisParameters"),
            ("interval", self.interval > 0, "a positive duration in s"),
            (
                "n_intervals",
                int(self.n_intervals) == self.n_intervals and self.n_intervals >= 9,
                "an integer >= 9 (p(p+1)/2 + p·r, the rank condition)",
            ),
            ("T_s", self.T_s > 0, "a positive blend duration in s"),
            ("tol", self.tol > 0, "a positive relative tolerance"),
            ("max_iter", self.max_iter >= 2, "an integer >= 2"),
            ("iterations_per_step", self.iterations_per_step >= 1, "an integer >= 1"),
            ("rank_rtol", 0 < self.rank_rtol < 1, "a relative tolerance in (0, 1)"),
            ("residual_tol", self.residual_tol > 0, "a positive relative residual"),
            ("cond_warn", self.cond_warn > 1, "a condition number > 1"),
        )
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(
                    f"IOIC parameter {name} = {getattr(self, name)!r}: expected {expected}"
                )

    @classmethod
    def default(cls, n_axes: int = 3, **overrides) -> IoicParameters:
        """Defaults with ``n_axes`` identical axes; keyword overrides for the other fields.

        Parameters
        ----------
        n_axes : int, optional
            Number of default :class:`AxisParameters` (default 3).
        **overrides
            Other fields of :class:`IoicParameters` (e.g. ``n_intervals=12``).

        Returns
        -------
        IoicParameters
            The settings.
        """
        return cls(axes=tuple(AxisParameters() for _ in range(n_axes)), **overrides)

    @property
    def n_axes(self) -> int:
        """Number of task-space axes."""
        return len(self.axes)

    @property
    def K0(self) -> np.ndarray:
        """Initial gains, shape (n_axes, 3)."""
        return np.array([a.K0 for a in self.axes])


# The signature numpydoc sees (value, names, module, ...) is the Enum functional API, not Phase's.
class Phase(IntEnum):  # numpydoc ignore=PR01
    """Phase of the :class:`IoicController` (module docstring): learning, iterating, blending
    to the learned gain, converged. The order is the order in time."""

    LEARNING = 0
    ITERATE = 1
    BLENDING = 2
    CONVERGED = 3


class IoicController:
    """The sampled IOIC for ``params.n_axes`` axes; see the module docstring for the phases.

    Parameters
    ----------
    params : IoicParameters or None, optional
        The settings; None (default) is ``IoicParameters()`` (three default axes).

    Examples
    --------
    One axis on its nominal outer loop ``Ẋ = A X + B u_e`` (the human of
    :class:`AxisParameters`), simulated exactly with ``u_e`` held over each 1 ms step, learning
    over 12 intervals of 0.1 s: the learned gain is the LQR optimum of the model (here from
    Kleinman's model-based iteration), ``M_d ≈ 2.09 kg, B_d ≈ 48.2 N·s/m, K_d ≈ 545 N/m``:

    >>> import numpy as np
    >>> import scipy.linalg
    >>> from controllers.ioic import IoicController, IoicParameters
    >>> from controllers.ioic_model import impedance_from_gain
    >>> from controllers.lqr import kleinman_iteration
    >>> params = IoicParameters.default(1, n_intervals=12)
    >>> axis, h = params.axes[0], 1e-3
    >>> A, B = axis.matrices()
    >>> F = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 4))]]) * h)
    >>> ioic, X, k = IoicController(params), np.array([[0.01, 0.0, 0.0]]), 0
    >>> while ioic.learned_gain is None:
    ...     u_e = ioic.step(k * h, X)
    ...     X, k = (F[:3, :3] @ X.T + F[:3, 3:] * u_e).T, k + 1
    >>> k * h, ioic.phase.name  # 1.2 s of data, then the iteration in the same step
    (1.201, 'BLENDING')
    >>> K_star = kleinman_iteration(A, B, axis.Q, [[axis.R]], axis.K0)[-1][0]
    >>> bool(np.allclose(ioic.learned_gain, K_star, rtol=1e-4))
    True
    >>> [round(float(v), 2) for v in impedance_from_gain(ioic.learned_gain[0])]
    [2.09, 48.15, 545.22]
    """

    def __init__(self, params: IoicParameters | None = None) -> None:
        self.params = params or IoicParameters()
        n = self.params.n_axes
        self._exploration = Exploration(self.params.exploration, n)
        self._collector = DataCollector(3, 1, self.params.n_intervals, "zoh", n_batch=n)
        self._blend = BlendEvaluator(3 * n)
        self._pis: list[PolicyIteration] = []
        self.phase = Phase.LEARNING
        self.t_prev = float("nan")
        self.t_first = float("nan")  # time of the first sample
        self.h_fixed = float("nan")  # the first step; nan once the host's steps vary
        self.k = 0  # steps taken since the first sample
        self.t_prev_host = float("nan")
        self.t_interval_start = float("nan")
        self.t_learned = float("nan")
        self.T0 = float("nan")
        self.X_prev = np.zeros((n, 3))
        self.u_prev = np.zeros(n)
        self.K_old = self.params.K0.copy()
        self.K_new = self.params.K0.copy()
        self.gain = self.params.K0.copy()  # K(t) used at the last step, (n_axes, 3)
        self.gain_rate = np.zeros((n, 3))  # dK/dt at the last step, 1/s
        self.learning_failed = np.zeros(n, dtype=bool)  # axes that fell back to K0
        self.messages: list[str] = []  # why, for the host's log (not part of the state)

    # ---------------------------------------------------------------- stepping
    def _check_sample(self, t: float, X) -> np.ndarray:
        n = self.params.n_axes
        X = np.asarray(X, dtype=float)
        if X.size != 3 * n:
            raise ValueError(
                f"IOIC at t = {t} s: X must hold [e, ė, f] for {n} axes (shape ({n}, 3)), "
                f"got shape {X.shape}"
            )
        X = X.reshape(n, 3)
        if not np.all(np.isfinite(X)):
            bad = sorted({int(i) for i in np.argwhere(~np.isfinite(X))[:, 0]})
            raise ValueError(f"IOIC at t = {t} s: X has NaN/inf on axis {bad}")
        return X

    def _sample_time(self, t: float) -> float:
        """The controller's time of the sample at host time ``t`` (module docstring, "Time")."""
        if np.isnan(self.t_first):
            return t
        if np.isnan(self.h_fixed) and self.k == 0:
            self.h_fixed = t - self.t_first
            return t
        if not np.isnan(self.h_fixed):
            t_k = self.t_first + (self.k + 1) * self.h_fixed
            if abs(t - t_k) <= 1e-6 * self.h_fixed:
                return t_k
            self.h_fixed = float("nan")  # the host's steps vary: use its times from now on
        return t

    def step(self, t: float, X) -> np.ndarray:
        """Take the sample ``X`` (n_axes, 3) at time ``t`` [s]; return ``u_e`` (n_axes,) [m/s²].

        ``u_e`` is to be held until the next call. Time must increase; a repeated call at the
        same ``t`` with the same sample returns the same output.

        Parameters
        ----------
        t : float
            Host time of the sample [s].
        X : array_like
            ``[e (m), ė (m/s), f (N)]`` per axis, (n_axes, 3) (or its 3·n_axes entries).

        Returns
        -------
        numpy.ndarray
            ``u_e`` [m/s²] per axis, (n_axes,).

        Raises
        ------
        ValueError
            When ``X`` has the wrong size or NaN/inf, ``t`` decreases, or a different sample
            comes at the same ``t``.
        """
        t_host = float(t)
        X = self._check_sample(t_host, X)
        first = np.isnan(self.t_prev)
        if not first:
            if t_host == self.t_prev_host:
                if not np.array_equal(X, self.X_prev):
                    raise ValueError(
                        f"IOIC: time must increase between samples; got a new sample at the "
                        f"same t = {t_host} s"
                    )
                return self.u_prev.copy()
            if t_host < self.t_prev_host:
                raise ValueError(
                    f"IOIC: time must increase between samples; got t = {t_host} s after "
                    f"t = {self.t_prev_host} s"
                )
        t = self._sample_time(t_host)
        if first:
            self.t_first = t
        else:
            self.k += 1
        u = self._learning_step(t, X, first) if self.phase == Phase.LEARNING else None
        if self.phase == Phase.ITERATE:
            self._iterate(t)
        if u is None or self.phase != Phase.LEARNING:
            u = self._feedback(t, X)
        self.t_prev, self.t_prev_host, self.X_prev, self.u_prev = t, t_host, X.copy(), u
        return u.copy()

    def _half_step(self, t: float) -> float:
        return 0.5 * (t - self.t_prev) if not np.isnan(self.t_prev) else 0.0

    def _learning_step(self, t: float, X: np.ndarray, first: bool) -> np.ndarray:
        p = self.params
        self.gain = p.K0.copy()
        self.gain_rate[:] = 0.0
        u = -np.sum(p.K0 * X, axis=1) + self._exploration(t)
        if first:
            self._collector.start(X)
            self.t_interval_start = t
            return u
        h = t - self.t_prev
        self._collector.add_step(self.X_prev, X, realised_input(self.X_prev, X, h), h)
        if t - self.t_interval_start >= p.interval - 0.5 * h:
            self._collector.close_interval(X)
            self.t_interval_start = t
            if self._collector.full:
                self._start_iteration(t)
        return u

    def _start_iteration(self, t: float) -> None:
        self._pis = [self._policy_iteration(i, t) for i in range(self.params.n_axes)]
        self.t_learned = t
        self.phase = Phase.ITERATE

    def _policy_iteration(self, axis: int, t: float) -> PolicyIteration:
        """A fresh iteration on the collected data of ``axis``, starting from its K0."""
        p = self.params
        ax = p.axes[axis]
        dxx, Ixx, Ixu = self._collector.rows(axis)
        return PolicyIteration(
            dxx, Ixx, Ixu, ax.Q, np.array([[ax.R]]), ax.K0.reshape(1, 3),
            tol=p.tol, max_iter=p.max_iter, rank_rtol=p.rank_rtol, residual_tol=p.residual_tol,
            cond_warn=p.cond_warn, where=f"IOIC axis {axis}, learning window ending t = {t} s",
        )

    def _iterate(self, t: float) -> None:
        for _ in range(self.params.iterations_per_step):
            pending = [pi for pi in self._pis if not pi.done]
            if not pending:
                break
            for pi in pending:
                pi.step()
        if all(pi.done for pi in self._pis):
            self.K_new = np.array([self._accepted_gain(i, pi, t) for i, pi in enumerate(self._pis)])
            self.T0 = t
            self.phase = Phase.BLENDING

    def _warn(self, message: str) -> None:
        self.messages.append(message)
        warnings.warn(message, PolicyIterationWarning, stacklevel=4)

    def _accepted_gain(self, axis: int, pi: PolicyIteration, t: float) -> np.ndarray:
        """The learned gain of ``axis``, or ``K0`` (known to stabilise) when learning failed.

        Data that do not fit the model ``Ẋ = A X + B u`` (an inner loop that does not track, a
        transient inside the learning window) can keep the data-driven iteration from converging
        or make it converge to a gain that does not stabilise the nominal outer loop. The run goes
        on with ``K0`` on that axis; the reason goes to :attr:`messages`, a Python warning and
        :attr:`learning_failed`.
        """
        ax = self.params.axes[axis]
        res = pi.result()
        K = res.K.ravel()
        for note in pi.warnings:  # conditioning: the gain may still be used
            self._warn(f"IOIC axis {axis} at t = {t} s: {note}")
        if res.converged:
            A, B = ax.matrices()
            worst = float(np.max(np.linalg.eigvals(A - B @ K.reshape(1, 3)).real))
            if worst < 0:
                return K
            reason = f"the learned gain {K.tolist()} does not stabilise the nominal model"
        else:
            reason = "; ".join(res.warnings[len(pi.warnings):]) or "no convergence"
        self.learning_failed[axis] = True
        self._warn(
            f"IOIC axis {axis} at t = {t} s: learning FAILED, {reason} ({res.summary()}); "
            f"keeping K0 = {ax.K0.tolist()} (lengthen the learning window, excite more or "
            "improve inner-loop tracking)"
        )
        return ax.K0.copy()

    def _feedback(self, t: float, X: np.ndarray) -> np.ndarray:
        n = self.params.n_axes
        if self.phase == Phase.ITERATE:
            K, Kdot = self.K_old.copy(), np.zeros((n, 3))
        else:
            Kc, Kdc = self._blend(self.K_old, self.K_new, t, self.T0, self.params.T_s)
            K, Kdot = Kc.reshape(n, 3).copy(), Kdc.reshape(n, 3).copy()
            if self.phase == Phase.BLENDING and (
                t >= self.T0 + self.params.T_s - self._half_step(t)
            ):
                self.phase = Phase.CONVERGED
        self.gain, self.gain_rate = K, Kdot
        return -np.sum(K * X, axis=1)

    # ---------------------------------------------------------------- outputs
    def impedance(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Current ``(M_d [kg], B_d [N·s/m], K_d [N/m])`` per axis from the gain in use.

        Returns
        -------
        M_d : numpy.ndarray
            Apparent mass [kg], (n_axes,).
        B_d : numpy.ndarray
            Damping [N·s/m], (n_axes,).
        K_d : numpy.ndarray
            Stiffness [N/m], (n_axes,).
        """
        return impedance_from_gain(self.gain)

    @property
    def learned_gain(self) -> np.ndarray | None:
        """The learned gains (n_axes, 3) once the iteration has finished, else None."""
        return self.K_new.copy() if self.phase >= Phase.BLENDING else None

    def learning_data(self, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows ``(δ_xx (l, 9), I_xx (l, 9), I_xu (l, 3))`` of one axis collected so far.

        Parameters
        ----------
        axis : int
            Axis index.

        Returns
        -------
        delta_xx : numpy.ndarray
            (l, 9).
        I_xx : numpy.ndarray
            (l, 9).
        I_xu : numpy.ndarray
            (l, 3).
        """
        return self._collector.rows(axis)

    def history(self, axis: int) -> list[IterationStep]:
        """Iteration history of one axis (empty before the ITERATE phase).

        Parameters
        ----------
        axis : int
            Axis index.

        Returns
        -------
        list of IterationStep
            One entry per policy iteration.
        """
        return list(self._pis[axis].history) if self._pis else []

    def report(self, axis: int, x0=None) -> lqr.GainReport:
        """Learned gain of ``axis`` against python-control's optimum for the nominal human model.

        Parameters
        ----------
        axis : int
            Axis index.
        x0 : array_like or None, optional
            Initial state of the cost comparison (3,); None (default) is all ones.

        Returns
        -------
        GainReport
            See :func:`controllers.lqr.learned_gain_report`.

        Raises
        ------
        RuntimeError
            Before the iteration has finished (no learned gain yet).
        """
        if self.learned_gain is None:
            raise RuntimeError(f"IOIC axis {axis}: no learned gain yet (phase {self.phase.name})")
        ax = self.params.axes[axis]
        A, B = ax.matrices()
        return lqr.learned_gain_report(A, B, ax.Q, np.array([[ax.R]]), self.K_new[axis], x0)

    # ---------------------------------------------------------------- state
    def get_state(self) -> dict:
        """Everything that evolves, as plain data (numpy arrays, floats, ints).

        Returns
        -------
        dict
            Phase, times, step count, last sample and output, gains, fallbacks, the exploration
            tones (``exploration.*``), the learning data (``collector.*``) and each axis'
            iteration history (``pi<i>.*``). :attr:`messages` is not part of it.
        """
        s = {
            "phase": int(self.phase),
            "t_prev": self.t_prev,
            "t_prev_host": self.t_prev_host,
            "t_first": self.t_first,
            "h_fixed": self.h_fixed,
            "k": self.k,
            "t_learned": self.t_learned,
            "t_interval_start": self.t_interval_start,
            "T0": self.T0,
            "X_prev": self.X_prev.copy(),
            "u_prev": self.u_prev.copy(),
            "K_old": self.K_old.copy(),
            "K_new": self.K_new.copy(),
            "gain": self.gain.copy(),
            "gain_rate": self.gain_rate.copy(),
            "learning_failed": self.learning_failed.astype(float),
            "n_pi": len(self._pis),
        }
        s.update({f"exploration.{k}": v for k, v in self._exploration.get_state().items()})
        s.update({f"collector.{k}": v for k, v in self._collector.get_state().items()})
        for i, pi in enumerate(self._pis):
            s.update({f"pi{i}.{k}": v for k, v in pi.get_state().items()})
        return s

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (copies; later steps are bit-identical).

        Parameters
        ----------
        state : dict
            The entries of :meth:`get_state` of a controller with the same parameters.

        Raises
        ------
        ValueError
            When an entry is missing or has another shape.
        """
        n = self.params.n_axes
        try:
            self._exploration.set_state(
                {k.split(".", 1)[1]: v for k, v in state.items() if k.startswith("exploration.")}
            )
            self._collector.set_state(
                {k.split(".", 1)[1]: v for k, v in state.items() if k.startswith("collector.")}
            )
            self.phase = Phase(int(state["phase"]))
            self.t_prev = float(state["t_prev"])
            self.t_prev_host = float(state["t_prev_host"])
            self.t_first = float(state["t_first"])
            self.h_fixed = float(state["h_fixed"])
            self.k = int(state["k"])
            self.t_learned = float(state["t_learned"])
            self.t_interval_start = float(state["t_interval_start"])
            self.T0 = float(state["T0"])
            self.learning_failed = np.array(state["learning_failed"], dtype=float) != 0
            for key, shape in (
                ("X_prev", (n, 3)),
                ("u_prev", (n,)),
                ("K_old", (n, 3)),
                ("K_new", (n, 3)),
                ("gain", (n, 3)),
                ("gain_rate", (n, 3)),
            ):
                value = np.array(state[key], dtype=float)
                if value.shape != shape:
                    raise ValueError(
                        f"IOIC state '{key}' must have shape {shape}, got {value.shape}"
                    )
                setattr(self, key, value)
            self._pis = []
            if int(state["n_pi"]):
                for i in range(n):
                    pi = self._policy_iteration(i, self.t_learned)
                    pi.set_state(
                        {k.split(".", 1)[1]: v for k, v in state.items() if k.startswith(f"pi{i}.")}
                    )
                    self._pis.append(pi)
        except KeyError as exc:
            raise ValueError(f"IOIC state is missing the entry {exc}") from None
