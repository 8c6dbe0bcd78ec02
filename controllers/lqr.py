"""LQR validation: the reference solution, model-based Kleinman iteration and a learned-gain report.

Convention (continuous time, state feedback ``u = -K x``):

    dx/dt = A x + B u,    J = ∫ (xᵀ Q x + uᵀ R u) dt,    K* = R⁻¹ Bᵀ P*,
    Aᵀ P* + P* A − P* B R⁻¹ Bᵀ P* + Q = 0.

``A`` is (n, n), ``B`` (n, m), ``Q`` (n, n) symmetric positive semidefinite, ``R`` (m, m) symmetric
positive definite, gains ``K`` are (m, n). Units follow the state and input: for the IOIC outer loop
``x = [e (m), ė (m/s), f (N)]`` and ``u = ë (m/s²)``, so ``K = [1/s², 1/s, m/(N·s²)]``.

The reference gain is computed twice with python-control (``control.lqr`` and ``control.care``)
and the two are cross-checked; Kleinman's iteration (Kleinman 1968) is the model-based counterpart
of the data-driven policy iteration (Jiang & Jiang 2012) and is used to compare them step by step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_PSD_TOL = 1e-10  # relative tolerance on eigenvalues for PSD / PD checks
_STAB_TOL = 1e-9  # eigenvalues with real part above -_STAB_TOL count as not stable


def _as_matrices(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return float arrays (A, B, Q, R) with shapes checked; scalars R are accepted."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    if B.ndim == 1:
        B = B.reshape(-1, 1)
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    R = np.atleast_2d(np.asarray(R, dtype=float))
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square, got shape {A.shape}")
    if B.shape[0] != n:
        raise ValueError(f"B must have {n} rows (the size of A), got shape {B.shape}")
    m = B.shape[1]
    if Q.shape != (n, n):
        raise ValueError(f"Q must be {n}x{n} (the size of A), got shape {Q.shape}")
    if R.shape != (m, m):
        raise ValueError(f"R must be {m}x{m} (the number of inputs, columns of B), got {R.shape}")
    for name, M in (("A", A), ("B", B), ("Q", Q), ("R", R)):
        if not np.all(np.isfinite(M)):
            raise ValueError(f"{name} contains NaN or infinite entries")
    return A, B, Q, R


def check_weights(Q: np.ndarray, R: np.ndarray) -> None:
    """Raise ValueError unless Q is symmetric PSD and R symmetric PD (names the faulty one).

    Parameters
    ----------
    Q : numpy.ndarray
        State weight (n, n).
    R : numpy.ndarray
        Input weight (m, m).

    Raises
    ------
    ValueError
        When ``Q`` or ``R`` is not symmetric, ``Q`` has a negative eigenvalue or ``R`` a
        non-positive one (relative tolerance 1e-10).
    """
    for name, M in (("Q", Q), ("R", R)):
        if not np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())):
            raise ValueError(
                f"{name} must be symmetric; got {name} - {name}ᵀ != 0: use ({name} + {name}ᵀ)/2"
            )
    scale = max(1.0, float(np.abs(Q).max()))
    q_min = float(np.linalg.eigvalsh(Q).min())
    if q_min < -_PSD_TOL * scale:
        raise ValueError(
            f"Q must be positive semidefinite; its smallest eigenvalue is {q_min:.3g}: "
            "make every eigenvalue of Q >= 0 (e.g. nonnegative diagonal weights)"
        )
    r_min = float(np.linalg.eigvalsh(R).min())
    if r_min <= _PSD_TOL * max(1.0, float(np.abs(R).max())):
        raise ValueError(
            f"R must be positive definite; its smallest eigenvalue is {r_min:.3g}: "
            "make every eigenvalue of R > 0 (e.g. positive diagonal input weights)"
        )


def _unreachable_unstable_mode(A: np.ndarray, B: np.ndarray) -> complex | None:
    """PBH test: a mode of A with Re λ >= 0 that [A − λI, B] does not reach, or None."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if lam.real < -_STAB_TOL:
            continue
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if s[-1] <= 1e-9 * max(1.0, s[0]):
            return lam
    return None


def check_stabilisable(A: np.ndarray, B: np.ndarray) -> None:
    """Raise ValueError unless (A, B) is stabilisable (PBH test on modes with Re λ >= 0).

    Parameters
    ----------
    A : numpy.ndarray
        State matrix (n, n).
    B : numpy.ndarray
        Input matrix (n, m).

    Raises
    ------
    ValueError
        Naming the mode λ with Re λ >= 0 that the input cannot move.
    """
    lam = _unreachable_unstable_mode(A, B)
    if lam is not None:
        raise ValueError(
            f"(A, B) is not stabilisable: the mode λ = {lam:.4g} (Re λ >= 0) cannot be "
            "moved by the input; add an actuator that reaches it (change B) or change A"
        )


