"""A nonlinear least-squares problem on one CasADi residual, shared by every solver.

``r(x, data)`` is a symbolic (SX) residual vector of the unknowns ``x`` and a flat data vector
(joint angles and measurements). From it we build, once:

- ``residual(x)`` and ``residual_jacobian(x)`` (exact Jacobian ``dr/dx`` by ``ca.jacobian``) for
  Gauss–Newton / Levenberg–Marquardt;
- the cost ``f(x) = 1/2 ||r(x)||^2`` and, for a swarm, ``costs(X)`` evaluating every column of
  ``X`` (nx, P) in ONE call of ``Function.map`` (the data are broadcast, not copied per particle);
- the same expression handed to IPOPT through ``casadi.nlpsol``.

Examples
--------
A straight-line fit ``y = x0 + x1 t`` through three points on ``y = 1 + 2 t``: the residual is
zero at the true parameters, and the Jacobian is ``[1, t]`` per row.

>>> import casadi as ca, numpy as np
>>> x, d = ca.SX.sym("x", 2), ca.SX.sym("d", 6)
>>> t, y = d[:3], d[3:]
>>> problem = LeastSquaresProblem(x, d, x[0] + x[1] * t - y, [0, 1, 2, 1, 3, 5], ["x0", "x1"])
>>> problem.nx, problem.nr
(2, 3)
>>> r, J = problem.residual_jacobian(np.array([1.0, 2.0]))
>>> r.tolist(), J.tolist()
([0.0, 0.0, 0.0], [[1.0, 0.0], [1.0, 1.0], [1.0, 2.0]])
>>> problem.costs(np.array([[1.0, 0.0], [2.0, 2.0]])).tolist()  # columns (1, 2) and (0, 2)
[0.0, 1.5]
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class LeastSquaresProblem:
    """``min_x 1/2 ||r(x, data)||^2``; see the module docstring.

    The CasADi functions (residual, residual and Jacobian, cost) are built once, at
    construction; :attr:`build_seconds` accumulates the time spent building them (and what the
    builder of the residual adds).

    Parameters
    ----------
    x : casadi.SX
        The unknowns, a column of ``nx`` symbols (in the units of the residual's parameters).
    data_symbol : casadi.SX
        The data, a column of symbols (joint angles, measurements) the residual depends on.
    r : casadi.SX
        The residual vector, an expression of ``x`` and ``data_symbol`` (already weighted).
    data : numpy.ndarray
        The numeric value of ``data_symbol`` (flattened; one entry per symbol). Assign a new
        array of the same size to re-use the problem on other data.
    names : list of str
        One name per entry of ``x``.
    equations : int or None, optional
        Number of independent equations (rank-deficient row blocks counted once, e.g. 3 per
        rotation instead of 9); default ``None``: the number of residuals.
    build_seconds : float, optional
        Time [s] already spent building the problem (default 0).

    Raises
    ------
    ValueError
        When ``data`` does not have one entry per data symbol, or ``names`` one per unknown.
    """

    x: ca.SX
    data_symbol: ca.SX
    r: ca.SX
    data: np.ndarray
    names: list[str]
    equations: int | None = None  # independent equations (rank-deficient row blocks counted once)
    build_seconds: float = 0.0
    _f_r: ca.Function = field(init=False, repr=False)
    _f_rj: ca.Function = field(init=False, repr=False)
    _f_cost: ca.Function = field(init=False, repr=False)
    _maps: dict = field(init=False, repr=False, default_factory=dict)
    evaluations: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        t0 = time.perf_counter()
        self.data = np.asarray(self.data, dtype=float).ravel()
        if self.data.size != self.data_symbol.numel():
            raise ValueError(
                f"data has {self.data.size} entries, "
                f"the residual expects {self.data_symbol.numel()}"
            )
        if self.equations is None:
            self.equations = self.nr
        if len(self.names) != self.nx:
            raise ValueError(f"{len(self.names)} names for {self.nx} unknowns")
        self._f_r = ca.Function("r", [self.x, self.data_symbol], [self.r])
        self._f_rj = ca.Function(
            "rj", [self.x, self.data_symbol], [self.r, ca.jacobian(self.r, self.x)]
        )
        self._f_cost = ca.Function("cost", [self.x, self.data_symbol], [0.5 * ca.sumsqr(self.r)])
        self.build_seconds += time.perf_counter() - t0

    @property
    def nx(self) -> int:
        """Number of unknowns."""
        return int(self.x.numel())

    @property
    def nr(self) -> int:
        """Number of residuals."""
        return int(self.r.numel())

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Residual vector ``r(x)`` at the current :attr:`data`.

        Parameters
        ----------
        x : numpy.ndarray
            Unknowns, shape (nx,).

        Returns
        -------
        numpy.ndarray
            ``r(x)``, shape (nr,).
        """
        self.evaluations += 1
        return np.asarray(self._f_r(x, self.data)).ravel()

    def residual_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residual and its exact (algorithmic) Jacobian.

        Parameters
        ----------
        x : numpy.ndarray
            Unknowns, shape (nx,).

        Returns
        -------
        r : numpy.ndarray
            ``r(x)``, shape (nr,).
        J : numpy.ndarray
            ``dr/dx(x)``, shape (nr, nx).
        """
        self.evaluations += 1
        r, J = self._f_rj(x, self.data)
        return np.asarray(r).ravel(), np.asarray(J)

    def cost(self, x: np.ndarray) -> float:
        """The cost ``1/2 ||r(x)||^2``.

        Parameters
        ----------
        x : numpy.ndarray
            Unknowns, shape (nx,).

        Returns
        -------
        float
            The cost (in squared residual units).
        """
        self.evaluations += 1
        return float(self._f_cost(x, self.data))

    def costs(self, X: np.ndarray) -> np.ndarray:
        """Cost of every column of ``X`` in one vectorised ``Function.map`` call.

        The mapped function is built once per swarm size ``P`` and cached; every column counts
        as one evaluation.

        Parameters
        ----------
        X : numpy.ndarray
            Candidate points as columns, shape (nx, P).

        Returns
        -------
        numpy.ndarray
            ``1/2 ||r(X[:, j])||^2`` per column, shape (P,).
        """
        X = np.asarray(X, dtype=float)
        P = X.shape[1]
        fmap = self._maps.get(P)
        if fmap is None:
            fmap = self._f_cost.map(P)
            self._maps[P] = fmap
        self.evaluations += P
        return np.asarray(fmap(X, self.data)).ravel()

    def nlp(self) -> dict:
        """The problem as an ``nlpsol`` dictionary.

        Returns
        -------
        dict
            ``{"x": x, "p": data_symbol, "f": 1/2 ||r||^2}`` (symbolic), for
            ``casadi.nlpsol``.
        """
        return {"x": self.x, "p": self.data_symbol, "f": 0.5 * ca.sumsqr(self.r)}


@dataclass
class SolverResult:
    """What every solver returns; the ``history_*`` lists keep one entry per iteration.

    Parameters
    ----------
    method : str
        The solver: ``"lm"``, ``"ipopt"``, ``"pso"`` or ``"ldpso-bt"``.
    x : numpy.ndarray
        The solution, shape (nx,).
    cost : float
        ``1/2 ||r(x)||^2`` at the solution.
    iterations : int
        Iterations done.
    evaluations : int
        Residual or cost evaluations spent (a swarm counts one per particle).
    seconds : float
        Wall time of the solve [s] (the model build apart).
    converged : bool
        Whether the solver's convergence test passed (for a swarm: it stalled).
    message : str
        Why the solver stopped, in words.
    history_cost : list of float, optional
        Cost (best cost for a swarm) per iteration.
    history_x : list of numpy.ndarray, optional
        Point (best point for a swarm) per iteration.
    history_evaluations : list of int, optional
        Cumulative evaluations per iteration.
    history_seconds : list of float, optional
        Cumulative wall time [s] per iteration (swarms only).
    """

    method: str
    x: np.ndarray
    cost: float
    iterations: int
    evaluations: int
    seconds: float
    converged: bool
    message: str
    history_cost: list[float] = field(default_factory=list)
    history_x: list[np.ndarray] = field(default_factory=list)
    history_evaluations: list[int] = field(default_factory=list)
    history_seconds: list[float] = field(default_factory=list)
