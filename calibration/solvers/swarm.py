"""Particle swarm optimisers: global-best PSO with inertia weight, and LDPSO-BT.

Both search a box ``[lb, ub]`` (internally the unit cube) and evaluate a whole swarm with ONE
vectorised CasADi call (:meth:`LeastSquaresProblem.costs`, ``Function.map``). Every run is
seeded (``numpy.random.default_rng(seed)``) and reproducible; histories keep the best cost, the
best point and the cumulative number of cost evaluations after every iteration.

PSO (Kennedy & Eberhart 1995, inertia weight of Shi & Eberhart 1998/1999)::

    v <- w(t) v + c1 r1 (pbest - x) + c2 r2 (gbest - x),  |v| <= v_max,  x <- clip(x + v)
    w(t) decreases linearly from w_start to w_end over the iterations.

LDPSO-BT, the project's documented interpretation of the LDPSO-BT paper ("linearly decreasing"
sub-swarms and particles, two stages; the exact update is not recoverable from the paper):

- Stage 1 (iterations t < stage1_fraction * T): S(t) sub-swarms of N(t) particles, S and N both
  decreasing linearly from (swarms_start, particles_start) to (swarms_end, particles_end). Each
  sub-swarm follows its own best (lbest). When N(t) drops, each sub-swarm loses its worst
  particles (by personal best); when S(t) drops, the sub-swarm with the worst best is dissolved.
  Inertia weight linearly decreasing as in PSO.
- Stage 2 (the rest): the modified velocity update also pulls toward the best of all swarms,
  ``v <- w v + c1 r1 (pbest - x) + c2 r2 (lbest - x) + c3 r3 (gbest - x)``, with the velocity
  clamp shrinking linearly from v_max to v_max_end, which refines around the best found.

A swarm has no optimality test: ``converged`` means the best cost fell by less than
``STALL_RTOL`` times itself plus ``STALL_ATOL`` times the first iteration's best cost over the last
``STALL_FRACTION`` of the iterations (it has stalled; the absolute part serves zero-residual
problems); the message says which. (Whether the result sits on the search box is checked by
the caller.)
With ``progress=True`` a tqdm bar on stderr shows the iterations and the best cost.

Examples
--------
A 1-D quadratic, ``r = x - 0.3`` on the box ``[-1, 1]``, with a fixed seed. The evaluations are
the initial swarm plus one per particle and iteration, and LDPSO-BT spends exactly what
:func:`ldpso_bt_evaluations` predicts:

>>> import casadi as ca, numpy as np
>>> from calibration.problem import LeastSquaresProblem
>>> x = ca.SX.sym("x")
>>> problem = LeastSquaresProblem(x, ca.SX.sym("d", 0), x - 0.3, np.zeros(0), ["x"])
>>> sol = solve_pso(problem, [-1.0], [1.0], PsoOptions(particles=10, iterations=60), seed=0)
>>> round(float(sol.x[0]), 4), sol.evaluations
(0.3, 610)
>>> o = LdpsoBtOptions(swarms_start=2, particles_start=5, particles_end=2, iterations=60)
>>> sol = solve_ldpso_bt(problem, [-1.0], [1.0], o, seed=0)
>>> round(float(sol.x[0]), 4), sol.evaluations == ldpso_bt_evaluations(o)
(0.3, True)
"""

from __future__ import annotations

import time
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from calibration.problem import LeastSquaresProblem, SolverResult


@dataclass(frozen=True)
class PsoOptions:
    """Knobs of global-best PSO; ``v_max`` is a fraction of the box width.

    Defaults: acceleration constants 1.49445 (Clerc's constriction values, as in Eberhart & Shi
    2000); on the LDPSO-BT problem they beat c1 = c2 = 2 by two orders of magnitude.

    Parameters
    ----------
    particles : int, optional
        Swarm size (default 60).
    iterations : int, optional
        Iterations (default 500).
    w_start, w_end : float, optional
        Inertia weight at the first and the last iteration, linear in between (default 0.9,
        0.4).
    c1, c2 : float, optional
        Cognitive (personal best) and social (global best) acceleration constants
        (default 1.49445 each).
    v_max : float, optional
        Velocity clamp per coordinate, as a fraction of the box width (default 0.1).
    """

    particles: int = 60
    iterations: int = 500
    w_start: float = 0.9
    w_end: float = 0.4
    c1: float = 1.49445
    c2: float = 1.49445
    v_max: float = 0.1