def check_detectable(A: np.ndarray, Q: np.ndarray) -> None:
    """Raise ValueError unless (Q, A) is detectable, so that the LQR solution is stabilising.

    The dual test: ``(Aᵀ, Qᵀ)`` stabilisable.

    Parameters
    ----------
    A : numpy.ndarray
        State matrix (n, n).
    Q : numpy.ndarray
        State weight (n, n).

    Raises
    ------
    ValueError
        Naming the mode λ with Re λ >= 0 that carries no cost.
    """
    lam = _unreachable_unstable_mode(A.T, Q.T)
    if lam is not None:
        raise ValueError(
            f"(Q, A) is not detectable: the mode λ = {lam:.4g} (Re λ >= 0) carries no cost; "
            "give Q weight on that mode"
        )


def check_stabilising_gain(A: np.ndarray, B: np.ndarray, K: np.ndarray, name: str = "K0") -> None:
    """Raise ValueError unless A - B K is Hurwitz (names the gain and the worst eigenvalue).

    Parameters
    ----------
    A : numpy.ndarray
        State matrix (n, n).
    B : numpy.ndarray
        Input matrix (n, m).
    K : numpy.ndarray
        Gain (m, n) of ``u = -K x``.
    name : str, optional
        Name of the gain in the message (default ``"K0"``).

    Raises
    ------
    ValueError
        When ``K`` has the wrong shape or ``A - B K`` has an eigenvalue with
        ``Re >= -1e-9``.
    """
    K = np.atleast_2d(np.asarray(K, dtype=float))
    if K.shape != (B.shape[1], A.shape[0]):
        raise ValueError(f"{name} must have shape {(B.shape[1], A.shape[0])}, got {K.shape}")
    eigs = np.linalg.eigvals(A - B @ K)
    worst = eigs[np.argmax(eigs.real)]
    if worst.real >= -_STAB_TOL:
        raise ValueError(
            f"{name} = {K.ravel().tolist()} is not stabilising: A - B {name} has the eigenvalue "
            f"{worst:.4g} with Re >= 0; choose {name} so that every eigenvalue of A - B {name} "
            "has a negative real part (e.g. a stiffer, better damped initial impedance)"
        )


