"""Identifiability of calibration parameters from the identification Jacobian.

The identification Jacobian ``J`` (residuals x parameters, at the nominal parameters) is first
column-scaled to unit column norms, so metres and radians are compared fairly and the result does
not depend on units. On the scaled Jacobian ``Js``:

- singular values, numerical rank (``sigma_i > rtol * sigma_max``), condition number of the
  identifiable columns;
- observability indices (names as in Sun & Hollerbach, ICRA 2008), on the identifiable columns,
  ``L`` parameters, ``m`` poses, singular values ``sigma_1 >= ... >= sigma_L``:
  O1 = (sigma_1 ... sigma_L)^(1/L) / sqrt(m) (Borm & Menq), O2 = sigma_L / sigma_1 (inverse
  condition number, Driels & Pathre), O3 = sigma_L (minimum singular value, Nahvi et al.),
  O4 = sigma_L^2 / sigma_1 (noise amplification index, Nahvi & Hollerbach),
  O5 = 1 / (1/sigma_1 + ... + 1/sigma_L);
- the identifiable subset: the first ``rank`` pivots of a column-pivoted QR
  (``scipy.linalg.qr(pivoting=True)``); the rest are dropped (kept at their nominal values). The
  QR runs on ``Js`` or, if ``prior_scale`` (the expected size of each parameter's error) is given,
  on ``J * prior_scale``: of two parameters that enter only as a combination, the one with the
  larger expected effect is kept, so the kept one absorbs a *small* change (this keeps e.g. the
  LDPSO-BT optimum inside a swarm's search box);
- the unidentifiable combinations, named: a basis of the null space of ``J`` with one vector per
  dropped parameter (unit entry there, zero on the other dropped ones), described in words, e.g.
  ``"d2 and d3 enter only as d2 + d3"`` or ``"alpha6 has no effect on the measurements"``.

Examples
--------
A Jacobian whose first two columns are equal: the measurements see only the sum of the two
parameters, so the rank is 2 and one of them is dropped, named with the combination:

>>> import numpy as np
>>> J = np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 1.0], [0.0, 0.0, 3.0], [1.0, 1.0, 1.0]])
>>> result = analyse(J, ["d2", "d3", "a1"], n_poses=2)
>>> result.rank, result.identifiable, result.dropped
(2, ['d2', 'a1'], ['d3'])
>>> result.null_combinations
['d3 and d2 enter only as d3 + d2']
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg


class UnidentifiableError(ValueError):
    """The pose set cannot identify parameters the model could identify; names them.

    Raised by :func:`calibration.calibrate.check_identifiable` (a ``ValueError``: bad input).
    """


@dataclass
class Identifiability:
    """The result of :func:`analyse`; all index values are on the column-scaled Jacobian.

    Parameters
    ----------
    names : list of str
        All parameters, in the column order of the Jacobian.
    singular_values : numpy.ndarray
        Singular values of the column-scaled Jacobian (all columns), descending.
    rank : int
        Numerical rank (``sigma_i > rtol * sigma_max``).
    identifiable : list of str
        The kept parameters (the first ``rank`` QR pivots), in the order of ``names``.
    dropped : list of str
        The others (kept at their nominal values), in the order of ``names``.
    condition_number : float
        ``sigma_1 / sigma_L`` of the identifiable columns (inf when none is).
    observability : dict of str to float
        O1–O5 of :func:`observability_indices` on the identifiable columns.
    null_combinations : list of str, optional
        One sentence per dropped parameter (:func:`describe_null_vector`).
    null_vectors : numpy.ndarray or None, optional
        Null-space basis in parameter units, (len(names), len(dropped)), identity on the
        dropped rows; ``None`` when nothing is dropped.
    n_poses : int, optional
        Number of poses (for O1; default 0).
    """

    names: list[str]
    singular_values: np.ndarray
    rank: int
    identifiable: list[str]
    dropped: list[str]
    condition_number: float
    observability: dict[str, float]
    null_combinations: list[str] = field(default_factory=list)
    null_vectors: np.ndarray | None = None
    n_poses: int = 0

    @property
    def identifiable_index(self) -> np.ndarray:
        """Indices of the identifiable parameters in ``names``."""
        return np.array([self.names.index(n) for n in self.identifiable], dtype=int)

    def summary(self) -> str:
        """A Markdown summary: counts, the identifiable and dropped sets, the condition number,
        the observability indices and the unidentifiable combinations.

        Returns
        -------
        str
            Markdown list lines joined by newlines.
        """
        lines = [
            f"- parameters: {len(self.names)}, poses: {self.n_poses}, rank: {self.rank}",
            f"- identifiable ({len(self.identifiable)}): {', '.join(self.identifiable)}",
            f"- dropped ({len(self.dropped)}): {', '.join(self.dropped) or 'none'}",
            f"- condition number (column-scaled, identifiable set): {self.condition_number:.4g}",
            "- observability indices: "
            + ", ".join(f"{k} = {v:.4g}" for k, v in self.observability.items()),
        ]
        if self.null_combinations:
            lines.append("- unidentifiable:")
            lines += [f"  - {c}" for c in self.null_combinations]
        return "\n".join(lines)


def observability_indices(sigma: np.ndarray, n_poses: int) -> dict[str, float]:
    """O1–O5 from the singular values ``sigma`` of the (scaled) identifiable Jacobian.

    Parameters
    ----------
    sigma : numpy.ndarray
        Singular values (any order), all positive.
    n_poses : int
        Number of poses ``m`` (O1 divides by ``sqrt(m)``; 0 counts as 1).

    Returns
    -------
    dict of str to float
        ``O1`` .. ``O5`` as defined in the module docstring.

    Examples
    --------
    With ``sigma = (4, 1)`` and 4 poses: O1 = sqrt(4 * 1) / 2, O2 = 1/4, O3 = 1, O4 = 1/4,
    O5 = 1 / (1/4 + 1):

    >>> observability_indices(np.array([4.0, 1.0]), 4)
    {'O1': 1.0, 'O2': 0.25, 'O3': 1.0, 'O4': 0.25, 'O5': 0.8}
    """
    s = np.sort(np.asarray(sigma, dtype=float))[::-1]
    L = s.size
    return {
        "O1": float(np.exp(np.mean(np.log(s))) / np.sqrt(max(n_poses, 1))),
        "O2": float(s[-1] / s[0]),
        "O3": float(s[-1]),
        "O4": float(s[-1] ** 2 / s[0]),
        "O5": float(1.0 / np.sum(1.0 / s)) if L else 0.0,
    }


def _fmt_coef(c: float) -> str:
    if abs(c - round(c)) < 1e-6 and abs(c) < 1e6:
        c = round(c)
        return "" if abs(c) == 1 else f"{abs(c):g}·"
    return f"{abs(c):.4g}·"


def describe_null_vector(v: np.ndarray, names: list[str], pivot: int, tol: float = 1e-6) -> str:
    """Words for one null-space direction ``v`` (``v[pivot] == 1``).

    Parameters
    ----------
    v : numpy.ndarray
        A direction of parameter change that leaves the measurements unchanged (``J v = 0``).
    names : list of str
        The parameter names.
    pivot : int
        Index of the dropped parameter the direction belongs to.
    tol : float, optional
        Entries below ``tol * max |v|`` count as zero (default 1e-6).

    Returns
    -------
    str
        "p has no effect on the measurements", "p and q enter only as p + c·q" or, with more
        parameters, which change leaves the measurements unchanged.

    Examples
    --------
    >>> describe_null_vector(np.array([1.0, 0.5]), ["x", "y"], 0)  # J_y = -2 J_x
    'x and y enter only as x - 2·y'
    """
    nz = [i for i in np.flatnonzero(np.abs(v) > tol * np.max(np.abs(v)))]
    if nz == [pivot]:
        return f"{names[pivot]} has no effect on the measurements"
    others = [i for i in nz if i != pivot]
    if len(others) == 1:
        j = others[0]
        # measurements depend on (x_p, x_j) only through x_p - x_j / v_j
        c = -1.0 / v[j]
        sign = "+" if c > 0 else "-"
        return (
            f"{names[pivot]} and {names[j]} enter only as "
            f"{names[pivot]} {sign} {_fmt_coef(c)}{names[j]}"
        )
    terms = " ".join(f"{'+' if v[i] > 0 else '-'} {_fmt_coef(v[i])}{names[i]}" for i in others)
    return (
        f"{names[pivot]} is not separable from {', '.join(names[i] for i in others)}: "
        f"the change d{names[pivot]} = 1 with {terms.lstrip('+ ')} (per unit) leaves the "
        "measurements unchanged"
    )


def analyse(
    J: np.ndarray,
    names: list[str],
    n_poses: int = 0,
    rtol: float = 1e-8,
    prior_scale: np.ndarray | None = None,
) -> Identifiability:
    """Identifiability of the parameters ``names`` (columns of ``J``); see the module docstring.

    Parameters
    ----------
    J : numpy.ndarray
        Identification Jacobian, (residuals, parameters), in any units.
    names : list of str
        One name per column.
    n_poses : int, optional
        Number of poses (for O1; default 0).
    rtol : float, optional
        Relative singular value threshold of the numerical rank (default 1e-8).
    prior_scale : numpy.ndarray or None, optional
        Expected size of each parameter's error [m, rad]; the pivoted QR then ranks ``J *
        prior_scale`` (default ``None``: the column-scaled ``Js``).

    Returns
    -------
    Identifiability
        Rank, identifiable and dropped sets, indices, null-space combinations.

    Raises
    ------
    ValueError
        When ``J`` is not 2-D with one column per name.
    """
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[1] != len(names):
        raise ValueError(f"Jacobian of shape {J.shape} does not match {len(names)} parameter names")
    norms = np.linalg.norm(J, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    Js = J / scale
    sigma = np.linalg.svd(Js, compute_uv=False)
    smax = sigma[0] if sigma.size and sigma[0] > 0 else 1.0
    rank = int(np.sum(sigma > rtol * smax))
    Jp = Js if prior_scale is None else J * np.asarray(prior_scale, dtype=float)
    _, _, piv = scipy.linalg.qr(Jp, mode="economic", pivoting=True)
    ident = sorted(piv[:rank].tolist())
    drop = sorted(piv[rank:].tolist())
    if ident:
        s_id = np.linalg.svd(Js[:, ident], compute_uv=False)
        cond = float(s_id[0] / s_id[-1])
        obs = observability_indices(s_id, n_poses)
    else:
        cond, obs = float("inf"), {}
    combos, N = [], None
    if drop:
        _, _, Vt = np.linalg.svd(Js, full_matrices=Js.shape[0] < Js.shape[1])
        Nz = Vt[rank:].T  # null space in scaled coordinates
        Nx = Nz / scale[:, None]  # in parameter units
        N = Nx @ np.linalg.inv(Nx[drop, :])  # identity on the dropped parameters
        N[np.abs(N) < 1e-9 * np.max(np.abs(N), axis=0)] = 0.0
        combos = [describe_null_vector(N[:, k], names, p) for k, p in enumerate(drop)]
    return Identifiability(
        names=list(names),
        singular_values=sigma,
        rank=rank,
        identifiable=[names[i] for i in ident],
        dropped=[names[i] for i in drop],
        condition_number=cond,
        observability=obs,
        null_combinations=combos,
        null_vectors=N,
        n_poses=n_poses,
    )


def greedy_d_optimal(
    blocks: list[np.ndarray], count: int, start: list[int] | None = None
) -> list[int]:
    """Greedy D-optimal pose selection: indices of ``count`` candidate poses.

    Each step adds the candidate that maximises ``log det(sum_j J_j^T J_j)``, via
    ``det(A + B^T B) = det(A) det(I + B A^-1 B^T)`` (``A`` starts at ``1e-9 I``).

    Parameters
    ----------
    blocks : list of numpy.ndarray
        ``blocks[i]`` is the (k, p) Jacobian block of candidate pose ``i`` (identifiable,
        scaled columns).
    count : int
        Number of poses wanted (including ``start``).
    start : list of int or None, optional
        Candidates already chosen (default ``None``: none).

    Returns
    -------
    list of int
        Chosen candidate indices, in the order chosen.

    Examples
    --------
    A duplicate adds no information: after pose 0 the greedy step takes the orthogonal pose 2,
    not pose 1 (equal to 0) or pose 3 (between them).

    >>> blocks = [np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]),
    ...           np.array([[0.0, 1.0]]), np.array([[0.7, 0.7]])]
    >>> greedy_d_optimal(blocks, 2)
    [0, 2]
    """
    p = blocks[0].shape[1]
    chosen = list(start or [])
    A = 1e-9 * np.eye(p) + sum((blocks[i].T @ blocks[i] for i in chosen), np.zeros((p, p)))
    while len(chosen) < count:
        Ainv = np.linalg.inv(A)
        gains = np.full(len(blocks), -np.inf)
        for i, B in enumerate(blocks):
            if i not in chosen:
                gains[i] = np.linalg.slogdet(np.eye(B.shape[0]) + B @ Ainv @ B.T)[1]
        best = int(np.argmax(gains))
        chosen.append(best)
        A = A + blocks[best].T @ blocks[best]
    return chosen