@dataclass(frozen=True)
class LdpsoBtOptions:
    """Knobs of LDPSO-BT (see the module docstring); ``v_max*`` are fractions of the box width.

    Parameters
    ----------
    swarms_start, swarms_end : int, optional
        Sub-swarms at the start and at the end of stage 1 (default 4, 1).
    particles_start, particles_end : int, optional
        Particles per sub-swarm at the start and at the end of stage 1 (default 25, 10).
    iterations : int, optional
        Iterations of both stages together (default 500).
    stage1_fraction : float, optional
        Fraction of the iterations in stage 1 (default 0.6).
    w_start, w_end : float, optional
        Inertia weight at the first and the last iteration, linear in between (default 0.9,
        0.4).
    c1, c2 : float, optional
        Acceleration toward the personal best and the sub-swarm's best (default 1.49445 each).
    c3 : float, optional
        Acceleration toward the best of all swarms, stage 2 only (default 1.0).
    v_max : float, optional
        Velocity clamp in stage 1, fraction of the box width (default 0.1).
    v_max_end : float, optional
        Velocity clamp at the last iteration; it shrinks linearly from ``v_max`` over stage 2
        (default 0.01).
    """

    swarms_start: int = 4
    swarms_end: int = 1
    particles_start: int = 25
    particles_end: int = 10
    iterations: int = 500
    stage1_fraction: float = 0.6
    w_start: float = 0.9
    w_end: float = 0.4
    c1: float = 1.49445
    c2: float = 1.49445
    c3: float = 1.0
    v_max: float = 0.1
    v_max_end: float = 0.01


def _check_box(lb: np.ndarray, ub: np.ndarray, nx: int) -> tuple[np.ndarray, np.ndarray]:
    lb = np.asarray(lb, dtype=float).ravel()
    ub = np.asarray(ub, dtype=float).ravel()
    if lb.size != nx or ub.size != nx:
        raise ValueError(f"search box needs {nx} bounds, got lb {lb.size}, ub {ub.size}")
    if np.any(ub <= lb):
        bad = np.flatnonzero(ub <= lb)
        raise ValueError(f"search box empty for unknown(s) {bad.tolist()} (ub <= lb)")
    return lb, ub


STALL_RTOL = 1e-6
STALL_ATOL = 1e-12
STALL_FRACTION = 0.1


def stalled(history: list[float], rtol: float = STALL_RTOL, atol: float = STALL_ATOL,
            fraction: float = STALL_FRACTION) -> tuple[bool, str]:
    """Whether the best-cost ``history`` fell less than ``rtol * cost + atol * history[0]``
    over its last ``fraction``.

    Parameters
    ----------
    history : list of float
        Best cost per iteration (non-increasing).
    rtol : float, optional
        Relative part of the threshold (default :data:`STALL_RTOL`).
    atol : float, optional
        Absolute part, relative to the first iteration's best cost (default
        :data:`STALL_ATOL`; it serves zero-residual problems).
    fraction : float, optional
        Window, as a fraction of the iterations (default :data:`STALL_FRACTION`; at least 2
        entries).

    Returns
    -------
    stalled : bool
        True when the best cost changed less than the threshold over the window (False with
        fewer than two entries).
    message : str
        The relative change over the window, in words.

    Examples
    --------
    >>> stalled([4.0, 2.0, 1.0, 1.0, 1.0])[0], stalled([4.0, 2.0, 1.0])[0]
    (True, False)
    """
    if len(history) < 2:
        return False, "too few iterations to judge"
    w = max(2, int(round(fraction * len(history))))
    old, new = history[-w], history[-1]
    change = (old - new) / max(abs(old), 1e-300)
    if old - new <= rtol * abs(old) + atol * abs(history[0]):
        return True, (
            f"stalled: best cost changed {change:.2g} (relative) over the last {w} iterations"
        )
    return False, (
        f"still improving: best cost fell {change:.2g} (relative) over the last {w} iterations; "
        "more iterations may help"
    )


def _bar(progress: bool, total: int, label: str):
    if not progress:
        return nullcontext(None)
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="it", leave=False, dynamic_ncols=True)


def _linear(start: float, end: float, t: int, T: int) -> float:
    return start + (end - start) * (t / max(T - 1, 1))