def lqr_reference(A, B, Q, R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Optimal gain with python-control: returns ``(K*, P*, closed-loop eigenvalues)``.

    ``control.lqr`` and ``control.care`` are both called and must agree to 1e-8 relative.
    python-control is imported here, on the first call, not with this module (its import
    takes seconds: FMUs that never call this do not pay for it).

    Parameters
    ----------
    A : array_like
        State matrix (n, n).
    B : array_like
        Input matrix (n, m); a 1-D array is one column.
    Q : array_like
        State weight (n, n), symmetric positive semidefinite.
    R : array_like
        Input weight (m, m), symmetric positive definite; a scalar for m = 1.

    Returns
    -------
    K : numpy.ndarray
        Optimal gain ``K* = R⁻¹ Bᵀ P*`` (m, n), in the units of ``u`` per unit of ``x``.
    P : numpy.ndarray
        Stabilising solution ``P*`` of the Riccati equation (n, n).
    eigs : numpy.ndarray
        Eigenvalues of ``A − B K*`` [1/s], sorted.

    Raises
    ------
    ValueError
        Bad input (wrong shapes, NaN, Q not PSD, R not PD, (A, B) not stabilisable, (Q, A) not
        detectable), naming the culprit.
    RuntimeError
        When ``control.lqr`` and ``control.care`` disagree.

    Examples
    --------
    For ``ẋ = a x + b u`` the Riccati equation ``2 a P − P² b²/r + q = 0`` gives
    ``K* = (a + sqrt(a² + b² q / r)) / b``; with a = b = q = r = 1, ``K* = 1 + √2``:

    >>> import numpy as np
    >>> from controllers.lqr import lqr_reference
    >>> K, P, eigs = lqr_reference([[1.0]], [[1.0]], [[1.0]], [[1.0]])
    >>> round(float(K[0, 0]), 9), round(float(1 + np.sqrt(2)), 9)
    (2.414213562, 2.414213562)
    >>> np.round(eigs.real, 9).tolist()  # a − b K* = −√2
    [-1.414213562]
    """
    A, B, Q, R = _as_matrices(A, B, Q, R)
    check_weights(Q, R)
    check_stabilisable(A, B)
    check_detectable(A, Q)
    import control  # here, not at module level: importing it costs ~1 s, FMUs need it rarely

    K, P, eigs = control.lqr(A, B, Q, R)
    P2, eigs2, K2 = control.care(A, B, Q, R)
    K, P, K2, P2 = (np.asarray(M, dtype=float) for M in (K, P, K2, P2))
    for what, X, Y in (("K", K, K2), ("P", P, P2)):
        err = np.linalg.norm(X - Y) / max(np.linalg.norm(X), 1e-300)
        if err > 1e-8:
            raise RuntimeError(
                f"control.lqr and control.care disagree on {what}: rel. diff {err:.3g}"
            )
    return K, P, np.sort_complex(np.asarray(eigs))


def lyapunov_cost(A, B, Q, R, K) -> np.ndarray:
    """Cost matrix P of the stabilising gain K: (A-BK)ᵀP + P(A-BK) + Q + KᵀRK = 0.

    ``x0ᵀ P x0`` is the cost ``∫ (xᵀQx + uᵀRu) dt`` of ``u = −K x`` from ``x0``.

    Parameters
    ----------
    A : array_like
        State matrix (n, n).
    B : array_like
        Input matrix (n, m).
    Q : array_like
        State weight (n, n).
    R : array_like
        Input weight (m, m).
    K : array_like
        A stabilising gain (m, n) (not checked: an unstable one gives a meaningless P).

    Returns
    -------
    numpy.ndarray
        ``P`` (n, n), symmetrised.

    Raises
    ------
    ValueError
        When the shapes do not match or an entry is not finite.

    Examples
    --------
    For a scalar system ``P = (q + r k²) / (2 (b k − a))``:

    >>> from controllers.lqr import lyapunov_cost
    >>> float(lyapunov_cost([[1.0]], [[1.0]], [[1.0]], [[1.0]], [[2.0]])[0, 0])
    2.5
    """
    A, B, Q, R = _as_matrices(A, B, Q, R)
    K = np.atleast_2d(np.asarray(K, dtype=float))
    Ak = A - B @ K
    import scipy.linalg  # lazily, like control: FMU instantiation should not pay for it

    P = scipy.linalg.solve_continuous_lyapunov(Ak.T, -(Q + K.T @ R @ K))
    return 0.5 * (P + P.T)


def kleinman_iteration(
    A, B, Q, R, K0, tol: float = 1e-12, max_iter: int = 50
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Model-based policy iteration (Kleinman 1968) from the stabilising gain ``K0``.

    Returns the list ``[(K_0, P_0), (K_1, P_1), ...]``: ``P_k`` is the cost matrix of ``K_k``
    (a Lyapunov solve) and ``K_{k+1} = R⁻¹ Bᵀ P_k``. It stops after the first ``k >= 1`` with
    ``‖P_k − P_{k−1}‖_F <= tol · ‖P_k‖_F`` (relative, so it is independent of the state units),
    or after ``max_iter`` evaluations.

    Parameters
    ----------
    A : array_like
        State matrix (n, n).
    B : array_like
        Input matrix (n, m).
    Q : array_like
        State weight (n, n), symmetric PSD.
    R : array_like
        Input weight (m, m), symmetric PD.
    K0 : array_like
        Initial gain (m, n); ``A − B K0`` must be Hurwitz.
    tol : float, optional
        Relative stop criterion on ``P`` (default 1e-12).
    max_iter : int, optional
        Most cost evaluations (default 50).

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        ``(K_k, P_k)`` for k = 0, 1, ...; the last ``K_k`` is within ``tol`` of ``K*``.

    Raises
    ------
    ValueError
        Bad weights, ``(A, B)`` not stabilisable, or ``K0`` not stabilising.

    Examples
    --------
    From ``K0 = 2`` on ``ẋ = x + u`` (q = r = 1) the gains converge quadratically to
    ``1 + √2``:

    >>> from controllers.lqr import kleinman_iteration
    >>> steps = kleinman_iteration([[1.0]], [[1.0]], [[1.0]], [[1.0]], [[2.0]])
    >>> [round(float(K[0, 0]), 6) for K, _ in steps]
    [2.0, 2.5, 2.416667, 2.414216, 2.414214]
    >>> round(float(steps[-1][0][0, 0]), 9)
    2.414213562
    """
    A, B, Q, R = _as_matrices(A, B, Q, R)
    check_weights(Q, R)
    check_stabilisable(A, B)
    K = np.atleast_2d(np.asarray(K0, dtype=float))
    check_stabilising_gain(A, B, K, "K0")
    history: list[tuple[np.ndarray, np.ndarray]] = []
    P_prev = None
    for _ in range(max_iter):
        P = lyapunov_cost(A, B, Q, R, K)
        history.append((K.copy(), P))
        if P_prev is not None and np.linalg.norm(P - P_prev) <= tol * np.linalg.norm(P):
            break
        P_prev = P
        K = np.linalg.solve(R, B.T @ P)
    return history


@dataclass(frozen=True, eq=False)
class GainReport:
    """How close a learned gain is to the LQR optimum (all arrays numpy, units of the model).

    Built by :func:`learned_gain_report`; ``str()`` gives :meth:`to_markdown`.

    Parameters
    ----------
    K_learned : numpy.ndarray
        The learned gain K (m, n).
    K_optimal : numpy.ndarray
        python-control's optimum K* (m, n).
    relative_error : float
        ``‖K − K*‖_F / ‖K*‖_F``.
    eigs_learned : numpy.ndarray
        Eigenvalues of ``A − B K`` [1/s], sorted.
    eigs_optimal : numpy.ndarray
        Eigenvalues of ``A − B K*`` [1/s], sorted.
    stable : bool
        Every eigenvalue of ``A − B K`` has ``Re < −1e-9``.
    x0 : numpy.ndarray
        The initial state of the costs (n,).
    cost_learned : float
        ``x0ᵀ P_K x0`` (inf if K is not stabilising).
    cost_optimal : float
        ``x0ᵀ P* x0``.
    """

    K_learned: np.ndarray
    K_optimal: np.ndarray
    relative_error: float
    eigs_learned: np.ndarray
    eigs_optimal: np.ndarray
    stable: bool
    x0: np.ndarray
    cost_learned: float
    cost_optimal: float

    @property
    def cost_ratio(self) -> float:
        """cost_learned / cost_optimal (>= 1 up to rounding for any stabilising K)."""
        return self.cost_learned / self.cost_optimal if self.cost_optimal > 0 else float("nan")

    def to_markdown(self) -> str:
        """A small Markdown table for reports.

        Returns
        -------
        str
            A two-column table (quantity, value) of every field and :attr:`cost_ratio`.
        """

        def vec(v) -> str:
            return "[" + ", ".join(f"{x:.6g}" for x in np.ravel(v)) + "]"

        def eig(v) -> str:
            return ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in np.ravel(v))

        rows = [
            ("learned gain K", vec(self.K_learned)),
            ("optimal gain K* (python-control)", vec(self.K_optimal)),
            ("relative error ‖K − K*‖/‖K*‖", f"{self.relative_error:.3e}"),
            ("closed-loop eigenvalues with K", eig(self.eigs_learned)),
            ("closed-loop eigenvalues with K*", eig(self.eigs_optimal)),
            ("stable", "yes" if self.stable else "NO"),
            ("x0", vec(self.x0)),
            ("cost x0ᵀ P_K x0", f"{self.cost_learned:.6g}"),
            ("optimal cost x0ᵀ P* x0", f"{self.cost_optimal:.6g}"),
            ("cost ratio", f"{self.cost_ratio:.9f}"),
        ]
        lines = ["| quantity | value |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in rows]
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.to_markdown()


def learned_gain_report(A, B, Q, R, K_learned, x0=None) -> GainReport:
    """Compare ``K_learned`` with the python-control optimum.

    Parameters
    ----------
    A : array_like
        State matrix (n, n).
    B : array_like
        Input matrix (n, m).
    Q : array_like
        State weight (n, n).
    R : array_like
        Input weight (m, m).
    K_learned : array_like
        The gain to judge, (m, n) or its m·n entries for m = 1.
    x0 : array_like or None, optional
        Initial state of the cost comparison (n,); None (default) is all ones.

    Returns
    -------
    GainReport
        Errors, eigenvalues and costs of ``K_learned`` against :func:`lqr_reference`.

    Raises
    ------
    ValueError
        As :func:`lqr_reference`, or a ``K_learned`` or ``x0`` of the wrong shape.

    Examples
    --------
    A gain of 2 instead of ``1 + √2`` on ``ẋ = x + u`` costs 2.5 instead of 2.414 from x0 = 1:

    >>> from controllers.lqr import learned_gain_report
    >>> report = learned_gain_report([[1.0]], [[1.0]], [[1.0]], [[1.0]], [[2.0]], x0=[1.0])
    >>> report.stable, report.cost_learned, round(report.cost_ratio, 9)
    (True, 2.5, 1.035533906)
    """
    A, B, Q, R = _as_matrices(A, B, Q, R)
    K_opt, P_opt, eigs_opt = lqr_reference(A, B, Q, R)
    K = np.atleast_2d(np.asarray(K_learned, dtype=float))
    if K.shape != K_opt.shape:
        raise ValueError(f"K_learned must have shape {K_opt.shape}, got {K.shape}")
    x0 = np.ones(A.shape[0]) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if x0.shape != (A.shape[0],):
        raise ValueError(f"x0 must have length {A.shape[0]}, got shape {x0.shape}")
    eigs = np.sort_complex(np.linalg.eigvals(A - B @ K))
    stable = bool(np.all(eigs.real < -_STAB_TOL))
    cost = float(x0 @ lyapunov_cost(A, B, Q, R, K) @ x0) if stable else float("inf")
    return GainReport(
        K_learned=K,
        K_optimal=K_opt,
        relative_error=float(np.linalg.norm(K - K_opt) / np.linalg.norm(K_opt)),
        eigs_learned=eigs,
        eigs_optimal=eigs_opt,
        stable=stable,
        x0=x0,
        cost_learned=cost,
        cost_optimal=float(x0 @ P_opt @ x0),
    )


def sampled_data_lqr(A, B, Q, R, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The sampled-data optimum: ``(K_d, P_d)`` for ``u(t) = −K_d x(t_k)`` held over each step.

    The plant is discretised with the input held (ZOH) and the *continuous* cost
    ``∫ (xᵀQx + uᵀRu) dt`` exactly over a step (Van Loan 1978): with ``F = [[A, B], [0, 0]]`` and
    ``W = diag(Q, R)``, ``expm([[−Fᵀ, W], [0, F]] h) = [[·, G₁₂], [0, Φ]]``, the step map is
    ``Φ = [[A_d, B_d], [0, I]]`` and the step cost ``[x; u]ᵀ Φᵀ G₁₂ [x; u]``, i.e. the weights
    ``Q_d, N_d, R_d`` (with a cross term). ``K_d = (R_d + B_dᵀ P_d B_d)⁻¹ (B_dᵀ P_d A_d + N_dᵀ)``
    from the discrete Riccati equation (scipy). ``K_d → K*`` as ``h → 0``; ``x(t_k)ᵀ P_d x(t_k)``
    is the continuous cost of the sampled loop from ``x(t_k)``.

    Parameters
    ----------
    A : array_like
        State matrix (n, n) of the continuous plant.
    B : array_like
        Input matrix (n, m).
    Q : array_like
        State weight (n, n) of the continuous cost.
    R : array_like
        Input weight (m, m) of the continuous cost.
    h : float
        Sampling step [s], > 0.

    Returns
    -------
    K_d : numpy.ndarray
        The sampled-data optimal gain (m, n).
    P_d : numpy.ndarray
        Its cost matrix (n, n), symmetrised.

    Raises
    ------
    ValueError
        When ``h`` is not positive or the matrices do not fit.

    Examples
    --------
    The gain approaches the continuous ``1 + √2`` of ``ẋ = x + u`` as the step shrinks:

    >>> from controllers.lqr import sampled_data_lqr
    >>> [round(float(sampled_data_lqr([[1.0]], [[1.0]], [[1.0]], [[1.0]], h)[0][0, 0]), 4)
    ...  for h in (0.1, 0.01, 0.001)]
    [2.2544, 2.3973, 2.4125]
    """
    A, B, Q, R = _as_matrices(A, B, Q, R)
    if not h > 0:
        raise ValueError(f"sampling step h must be > 0 s, got {h}")
    import scipy.linalg

    n, m = B.shape
    F = np.zeros((n + m, n + m))
    F[:n, :n], F[:n, n:] = A, B
    W = np.zeros((n + m, n + m))
    W[:n, :n], W[n:, n:] = Q, R
    M = np.block([[-F.T, W], [np.zeros_like(F), F]])
    G = scipy.linalg.expm(M * h)
    Phi = G[n + m :, n + m :]
    Wd = Phi.T @ G[: n + m, n + m :]
    Wd = 0.5 * (Wd + Wd.T)
    Ad, Bd = Phi[:n, :n], Phi[:n, n:]
    Qd, Nd, Rd = Wd[:n, :n], Wd[:n, n:], Wd[n:, n:]
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Qd, Rd, s=Nd)
    K = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T @ P @ Ad + Nd.T)
    return K, 0.5 * (P + P.T)
