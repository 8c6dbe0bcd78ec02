"""Learning data for data-driven policy iteration from sampled trajectories of ``ẋ = A x + B u``.

For ``n`` states and ``m`` inputs, the rows of one learning interval ``[t_j, t_{j+1}]`` are
(Liu et al. 2025, eq. 7; Jiang & Jiang 2012)::

    δ_xx = x⊗x(t_{j+1}) − x⊗x(t_j)      (n²)
    I_xx = ∫ x⊗x dτ                       (n²)
    I_xu = ∫ x⊗u dτ                       (n·m)

with ``⊗`` the Kronecker product of column vectors (``x⊗x[i n + k] = x_i x_k``). An interval is
made of steps; how the integrals of a step are obtained is a *rule* the caller chooses explicitly:

- ``"zoh"``: samples ``x_i, x_{i+1}`` at the step ends and an input ``u_i`` held constant over
  the step (zero-order hold). Trapezoid on the state, the held input exact::

      ∫ x⊗x ≈ h (x_i⊗x_i + x_{i+1}⊗x_{i+1}) / 2,    ∫ x⊗u ≈ [h (x_i + x_{i+1}) / 2] ⊗ u_i.

  The error per step is ``h³/12`` times the second derivative of the integrand, so the learned
  gain is off by ``O((h |λ|)²)`` relative, ``λ`` the fastest eigenvalue (or exploration
  frequency) of the sampled trajectory. The input ``u_i`` must be the one that acts on the system
  over the step (for a held command through a lagging actuator, the realised one).
- ``"exact"``: the caller gives the integrals of each step (e.g. from a dense simulation or an
  analytic solution); nothing is approximated here.

Several independent trajectories of the same size (``n_batch``, e.g. the three task axes of the
IOIC) are collected side by side; all arrays lead with the batch index. All state is plain numpy
arrays (:meth:`DataCollector.get_state` / :meth:`set_state`), so an FMU can save and restore it.
"""

from __future__ import annotations

import numpy as np

RULES = ("zoh", "exact")