def solve_pso(
    problem: LeastSquaresProblem,
    lb: np.ndarray,
    ub: np.ndarray,
    options: PsoOptions | None = None,
    seed: int = 0,
    progress: bool = False,
) -> SolverResult:
    """Global-best PSO with linearly decreasing inertia weight over the box ``[lb, ub]``.

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The problem; the swarm is evaluated by :meth:`~LeastSquaresProblem.costs`.
    lb, ub : numpy.ndarray
        Lower and upper bounds of the search box, shape (nx,), in the units of the unknowns.
    options : PsoOptions or None, optional
        The knobs (default ``None``: :class:`PsoOptions` defaults).
    seed : int, optional
        Seed of ``numpy.random.default_rng`` (default 0): runs are reproducible.
    progress : bool, optional
        Show a tqdm bar on stderr (default False).

    Returns
    -------
    calibration.problem.SolverResult
        ``method = "pso"``; the best point found, ``converged`` from :func:`stalled`;
        histories of the best cost and point, cumulative evaluations and seconds.

    Raises
    ------
    ValueError
        When ``lb``/``ub`` do not have ``nx`` entries or the box is empty (``ub <= lb``).
    """
    o = options or PsoOptions()
    lb, ub = _check_box(lb, ub, problem.nx)
    rng = np.random.default_rng(seed)
    width = ub - lb
    t0, ev0 = time.perf_counter(), problem.evaluations
    d, P = problem.nx, o.particles
    u = rng.uniform(size=(P, d))
    v = rng.uniform(-o.v_max, o.v_max, size=(P, d))
    f = problem.costs((lb + u * width).T)
    pbest, pcost = u.copy(), f.copy()
    g = int(np.argmin(pcost))
    hist_c, hist_x, hist_e, hist_t = [], [], [], []
    with _bar(progress, o.iterations, "pso") as bar:
        for t in range(o.iterations):
            w = _linear(o.w_start, o.w_end, t, o.iterations)
            r1, r2 = rng.uniform(size=(2, P, d))
            v = w * v + o.c1 * r1 * (pbest - u) + o.c2 * r2 * (pbest[g] - u)
            v = np.clip(v, -o.v_max, o.v_max)
            u = np.clip(u + v, 0.0, 1.0)
            f = problem.costs((lb + u * width).T)
            better = f < pcost
            pbest[better], pcost[better] = u[better], f[better]
            g = int(np.argmin(pcost))
            hist_c.append(float(pcost[g]))
            hist_x.append(lb + pbest[g] * width)
            hist_e.append(problem.evaluations - ev0)
            hist_t.append(time.perf_counter() - t0)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(cost=f"{pcost[g]:.4g}", refresh=False)
    converged, why = stalled(hist_c)
    return SolverResult(
        method="pso",
        x=lb + pbest[g] * width,
        cost=float(pcost[g]),
        iterations=o.iterations,
        evaluations=problem.evaluations - ev0,
        seconds=time.perf_counter() - t0,
        converged=converged,
        message=f"{o.iterations} iterations of {P} particles; {why}",
        history_cost=hist_c,
        history_x=hist_x,
        history_evaluations=hist_e,
        history_seconds=hist_t,
    )


def ldpso_bt_population(t: int, o: LdpsoBtOptions) -> tuple[int, int]:
    """The LDPSO-BT population schedule: linear in stage 1, constant after.

    Parameters
    ----------
    t : int
        Iteration (0-based).
    o : LdpsoBtOptions
        The knobs.

    Returns
    -------
    swarms : int
        Sub-swarms at iteration ``t``.
    particles : int
        Particles per sub-swarm at iteration ``t``.

    Examples
    --------
    >>> o = LdpsoBtOptions()
    >>> ldpso_bt_population(0, o), ldpso_bt_population(300, o), ldpso_bt_population(499, o)
    ((4, 25), (1, 10), (1, 10))
    """
    T1 = int(round(o.stage1_fraction * o.iterations))
    S_t = int(round(_linear(o.swarms_start, o.swarms_end, min(t, T1), T1 + 1)))
    N_t = int(round(_linear(o.particles_start, o.particles_end, min(t, T1), T1 + 1)))
    return S_t, N_t


def ldpso_bt_evaluations(o: LdpsoBtOptions) -> int:
    """Total cost evaluations of an LDPSO-BT run with options ``o`` (for equal-budget runs).

    Parameters
    ----------
    o : LdpsoBtOptions
        The knobs.

    Returns
    -------
    int
        The initial population plus the population of every iteration.
    """
    total = o.swarms_start * o.particles_start
    S, N = o.swarms_start, o.particles_start
    for t in range(o.iterations):
        S_t, N_t = ldpso_bt_population(t, o)
        S, N = min(S, S_t), min(N, N_t)
        total += S * N
    return total


