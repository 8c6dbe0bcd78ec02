"""Data-driven policy iteration, continuous-time LQR (Liu et al. 2025, eq. 9; Jiang & Jiang 2012).

Any linear system ``ẋ = A x + B u`` with ``n`` states and ``m`` inputs, ``A`` and ``B`` unknown;
cost ``∫ (xᵀQx + uᵀRu) dt``, gains ``u = −K x``. From the rows of ``l`` learning intervals
(:mod:`controllers.pi_data`), iteration ``k`` solves by least squares

    Θ_k [vec_s(P_k); vec(K_{k+1})] = Ξ_k,
    Θ_k = [δ_xx D, −2 I_xx (I_n ⊗ K_kᵀ R) − 2 I_xu (I_n ⊗ R)],   Ξ_k = −I_xx vec(Q + K_kᵀ R K_k),

(each row is the Bellman equation ``x(t)ᵀP_k x(t)|_{t_j}^{t_{j+1}} = −∫ xᵀQ_k x − 2∫(u + K_k x)ᵀ R
K_{k+1} x`` of one interval), where ``D`` is the duplication matrix (``vec(P) = D vec_s(P)``, so
the ``n(n+1)/2`` distinct entries of the symmetric ``P_k`` are the unknowns) and ``vec`` is
column-major. The behaviour input in the data is arbitrary (off-policy), only ``K_0`` must
stabilise. On exact data ``(P_k, K_{k+1})`` equal Kleinman's model-based iterates and converge
quadratically to the LQR solution.

The algorithm, step by step (what a port must reproduce):

1. **Rank check** on ``M = [I_xx D, I_xu]`` (l × (n(n+1)/2 + n m)), columns scaled to unit
   2-norm: ``rank = #{σ_i > rank_rtol σ_1}`` must equal ``n(n+1)/2 + n m`` (else
   :class:`RankConditionError`). Reported: the condition number ``σ_1/σ_min`` and the rank
   margin ``σ_min / (rank_rtol σ_1)`` (> 1 passes; near 1 is fragile). A condition number above
   ``cond_warn`` gives a warning: the relative gain error can reach the condition number times
   the relative error of the data.
2. **Iteration**: ``Θ_k`` columns scaled to unit 2-norm (``s_c = ‖Θ_k[:, c]‖``, zero columns
   scale 1), ``y = lstsq(Θ_k / s, Ξ_k)`` (SVD, ``rcond=None``), ``x = y / s``; ``P_k`` from the
   first ``n(n+1)/2`` entries (upper triangle row by row), ``K_{k+1}`` from the rest (column-major
   ``(m, n)``). Bellman residual ``ρ_k = ‖Θ_k x − Ξ_k‖ / ‖Ξ_k‖``.
3. **Stop** after the first ``k >= 1`` with ``‖P_k − P_{k−1}‖_F <= tol ‖P_k‖_F`` (relative to
   ``‖P‖``), or after ``max_iter`` iterations.
4. **Verdict**: ``converged`` only if the stop criterion was met *and* ``ρ_k <= residual_tol``:
   the learned ``P`` satisfies the data's Bellman equations. The gain returned is ``K_{k+1}``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np


class RankConditionError(ValueError):
    """The learning data do not determine ``P`` and ``K`` (rank [I_xx, I_xu] too small)."""


class PolicyIterationWarning(UserWarning):
    """Learning data that make the learned gain unreliable (e.g. badly conditioned)."""


#: Defaults of the iteration (see the module docstring).
TOL = 1e-6
MAX_ITER = 30
RANK_RTOL = 1e-12
RESIDUAL_TOL = 1e-2
COND_WARN = 1e8


def duplication_matrix(p: int) -> np.ndarray:
    """``D`` (p², p(p+1)/2) with ``vec(P) = D vec_s(P)``, vec_s = upper triangle row by row.

    Parameters
    ----------
    p : int
        Size of the symmetric matrix.

    Returns
    -------
    numpy.ndarray
        The 0/1 duplication matrix, shape (p², p(p+1)/2).

    Examples
    --------
    >>> import numpy as np
    >>> from controllers.policy_iteration import duplication_matrix
    >>> P = np.array([[1.0, 2.0], [2.0, 3.0]])
    >>> (duplication_matrix(2) @ [1.0, 2.0, 3.0]).tolist() == P.reshape(-1, order="F").tolist()
    True
    """
    pairs = [(i, j) for i in range(p) for j in range(i, p)]
    D = np.zeros((p * p, len(pairs)))
    for c, (i, j) in enumerate(pairs):
        D[i + j * p, c] = 1.0
        D[j + i * p, c] = 1.0
    return D


def _unvec_sym(ps: np.ndarray, p: int) -> np.ndarray:
    P = np.zeros((p, p))
    P[np.triu_indices(p)] = ps
    return P + np.triu(P, 1).T


def _scaled(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.linalg.norm(M, axis=0)
    s[s == 0] = 1.0
    return M / s, s


@dataclass(frozen=True)
class DataQuality:
    """Rank and conditioning of the scaled data matrix ``[I_xx D, I_xu]``.

    Parameters
    ----------
    rank : int
        Number of singular values above ``rank_rtol σ_1``.
    needed : int
        The rank the iteration needs, ``n(n+1)/2 + n m``.
    cond : float
        ``σ_1 / σ_min`` with ``σ_min`` the ``needed``-th singular value (inf if it is zero).
    rank_margin : float
        ``σ_min / (rank_rtol σ_1)``; > 1 means full rank, near 1 is fragile.
    rank_rtol : float
        The relative rank tolerance used.
    """

    rank: int
    needed: int
    cond: float
    rank_margin: float
    rank_rtol: float


def data_quality(I_xx, I_xu, rank_rtol: float = RANK_RTOL) -> DataQuality:
    """Rank, condition number and rank margin of the learning data (module docstring, step 1).

    Parameters
    ----------
    I_xx : array_like
        ``∫ x⊗x`` rows, (l, n²).
    I_xu : array_like
        ``∫ x⊗u`` rows, (l, n·m).
    rank_rtol : float, optional
        Relative tolerance of the rank (default :data:`RANK_RTOL`, 1e-12).

    Returns
    -------
    DataQuality
        Rank, needed rank, condition number and margin of the column-scaled matrix.

    Raises
    ------
    ValueError
        When the shapes are not (l, n²) and (l, n·m).
    """
    I_xx, I_xu = np.atleast_2d(np.asarray(I_xx, float)), np.atleast_2d(np.asarray(I_xu, float))
    n = int(round(np.sqrt(I_xx.shape[1])))
    if n * n != I_xx.shape[1] or I_xu.shape[1] % n or I_xu.shape[0] != I_xx.shape[0]:
        raise ValueError(f"I_xx must be (l, n²) and I_xu (l, n·m); got {I_xx.shape}, "
                         f"{I_xu.shape}")
    m = I_xu.shape[1] // n
    need = n * (n + 1) // 2 + n * m
    M, _ = _scaled(np.hstack([I_xx @ duplication_matrix(n), I_xu]))
    sv = np.linalg.svd(M, compute_uv=False)
    if sv.size == 0 or sv[0] == 0:
        return DataQuality(0, need, float("inf"), 0.0, rank_rtol)
    rank = int(np.sum(sv > rank_rtol * sv[0]))
    smin = sv[need - 1] if sv.size >= need else 0.0
    cond = float(sv[0] / smin) if smin > 0 else float("inf")
    return DataQuality(rank, need, cond, float(smin / (rank_rtol * sv[0])), rank_rtol)


def check_rank(
    I_xx: np.ndarray, I_xu: np.ndarray, rtol: float = RANK_RTOL, where: str = ""
) -> DataQuality:
    """Raise :class:`RankConditionError` unless rank [I_xx D, I_xu] = n(n+1)/2 + n m.

    Parameters
    ----------
    I_xx : numpy.ndarray
        ``∫ x⊗x`` rows, (l, n²).
    I_xu : numpy.ndarray
        ``∫ x⊗u`` rows, (l, n·m).
    rtol : float, optional
        Relative tolerance of the rank (default :data:`RANK_RTOL`).
    where : str, optional
        Where the data come from, for the message (default none).

    Returns
    -------
    DataQuality
        The quality of data that pass.

    Raises
    ------
    RankConditionError
        Fewer intervals than the needed rank, or data of too low a rank (the message says how
        to excite more).
    """
    l = np.shape(I_xx)[0]
    q = data_quality(I_xx, I_xu, rtol)
    need = q.needed
    at = f" ({where})" if where else ""
    if l < need:
        raise RankConditionError(
            f"learning window too short{at}: {l} intervals give {l} equations, the rank condition "
            f"needs at least n(n+1)/2 + n·m = {need}; use at least {need} learning intervals "
            "(more is better, e.g. 3-4x)"
        )
    if q.rank < need:
        raise RankConditionError(
            f"learning data fail the rank condition{at}: rank [I_xx, I_xu] = {q.rank} < "
            f"n(n+1)/2 + n·m = {need} (rank tolerance {rtol:g} relative, margin "
            f"{q.rank_margin:.2e}); excite more: lengthen the learning window, add exploration "
            "tones, widen the band or raise the amplitude"
        )
    return q


@dataclass(frozen=True, eq=False)
class IterationStep:
    """One data-driven iteration: the gain evaluated, its cost matrix, the improved gain.

    Parameters
    ----------
    k : int
        Iteration index, from 0.
    K : numpy.ndarray
        ``K_k`` (m, n), the gain evaluated.
    P : numpy.ndarray
        ``P_k`` (n, n), its cost matrix.
    K_next : numpy.ndarray
        ``K_{k+1}`` (m, n), the improved gain.
    cond_raw : float
        Condition number of ``Θ_k`` without column scaling.
    cond_scaled : float
        The same with column scaling.
    rel_change : float
        ``‖P_k − P_{k−1}‖_F / ‖P_k‖_F`` (inf for k = 0).
    residual : float
        Bellman residual ``‖Θ_k x − Ξ_k‖ / ‖Ξ_k‖``.
    """

    k: int
    K: np.ndarray
    P: np.ndarray
    K_next: np.ndarray
    cond_raw: float
    cond_scaled: float
    rel_change: float
    residual: float


@dataclass(frozen=True, eq=False)
class PolicyIterationResult:
    """What the iteration found, and how far to trust it (module docstring, step 4).

    Parameters
    ----------
    K : numpy.ndarray
        The final gain ``K_{k+1}`` (m, n).
    P : numpy.ndarray
        The last cost matrix ``P_k`` (n, n) (NaN before any iteration).
    converged : bool
        ``stopped`` and the last Bellman residual within ``residual_tol``.
    stopped : bool
        The stop criterion ``‖ΔP‖ <= tol ‖P‖`` was met.
    iterations : int
        Iterations run.
    rel_change : float
        The last ``‖ΔP‖_F / ‖P‖_F``.
    residual : float
        The last Bellman residual.
    quality : DataQuality
        Rank and conditioning of the data.
    warnings : tuple of str
        Why the gain may be unreliable (conditioning, no convergence, residual).
    history : tuple of IterationStep
        Every iteration.
    """

    K: np.ndarray
    P: np.ndarray
    converged: bool
    stopped: bool
    iterations: int
    rel_change: float
    residual: float
    quality: DataQuality
    warnings: tuple[str, ...]
    history: tuple[IterationStep, ...]

    def summary(self) -> str:
        """One line: verdict, iterations, residual, conditioning.

        Returns
        -------
        str
            The line, for logs and warnings.
        """
        verdict = "converged" if self.converged else "NOT converged"
        return (
            f"{verdict} in {self.iterations} iterations: ‖ΔP‖/‖P‖ = {self.rel_change:.2e}, "
            f"Bellman residual {self.residual:.2e}, data condition number "
            f"{self.quality.cond:.2e}, rank {self.quality.rank}/{self.quality.needed} "
            f"(margin {self.quality.rank_margin:.2e})"
        )


@dataclass(eq=False)
class PolicyIteration:
    """Step-wise data-driven policy iteration (so an FMU can spread or save it).

    ``delta_xx, I_xx`` are (l, n²), ``I_xu`` (l, n·m); ``Q`` (n, n), ``R`` (m, m), ``K0`` (m, n).
    The rank condition is checked on construction (:class:`RankConditionError`).

    Parameters
    ----------
    delta_xx : array_like
        ``x⊗x(t_{j+1}) − x⊗x(t_j)`` rows, (l, n²) (:mod:`controllers.pi_data`).
    I_xx : array_like
        ``∫ x⊗x`` rows, (l, n²).
    I_xu : array_like
        ``∫ x⊗u`` rows, (l, n·m).
    Q : array_like
        State weight (n, n).
    R : array_like
        Input weight (m, m).
    K0 : array_like
        Initial gain (m, n); it must stabilise the (unknown) system.
    tol : float, optional
        Relative stop criterion on ``P`` (default :data:`TOL`, 1e-6).
    max_iter : int, optional
        Most iterations, >= 2 (default :data:`MAX_ITER`, 30).
    scale : bool, optional
        Scale the columns of ``Θ_k`` to unit norm before the least squares (default True).
    rank_rtol : float, optional
        Relative rank tolerance (default :data:`RANK_RTOL`, 1e-12).
    residual_tol : float, optional
        Largest Bellman residual of a converged result (default :data:`RESIDUAL_TOL`, 1e-2).
    cond_warn : float, optional
        Data condition number above which a warning is recorded (default :data:`COND_WARN`,
        1e8).
    where : str, optional
        Where the data come from, for messages (default none).
    history : list of IterationStep, optional
        Iterations already run (default none; :meth:`set_state` restores it).
    stopped : bool, optional
        Whether the stop criterion was met (default False).

    Raises
    ------
    ValueError
        Wrong shapes or tolerances out of range.
    RankConditionError
        The data do not determine ``P`` and ``K``.
    """

    delta_xx: np.ndarray
    I_xx: np.ndarray
    I_xu: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K0: np.ndarray
    tol: float = TOL
    max_iter: int = MAX_ITER
    scale: bool = True
    rank_rtol: float = RANK_RTOL
    residual_tol: float = RESIDUAL_TOL
    cond_warn: float = COND_WARN
    where: str = ""
    history: list[IterationStep] = field(default_factory=list)
    stopped: bool = False

    def __post_init__(self) -> None:
        self.delta_xx = np.atleast_2d(np.asarray(self.delta_xx, dtype=float))
        self.I_xx = np.atleast_2d(np.asarray(self.I_xx, dtype=float))
        self.I_xu = np.atleast_2d(np.asarray(self.I_xu, dtype=float))
        self.Q = np.atleast_2d(np.asarray(self.Q, dtype=float))
        self.R = np.atleast_2d(np.asarray(self.R, dtype=float))
        self.K0 = np.atleast_2d(np.asarray(self.K0, dtype=float))
        self.n, self.m = self.Q.shape[0], self.R.shape[0]
        n, m, l = self.n, self.m, self.I_xx.shape[0]
        for name, a, shape in (
            ("Q", self.Q, (n, n)),
            ("R", self.R, (m, m)),
            ("K0", self.K0, (m, n)),
            ("delta_xx", self.delta_xx, (l, n * n)),
            ("I_xx", self.I_xx, (l, n * n)),
            ("I_xu", self.I_xu, (l, n * m)),
        ):
            if a.shape != shape:
                raise ValueError(f"policy iteration: {name} must have shape {shape}, got {a.shape}")
        for name, v in (("tol", self.tol), ("rank_rtol", self.rank_rtol),
                        ("residual_tol", self.residual_tol)):
            if not v > 0:
                raise ValueError(f"policy iteration: {name} must be > 0, got {v}")
        if int(self.max_iter) != self.max_iter or self.max_iter < 2:
            raise ValueError(f"policy iteration: max_iter must be an integer >= 2, "
                             f"got {self.max_iter}")
        self.quality = check_rank(self.I_xx, self.I_xu, self.rank_rtol, self.where)
        self._D = duplication_matrix(n)
        self._dxx = self.delta_xx @ self._D
        self.warnings: list[str] = []
        if self.quality.cond > self.cond_warn:
            at = f" ({self.where})" if self.where else ""
            self.warnings.append(
                f"badly conditioned learning data{at}: condition number {self.quality.cond:.2e} "
                f"> {self.cond_warn:.0e}; the relative gain error can reach this times the "
                "relative error of the data: lengthen the window, excite more"
            )

    @property
    def K(self) -> np.ndarray:
        """The latest improved gain (K0 before the first iteration)."""
        return self.history[-1].K_next if self.history else self.K0

    @property
    def converged(self) -> bool:
        """Stopped by the criterion and the last ``P`` fits the data to ``residual_tol``."""
        return self.stopped and self.history[-1].residual <= self.residual_tol

    @property
    def done(self) -> bool:
        """Stopped by the criterion, or ``max_iter`` iterations run."""
        return self.stopped or len(self.history) >= self.max_iter

    def step(self) -> IterationStep:
        """Run one iteration (module docstring, step 2) and append it to :attr:`history`.

        Returns
        -------
        IterationStep
            The iteration just run.

        Raises
        ------
        FloatingPointError
            When the least squares gives NaN or inf.
        """
        n, m, Q, R = self.n, self.m, self.Q, self.R
        K = self.K
        In = np.eye(n)
        Theta = np.hstack(
            [self._dxx, -2 * self.I_xx @ np.kron(In, K.T @ R) - 2 * self.I_xu @ np.kron(In, R)]
        )
        Qk = Q + K.T @ R @ K
        Xi = -self.I_xx @ Qk.reshape(-1, order="F")
        if self.scale:
            Ts, s = _scaled(Theta)
        else:
            Ts, s = Theta, np.ones(Theta.shape[1])
        y, *_ = np.linalg.lstsq(Ts, Xi, rcond=None)
        x = y / s
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"policy iteration {len(self.history)} produced NaN/inf")
        nps = n * (n + 1) // 2
        P = _unvec_sym(x[:nps], n)
        K_next = x[nps:].reshape((m, n), order="F")
        xi_norm = float(np.linalg.norm(Xi))
        residual = float(np.linalg.norm(Theta @ x - Xi) / xi_norm) if xi_norm > 0 else 0.0
        if self.history:
            dP = float(np.linalg.norm(P - self.history[-1].P) / np.linalg.norm(P))
        else:
            dP = float("inf")
        step = IterationStep(
            k=len(self.history),
            K=K.copy(),
            P=P,
            K_next=K_next,
            cond_raw=float(np.linalg.cond(Theta)),
            cond_scaled=float(np.linalg.cond(Ts)),
            rel_change=dP,
            residual=residual,
        )
        self.history.append(step)
        if dP <= self.tol:  # dP = inf at k = 0: at least two iterations
            self.stopped = True
        return step

    def run(self) -> np.ndarray:
        """Iterate until stopped or ``max_iter``; return the final gain ``K_{k+1}``.

        Returns
        -------
        numpy.ndarray
            The final gain (m, n); :meth:`result` says whether to trust it.
        """
        while not self.done:
            self.step()
        return self.K

    def result(self) -> PolicyIterationResult:
        """The verdict of the iteration so far (module docstring, step 4).

        Returns
        -------
        PolicyIterationResult
            Gain, cost matrix, verdict and the reasons for doubt.
        """
        last = self.history[-1] if self.history else None
        notes = list(self.warnings)
        if last is not None and self.done and not self.converged:
            if not self.stopped:
                notes.append(f"no convergence to ‖ΔP‖/‖P‖ <= {self.tol:g} in {self.max_iter} "
                             f"iterations (last {last.rel_change:.3g})")
            else:
                notes.append(f"the learned P does not satisfy the data's Bellman equations: "
                             f"residual {last.residual:.3g} > {self.residual_tol:g}")
        return PolicyIterationResult(
            K=self.K.copy(),
            P=last.P.copy() if last else np.full((self.n, self.n), np.nan),
            converged=self.converged,
            stopped=self.stopped,
            iterations=len(self.history),
            rel_change=last.rel_change if last else float("inf"),
            residual=last.residual if last else float("inf"),
            quality=self.quality,
            warnings=tuple(notes),
            history=tuple(self.history),
        )

    def get_state(self) -> dict:
        """Iteration history as plain arrays (the data rows are saved by their owner).

        Returns
        -------
        dict
            ``n`` (iterations), ``K``, ``P``, ``K_next`` stacked per iteration, ``cond`` (per
            iteration: raw and scaled condition numbers, relative change, residual) and
            ``stopped``.
        """
        h = self.history
        return {
            "n": len(h),
            "K": np.array([s.K for s in h]).reshape(len(h), self.m, self.n),
            "P": np.array([s.P for s in h]).reshape(len(h), self.n, self.n),
            "K_next": np.array([s.K_next for s in h]).reshape(len(h), self.m, self.n),
            "cond": np.array(
                [[s.cond_raw, s.cond_scaled, s.rel_change, s.residual] for s in h]
            ).reshape(len(h), 4),
            "stopped": bool(self.stopped),
        }

    def set_state(self, state: dict) -> None:
        """Restore the history of :meth:`get_state` (the data are those of construction).

        Parameters
        ----------
        state : dict
            The entries of :meth:`get_state`.
        """
        n = int(state["n"])
        self.history = [
            IterationStep(
                k=i,
                K=np.array(state["K"][i], dtype=float),
                P=np.array(state["P"][i], dtype=float),
                K_next=np.array(state["K_next"][i], dtype=float),
                cond_raw=float(state["cond"][i][0]),
                cond_scaled=float(state["cond"][i][1]),
                rel_change=float(state["cond"][i][2]),
                residual=float(state["cond"][i][3]),
            )
            for i in range(n)
        ]
        self.stopped = bool(state["stopped"])


def policy_iteration(
    delta_xx,
    I_xx,
    I_xu,
    Q,
    R,
    K0,
    tol: float = TOL,
    max_iter: int = MAX_ITER,
    scale: bool = True,
    rank_rtol: float = RANK_RTOL,
    residual_tol: float = RESIDUAL_TOL,
    cond_warn: float = COND_WARN,
) -> PolicyIterationResult:
    """Check the rank condition, iterate to ``tol`` and return the verdict.

    Every entry of :attr:`PolicyIterationResult.warnings` (bad conditioning, no convergence, a
    Bellman residual above ``residual_tol``) is also raised as a :class:`PolicyIterationWarning`.

    Parameters
    ----------
    delta_xx : array_like
        ``x⊗x(t_{j+1}) − x⊗x(t_j)`` rows, (l, n²).
    I_xx : array_like
        ``∫ x⊗x`` rows, (l, n²).
    I_xu : array_like
        ``∫ x⊗u`` rows, (l, n·m).
    Q : array_like
        State weight (n, n).
    R : array_like
        Input weight (m, m).
    K0 : array_like
        Initial stabilising gain (m, n).
    tol : float, optional
        Relative stop criterion on ``P`` (default 1e-6).
    max_iter : int, optional
        Most iterations (default 30).
    scale : bool, optional
        Column scaling of the least squares (default True).
    rank_rtol : float, optional
        Relative rank tolerance (default 1e-12).
    residual_tol : float, optional
        Largest Bellman residual of a converged result (default 1e-2).
    cond_warn : float, optional
        Condition number above which to warn (default 1e8).

    Returns
    -------
    PolicyIterationResult
        The learned gain and the verdict.

    Raises
    ------
    RankConditionError
        The data do not determine ``P`` and ``K``.
    ValueError
        Wrong shapes or tolerances out of range.

    Examples
    --------
    Learn the LQR gain of ``ẋ = x + u`` (q = r = 1, ``K* = 1 + √2``) without using ``a`` or
    ``b``: ten intervals of 0.1 s of data sampled every 1 ms under ``u = −2x`` plus two tones
    (simulated exactly with the input held), from ``K0 = 2``. The iterates are Kleinman's
    (2.5, 2.41667, 2.41422, ...):

    >>> import numpy as np
    >>> from controllers.pi_data import DataCollector
    >>> from controllers.policy_iteration import policy_iteration
    >>> h, x = 1e-3, 1.0
    >>> data = DataCollector(n_state=1, n_input=1, n_intervals=10, rule="zoh")
    >>> data.start([[x]])
    >>> for k in range(1000):
    ...     u = -2.0 * x + np.sin(3 * k * h) + np.sin(11 * k * h)
    ...     x_next = np.exp(h) * x + (np.exp(h) - 1) * u
    ...     data.add_step([[x]], [[x_next]], [[u]], h)
    ...     x = x_next
    ...     if (k + 1) % 100 == 0:
    ...         data.close_interval([[x]])
    >>> result = policy_iteration(*data.rows(), Q=[[1.0]], R=[[1.0]], K0=[[2.0]])
    >>> result.converged, [round(float(s.K_next[0, 0]), 5) for s in result.history[:3]]
    (True, [2.5, 2.41667, 2.41422])
    >>> round(float(result.K[0, 0]), 5), round(float(1 + np.sqrt(2)), 5)
    (2.41421, 2.41421)
    """
    pi = PolicyIteration(
        delta_xx, I_xx, I_xu, Q, R, K0, tol=tol, max_iter=max_iter, scale=scale,
        rank_rtol=rank_rtol, residual_tol=residual_tol, cond_warn=cond_warn,
    )
    pi.run()
    res = pi.result()
    for note in res.warnings:
        warnings.warn(note, PolicyIterationWarning, stacklevel=2)
    return res
