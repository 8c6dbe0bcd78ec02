"""Data-driven policy iteration for continuous-time LQR (seed 002 eq. 9; Jiang & Jiang 2012).

For the behaviour data of one axis (rows from :mod:`controllers.ioic_data`), iteration ``k`` solves

    Θ_k [vec_s(P_k); vec(K_{k+1})] = Ξ_k  (least squares),
    Θ_k = [δ_xx D, −2 I_xx (I_p ⊗ K_kᵀ R) − 2 I_xu (I_p ⊗ R)],   Ξ_k = −I_xx vec(Q + K_kᵀ R K_k),

where ``D`` is the duplication matrix (``vec(P) = D vec_s(P)`` for symmetric ``P``, so the
``p(p+1)/2`` distinct entries of ``P_k`` are the unknowns) and ``vec`` is column-major. On exact
data ``(P_k, K_{k+1})`` equal Kleinman's model-based iterates. Columns of ``Θ_k`` are scaled to
unit norm before the solve (their norms differ by orders of magnitude: δ_xx rows in m², N², ... );
the condition numbers before and after scaling are kept in the history.

Rank condition: ``rank [I_xx D, I_xu] = p(p+1)/2 + p·r`` (9 for p = 3, r = 1), checked on the
column-scaled matrix. Stop after the first ``k >= 1`` with ``‖P_k − P_{k−1}‖_F <= tol ‖P_k‖_F``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class RankConditionError(ValueError):
    """The learning data do not determine ``P`` and ``K`` (rank [I_xx, I_xu] too small)."""


def duplication_matrix(p: int) -> np.ndarray:
    """``D`` (p², p(p+1)/2) with ``vec(P) = D vec_s(P)``, vec_s = upper triangle row by row."""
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


def check_rank(I_xx: np.ndarray, I_xu: np.ndarray, rtol: float = 1e-9, where: str = "") -> int:
    """Raise :class:`RankConditionError` unless rank [I_xx D, I_xu] = p(p+1)/2 + p·r; return it."""
    l, pp = I_xx.shape
    p = int(round(np.sqrt(pp)))
    r = I_xu.shape[1] // p
    need = p * (p + 1) // 2 + p * r
    at = f" ({where})" if where else ""
    if l < need:
        raise RankConditionError(
            f"learning window too short{at}: {l} intervals give {l} equations, the rank condition "
            f"needs at least p(p+1)/2 + p·r = {need}; use at least {need} learning intervals "
            "(more is better, e.g. 3-4x)"
        )
    M, _ = _scaled(np.hstack([I_xx @ duplication_matrix(p), I_xu]))
    sv = np.linalg.svd(M, compute_uv=False)
    rank = int(np.sum(sv > rtol * sv[0])) if sv[0] > 0 else 0
    if rank < need:
        raise RankConditionError(
            f"learning data fail the rank condition{at}: rank [I_xx, I_xu] = {rank} < "
            f"p(p+1)/2 + p·r = {need} (smallest scaled singular value {sv[-1]:.2e}); excite more: "
            "lengthen the learning window, add exploration tones, widen the band or raise the "
            "amplitude"
        )
    return rank


@dataclass(frozen=True, eq=False)
class IterationStep:
    """One data-driven iteration: the gain evaluated, its cost matrix, the improved gain."""

    k: int
    K: np.ndarray  # K_k (r, p)
    P: np.ndarray  # P_k (p, p)
    K_next: np.ndarray  # K_{k+1} (r, p)
    cond_raw: float  # condition number of Θ_k without column scaling
    cond_scaled: float  # with column scaling
    rel_change: float  # ‖P_k − P_{k−1}‖_F / ‖P_k‖_F (inf for k = 0)


@dataclass(eq=False)
class PolicyIteration:
    """Step-wise data-driven policy iteration of one axis (so an FMU can spread or save it).

    ``delta_xx, I_xx`` are (l, p²), ``I_xu`` (l, p·r); ``Q`` (p, p), ``R`` (r, r), ``K0`` (r, p).
    """

    delta_xx: np.ndarray
    I_xx: np.ndarray
    I_xu: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K0: np.ndarray
    tol: float = 1e-7
    max_iter: int = 30
    scale: bool = True
    history: list[IterationStep] = field(default_factory=list)
    converged: bool = False

    def __post_init__(self) -> None:
        self.Q = np.atleast_2d(np.asarray(self.Q, dtype=float))
        self.R = np.atleast_2d(np.asarray(self.R, dtype=float))
        self.K0 = np.atleast_2d(np.asarray(self.K0, dtype=float))
        self.p = self.Q.shape[0]
        self.r = self.R.shape[0]
        self._D = duplication_matrix(self.p)
        self._dxx = self.delta_xx @ self._D

    @property
    def K(self) -> np.ndarray:
        """The latest improved gain (K0 before the first iteration)."""
        return self.history[-1].K_next if self.history else self.K0

    @property
    def done(self) -> bool:
        return self.converged or len(self.history) >= self.max_iter

    def step(self) -> IterationStep:
        """Run one iteration (eq. 9) and append it to :attr:`history`."""
        p, r, Q, R = self.p, self.r, self.Q, self.R
        K = self.K
        Ip = np.eye(p)
        Theta = np.hstack(
            [self._dxx, -2 * self.I_xx @ np.kron(Ip, K.T @ R) - 2 * self.I_xu @ np.kron(Ip, R)]
        )
        Qk = Q + K.T @ R @ K
        Xi = -self.I_xx @ Qk.reshape(-1, order="F")
        if self.scale:
            Ts, s = _scaled(Theta)
        else:
            Ts, s = Theta, np.ones(Theta.shape[1])
        y, *_ = np.linalg.lstsq(Ts, Xi, rcond=None)
        x = y / s
        nps = p * (p + 1) // 2
        P = _unvec_sym(x[:nps], p)
        K_next = x[nps:].reshape((r, p), order="F")
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"policy iteration {len(self.history)} produced NaN/inf")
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
        )
        self.history.append(step)
        if step.k >= 1 and dP <= self.tol:
            self.converged = True
        return step

    def run(self) -> np.ndarray:
        """Iterate until converged or ``max_iter``; return the final gain ``K_{k+1}``."""
        while not self.done:
            self.step()
        return self.K

    def get_state(self) -> dict:
        """Iteration history as plain arrays (the data rows are saved by their owner)."""
        h = self.history
        return {
            "n": len(h),
            "K": np.array([s.K for s in h]).reshape(len(h), self.r, self.p),
            "P": np.array([s.P for s in h]).reshape(len(h), self.p, self.p),
            "K_next": np.array([s.K_next for s in h]).reshape(len(h), self.r, self.p),
            "cond": np.array([[s.cond_raw, s.cond_scaled, s.rel_change] for s in h]).reshape(
                len(h), 3
            ),
            "converged": bool(self.converged),
        }

    def set_state(self, state: dict) -> None:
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
            )
            for i in range(n)
        ]
        self.converged = bool(state["converged"])


def policy_iteration(
    delta_xx, I_xx, I_xu, Q, R, K0, tol: float = 1e-7, max_iter: int = 30, scale: bool = True
) -> PolicyIteration:
    """Check the rank condition, iterate eq. 9 to ``tol`` and return the finished iteration."""
    check_rank(np.asarray(I_xx, dtype=float), np.asarray(I_xu, dtype=float))
    pi = PolicyIteration(
        np.asarray(delta_xx, dtype=float),
        np.asarray(I_xx, dtype=float),
        np.asarray(I_xu, dtype=float),
        Q,
        R,
        K0,
        tol=tol,
        max_iter=max_iter,
        scale=scale,
    )
    pi.run()
    return pi