def solve_ldpso_bt(
    problem: LeastSquaresProblem,
    lb: np.ndarray,
    ub: np.ndarray,
    options: LdpsoBtOptions | None = None,
    seed: int = 0,
    progress: bool = False,
) -> SolverResult:
    """LDPSO-BT (two-stage, linearly decreasing sub-swarms and particles) over ``[lb, ub]``.

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The problem; the whole population is evaluated in one
        :meth:`~LeastSquaresProblem.costs` call per iteration.
    lb, ub : numpy.ndarray
        Lower and upper bounds of the search box, shape (nx,), in the units of the unknowns.
    options : LdpsoBtOptions or None, optional
        The knobs (default ``None``: :class:`LdpsoBtOptions` defaults).
    seed : int, optional
        Seed of ``numpy.random.default_rng`` (default 0): runs are reproducible.
    progress : bool, optional
        Show a tqdm bar on stderr (default False).

    Returns
    -------
    calibration.problem.SolverResult
        ``method = "ldpso-bt"``; the best point found, ``converged`` from :func:`stalled`;
        histories of the best cost and point, cumulative evaluations and seconds.

    Raises
    ------
    ValueError
        When the final population is empty (``swarms_end`` or ``particles_end`` below 1), or
        the box does not have ``nx`` entries or is empty.
    """
    o = options or LdpsoBtOptions()
    if o.swarms_end < 1 or o.particles_end < 1:
        raise ValueError("LDPSO-BT needs at least one swarm of one particle at the end")
    lb, ub = _check_box(lb, ub, problem.nx)
    rng = np.random.default_rng(seed)
    width = ub - lb
    t0, ev0 = time.perf_counter(), problem.evaluations
    d, S, N = problem.nx, o.swarms_start, o.particles_start
    T1 = int(round(o.stage1_fraction * o.iterations))
    # state arrays (S, N, d); swarms and particles are only ever removed
    u = rng.uniform(size=(S, N, d))
    v = rng.uniform(-o.v_max, o.v_max, size=(S, N, d))
    f = problem.costs((lb + u.reshape(-1, d) * width).T).reshape(S, N)
    pbest, pcost = u.copy(), f.copy()
    hist_c, hist_x, hist_e, hist_t = [], [], [], []
    with _bar(progress, o.iterations, "ldpso-bt") as bar:
        for t in range(o.iterations):
            # shrink the population (stage 1 schedule), dropping the worst
            S_t, N_t = ldpso_bt_population(t, o)
            if N_t < pcost.shape[1]:
                keep = np.argsort(pcost, axis=1)[:, :N_t]
                u, v, pbest, pcost = (
                    np.take_along_axis(a, keep[..., None], 1)
                    if a.ndim == 3
                    else np.take_along_axis(a, keep, 1)
                    for a in (u, v, pbest, pcost)
                )
            if S_t < pcost.shape[0]:
                keep = np.sort(np.argsort(pcost.min(axis=1))[:S_t])
                u, v, pbest, pcost = u[keep], v[keep], pbest[keep], pcost[keep]
            S, N = pcost.shape
            lbest_i = np.argmin(pcost, axis=1)
            lbest = pbest[np.arange(S), lbest_i][:, None, :]
            gs = int(np.argmin(pcost.min(axis=1)))
            gbest = pbest[gs, lbest_i[gs]]
            w = _linear(o.w_start, o.w_end, t, o.iterations)
            r1, r2, r3 = rng.uniform(size=(3, S, N, d))
            v = w * v + o.c1 * r1 * (pbest - u) + o.c2 * r2 * (lbest - u)
            if t >= T1:
                v = v + o.c3 * r3 * (gbest - u)
                vmax = _linear(o.v_max, o.v_max_end, t - T1, o.iterations - T1)
            else:
                vmax = o.v_max
            v = np.clip(v, -vmax, vmax)
            u = np.clip(u + v, 0.0, 1.0)
            f = problem.costs((lb + u.reshape(-1, d) * width).T).reshape(S, N)
            better = f < pcost
            pbest[better], pcost[better] = u[better], f[better]
            s, i = np.unravel_index(int(np.argmin(pcost)), pcost.shape)
            hist_c.append(float(pcost[s, i]))
            hist_x.append(lb + pbest[s, i] * width)
            hist_e.append(problem.evaluations - ev0)
            hist_t.append(time.perf_counter() - t0)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(cost=f"{pcost[s, i]:.4g}", swarm=f"{S}x{N}", refresh=False)
    converged, why = stalled(hist_c)
    s, i = np.unravel_index(int(np.argmin(pcost)), pcost.shape)
    return SolverResult(
        method="ldpso-bt",
        x=lb + pbest[s, i] * width,
        cost=float(pcost[s, i]),
        iterations=o.iterations,
        evaluations=problem.evaluations - ev0,
        seconds=time.perf_counter() - t0,
        converged=converged,
        message=f"{o.iterations} iterations, final population {S} x {N}; {why}",
        history_cost=hist_c,
        history_x=hist_x,
        history_evaluations=hist_e,
        history_seconds=hist_t,
    )