class DataCollector:
    """Streams sampled ``(x_i, u_i)`` into interval rows ``δ_xx, I_xx, I_xu`` (module docstring).

    Call :meth:`start` with the first sample, then per step :meth:`add_step` (rule ``"zoh"``) or
    :meth:`add_integrals` (rule ``"exact"``); :meth:`close_interval` stores the row of the current
    interval and starts the next one at the last sample.

    Parameters
    ----------
    n_state : int
        States ``n`` per trajectory, >= 1.
    n_input : int
        Inputs ``m`` per trajectory, >= 1.
    n_intervals : int
        Learning intervals to collect, >= 1 (rows of each trajectory).
    rule : str
        ``"zoh"`` or ``"exact"``, how the integrals of a step are obtained (module docstring).
    n_batch : int, optional
        Independent trajectories collected side by side (default 1).

    Raises
    ------
    ValueError
        When ``rule`` is unknown or a size is not a positive integer.

    Examples
    --------
    On ``ẋ = −x`` (u = 0) ``d(x²)/dt = −2 x²``, so each row has ``δ_xx = −2 I_xx``; here one
    interval of 1 s from x = 1, sampled every 10 ms (``δ_xx = e⁻² − 1``):

    >>> import numpy as np
    >>> from controllers.pi_data import DataCollector
    >>> data = DataCollector(n_state=1, n_input=1, n_intervals=1, rule="zoh")
    >>> t = np.arange(101) * 0.01
    >>> x = np.exp(-t)
    >>> data.start([[x[0]]])
    >>> for x0, x1 in zip(x[:-1], x[1:]):
    ...     data.add_step([[x0]], [[x1]], [[0.0]], 0.01)
    >>> data.close_interval([[x[-1]]])
    >>> delta_xx, I_xx, I_xu = data.rows()
    >>> round(float(delta_xx[0, 0]), 6), round(float(np.exp(-2.0) - 1), 6)
    (-0.864665, -0.864665)
    >>> round(float(-2 * I_xx[0, 0]), 4), data.full  # trapezoid: O(h²)
    (-0.8647, True)
    """

    _KEYS = ("delta_xx", "I_xx", "I_xu", "acc_xx", "acc_xu", "xx_start", "n_rows")

    def __init__(
        self, n_state: int, n_input: int, n_intervals: int, rule: str, n_batch: int = 1
    ) -> None:
        if rule not in RULES:
            raise ValueError(f"integration rule must be one of {RULES}, got {rule!r}")
        for name, v in (("n_state", n_state), ("n_input", n_input), ("n_intervals", n_intervals),
                        ("n_batch", n_batch)):
            if int(v) != v or v < 1:
                raise ValueError(f"DataCollector {name} must be a positive integer, got {v!r}")
        self.rule = rule
        self.n, self.m, self.n_batch, self.n_intervals = n_state, n_input, n_batch, n_intervals
        nn, nm = n_state * n_state, n_state * n_input
        self.delta_xx = np.zeros((n_batch, n_intervals, nn))
        self.I_xx = np.zeros((n_batch, n_intervals, nn))
        self.I_xu = np.zeros((n_batch, n_intervals, nm))
        self.acc_xx = np.zeros((n_batch, nn))
        self.acc_xu = np.zeros((n_batch, nm))
        self.xx_start = np.zeros((n_batch, nn))
        self.n_rows = 0

    # ------------------------------------------------------------------ checks
    def _x(self, x, what: str) -> np.ndarray:
        a = np.asarray(x, dtype=float)
        if a.size != self.n_batch * self.n:
            raise ValueError(f"DataCollector: {what} must have shape ({self.n_batch}, {self.n}), "
                             f"got {a.shape}")
        return a.reshape(self.n_batch, self.n)

    def _u(self, u) -> np.ndarray:
        a = np.asarray(u, dtype=float)
        if a.size != self.n_batch * self.m:
            raise ValueError(f"DataCollector: u must have shape ({self.n_batch}, {self.m}), "
                             f"got {a.shape}")
        return a.reshape(self.n_batch, self.m)

    @staticmethod
    def kron(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Row-wise ``a⊗b`` for (batch, p) and (batch, q) arrays -> (batch, p·q).

        Parameters
        ----------
        a : numpy.ndarray
            Shape (batch, p).
        b : numpy.ndarray
            Shape (batch, q).

        Returns
        -------
        numpy.ndarray
            Shape (batch, p·q), entry ``[i q + k]`` is ``a_i b_k``.
        """
        return (a[:, :, None] * b[:, None, :]).reshape(a.shape[0], -1)

    # ------------------------------------------------------------------ streaming
    def start(self, x0) -> None:
        """First sample of the first interval (shape (n_batch, n)).

        Parameters
        ----------
        x0 : array_like
            The state samples, (n_batch, n), in the units of the system.

        Raises
        ------
        ValueError
            When ``x0`` has not ``n_batch · n`` entries.
        """
        x0 = self._x(x0, "x0")
        self.xx_start = self.kron(x0, x0)
        self.acc_xx[:] = 0.0
        self.acc_xu[:] = 0.0

    def add_step(self, x0, x1, u0, h: float) -> None:
        """Rule ``"zoh"``: one step of ``h`` [s] from sample ``x0`` to ``x1`` with ``u0`` held.

        Parameters
        ----------
        x0 : array_like
            State at the start of the step, (n_batch, n).
        x1 : array_like
            State at its end, (n_batch, n).
        u0 : array_like
            Input that acted over the step, (n_batch, m).
        h : float
            Step length [s], > 0.

        Raises
        ------
        ValueError
            With the ``"exact"`` rule, for ``h <= 0`` or arrays of the wrong size.
        """
        if self.rule != "zoh":
            raise ValueError("DataCollector.add_step needs the 'zoh' rule; with 'exact' pass the "
                             "integrals to add_integrals")
        if not h > 0:
            raise ValueError(f"DataCollector.add_step: step h must be > 0 s, got {h}")
        x0, x1, u0 = self._x(x0, "x0"), self._x(x1, "x1"), self._u(u0)
        self.acc_xx += 0.5 * h * (self.kron(x0, x0) + self.kron(x1, x1))
        self.acc_xu += self.kron(0.5 * h * (x0 + x1), u0)

    def add_integrals(self, I_xx, I_xu) -> None:
        """Rule ``"exact"``: the step's ``∫x⊗x`` (n_batch, n²) and ``∫x⊗u`` (n_batch, n·m).

        Parameters
        ----------
        I_xx : array_like
            ``∫ x⊗x dτ`` over the step, (n_batch, n²).
        I_xu : array_like
            ``∫ x⊗u dτ`` over the step, (n_batch, n·m).

        Raises
        ------
        ValueError
            With the ``"zoh"`` rule, or arrays that do not reshape to those shapes.
        """
        if self.rule != "exact":
            raise ValueError("DataCollector.add_integrals needs the 'exact' rule")
        self.acc_xx += np.asarray(I_xx, dtype=float).reshape(self.acc_xx.shape)
        self.acc_xu += np.asarray(I_xu, dtype=float).reshape(self.acc_xu.shape)

    def close_interval(self, x_end) -> None:
        """Store the row of the interval that ends at sample ``x_end``; start the next one.

        Parameters
        ----------
        x_end : array_like
            The state at the end of the interval, (n_batch, n).

        Raises
        ------
        RuntimeError
            When all ``n_intervals`` rows are already collected.
        ValueError
            When ``x_end`` has the wrong size.
        """
        if self.n_rows >= self.n_intervals:
            raise RuntimeError(f"all {self.n_intervals} learning intervals are already collected")
        x_end = self._x(x_end, "x_end")
        xx_end = self.kron(x_end, x_end)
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
        """True once all ``n_intervals`` rows are collected."""
        return self.n_rows >= self.n_intervals

    def rows(self, batch: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(δ_xx (l, n²), I_xx (l, n²), I_xu (l, n·m))`` of one trajectory, rows so far.

        Parameters
        ----------
        batch : int, optional
            Index of the trajectory (default 0).

        Returns
        -------
        delta_xx : numpy.ndarray
            ``x⊗x(t_{j+1}) − x⊗x(t_j)`` per interval, (l, n²).
        I_xx : numpy.ndarray
            ``∫ x⊗x dτ`` per interval, (l, n²).
        I_xu : numpy.ndarray
            ``∫ x⊗u dτ`` per interval, (l, n·m).
        """
        k = self.n_rows
        return (
            self.delta_xx[batch, :k].copy(),
            self.I_xx[batch, :k].copy(),
            self.I_xu[batch, :k].copy(),
        )

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        """Everything collected so far, as float arrays (copies).

        Returns
        -------
        dict of str to numpy.ndarray
            The rows (``delta_xx``, ``I_xx``, ``I_xu``), the running integrals of the open
            interval (``acc_xx``, ``acc_xu``), its start ``xx_start`` and ``n_rows``.
        """
        return {k: np.array(getattr(self, k), dtype=float) for k in self._KEYS}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (same sizes).

        Parameters
        ----------
        state : dict
            The entries of :meth:`get_state`.

        Raises
        ------
        ValueError
            When an array has another shape.
        KeyError
            When an entry is missing.
        """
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
