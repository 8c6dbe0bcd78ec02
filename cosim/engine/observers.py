"""Observers: watch a run without being part of the algorithm (recording, progress, summary).

The master calls, on every observer:

- ``started(system, execution)`` once, before initialisation (components exist, not yet
  instantiated);
- ``sampled(k, t)`` at every output point (``k`` the macro-step counter, ``t`` its time in s),
  including ``k = 0`` and the last step, when all values are consistent;
- ``progressed(k, t)`` about every 1/200 of the run;
- ``finished(k, t, error)`` once, also after a failure (``error`` is then the exception).

Examples
--------
An observer that notes what it is told, on a 1 s run with 0.1 s steps recorded every 0.5 s
(a mock component stands in for an FMU):

>>> from cosim.engine.master import run
>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.engine.observers import Observer
>>> class Log(Observer):
...     def __init__(self):
...         self.seen = []
...     def sampled(self, k, t):
...         self.seen.append((k, round(t, 6)))
...     def finished(self, k, t, error):
...         self.seen.append(("finished", k, t, error))
>>> parts = {"clock": MockComponent("Clock", outputs={"t": 0.0})}
>>> system = mock_system(parts, [], stop=1.0, step=0.1, interval=0.5)
>>> log = Log()
>>> result = run(system, parts, [log])
>>> log.seen
[(0, 0.0), (5, 0.5), (10, 1.0), ('finished', 10, 1.0, None)]
>>> result.summary["macro_steps"], result.summary["fmu_steps"]
(10, {'clock': 10})
"""

from __future__ import annotations

import ctypes
import sys
import time
from typing import IO, Any

import numpy as np

from cosim.fmi.components import KINDS, NUMERIC_KINDS


class Observer:
    """Base of the observers: every call does nothing; subclasses override what they need.

    The master calls ``sampled`` only on observers that override it.
    """

    def started(self, system: Any, execution: Any) -> None:
        """Once, before initialisation (components exist, not yet instantiated).

        Parameters
        ----------
        system : System
            The validated system being run.
        execution : Execution
            Its live instances and value buffers (:class:`cosim.engine.execution.Execution`).
        """
        pass

    def sampled(self, k: int, t: float) -> None:
        """At every output point, when all values are consistent.

        Parameters
        ----------
        k : int
            The macro-step counter (0 at the start, N at the stop).
        t : float
            Its time [s] (``start + k*h``; the stop time exactly at k = N).
        """
        pass

    def progressed(self, k: int, t: float) -> None:
        """About every 1/200 of the run, and at the end.

        Parameters
        ----------
        k : int
            Macro steps completed.
        t : float
            The time reached [s].
        """
        pass

    def finished(self, k: int, t: float, error: Exception | None) -> None:
        """Once, at the end of the run, also after a failure.

        Parameters
        ----------
        k : int
            Macro steps completed.
        t : float
            The time reached [s] (the stop time, the time of a failure or of a requested
            termination).
        error : Exception or None
            Why the run failed; None when it did not.
        """
        pass


class Recorder(Observer):
    """Records the system's selected variables (every FMI type) at the output points.

    After the run: ``times`` (s), ``data`` (samples x variables, float64: Integer, Enumeration
    and Boolean exactly, String columns NaN with their text in ``text``), ``names``
    (``inst.var``), ``units`` ("" when the FMU states none) and ``types``. Rows stop at the last
    sample before a failure. Every recorded value comes from a buffer slot: connected outputs as
    published (what their consumers see), a decimated instance's variables as held over its
    step, other variables read from the FMU at the output point. Rows are stored per kind
    (``rowbuf``: float64 / int32 / int32; ``strings``: text). ``sampled`` fills one row; the
    master's compiled loop fills the rows after the first itself (from ``slots``) and then
    calls ``set_rows``.

    Parameters
    ----------
    store : callable, optional
        ``store(n_samples, counts) -> (times, {kind: rows})`` supplies the row arrays (zeros;
        :class:`cosim.engine.progress.SharedRows` keeps them where a supervising process can read
        them); None (default) allocates them privately.
    """

    def __init__(self, store: Any = None) -> None:
        self.names: list[str] = []
        self.units: list[str] = []
        self.types: list[str] = []
        self.rows = 0
        self.store = store

    def started(self, system: Any, execution: Any) -> None:
        rec = system.recorded
        self.names = [f"{system.names[i]}.{p.name}" for i, p in rec]
        self.units = [p.unit or "" for _, p in rec]
        self.types = [p.type for _, p in rec]
        n_samples, self._cols = row_layout(system)
        self._execution = execution
        from cosim.fmi.buffers import DTYPE, SIZE

        slots: dict[str, list[int]] = {k: [] for k in KINDS}
        for i, p in rec:
            kind, slot = execution.pos[(i, p.name)]
            slots[kind].append(slot)
        counts = {k: len(slots[k]) for k in NUMERIC_KINDS}
        if self.store is not None:
            self._times, self.rowbuf = self.store(n_samples, counts)
        else:
            self._times = np.zeros(n_samples)
            self.rowbuf = {k: np.zeros((n_samples, n), dtype=DTYPE[k]) for k, n in counts.items()}
        self._runs: list[tuple[int, int, int, int]] = []  # (row base, stride, src addr, bytes)
        for kind in NUMERIC_KINDS:
            n = len(slots[kind])
            rb = self.rowbuf[kind]
            src, j, size = slots[kind], 0, SIZE[kind]
            addr = execution.buf[kind].ctypes.data
            while j < n:
                r = j
                while r + 1 < n and src[r + 1] == src[r] + 1:
                    r += 1
                self._runs.append(
                    (rb.ctypes.data + size * j, size * n, addr + size * src[j], size * (r - j + 1))
                )
                j = r + 1
        self.slots = slots  # kind -> buffer slot of each recorded column of that kind
        self._str_slots = slots["String"]
        self.strings: list[list[bytes]] = []
        # variables read at the output point (non-decimated instances)
        self._reads = [
            (i, kind) for kind in KINDS for i, sl in enumerate(execution.samp[kind]) if sl.n
        ]

    def sampled(self, k: int, t: float) -> None:
        if self.rows >= len(self._times):  # never write past the preallocated rows
            raise RuntimeError(f"recorder full at sample {self.rows} (t = {t} s)")
        ex = self._execution
        for i, kind in self._reads:
            ex.get_outputs_of(i, kind, t)
        row = self.rows
        for base, stride, src, nbytes in self._runs:
            ctypes.memmove(base + row * stride, src, nbytes)
        if self._str_slots:
            buf = ex.buf["String"]
            self.strings.append([buf[s] for s in self._str_slots])
        self._times[row] = t
        self.rows += 1

    def set_rows(self, rows: int, times: list[float]) -> None:
        """The rows a compiled loop wrote (it fills ``rowbuf``/``strings`` by itself).

        Parameters
        ----------
        rows : int
            Number of valid rows.
        times : list of float
            Their times [s], one per row.
        """
        self.rows = rows
        self._times[:rows] = times
        del self.strings[rows:]

    def last_time(self) -> float:
        """Time of the last sample (-inf before the first).

        Returns
        -------
        t : float
            The last recorded time [s], ``-inf`` when nothing is recorded yet.
        """
        return float(self._times[self.rows - 1]) if self.rows else float("-inf")

    @property
    def times(self) -> np.ndarray:
        """The sample times [s], shape (rows,) (a copy)."""
        return self._times[: self.rows].copy()

    @property
    def data(self) -> np.ndarray:
        """The samples, shape (rows, variables), float64; NaN in String columns."""
        out = np.full((self.rows, len(self.names)), np.nan)
        for kind in NUMERIC_KINDS:
            cols = self._cols.get(kind, [])
            if cols:
                out[:, cols] = self.rowbuf[kind][: self.rows]
        return out

    @property
    def text(self) -> dict[int, list[str]]:
        """The exact text of the columns ``data`` cannot hold, by column index, one per row:
        String (decoded as UTF-8) and FMI 3.0 Binary (hex) values, and the decimal integers
        of the 64-bit kinds (FMI 3.0 UInt32, Int64, UInt64; float64 holds them only up to
        2^53)."""
        cols = self._cols.get("String", [])
        out = {
            c: [r[j].decode("utf-8", "replace") for r in self.strings[: self.rows]]
            for j, c in enumerate(cols)
        }
        for kind in ("Int64", "UInt64"):
            for j, c in enumerate(self._cols.get(kind, [])):
                out[c] = [str(v) for v in self.rowbuf[kind][: self.rows, j].tolist()]
        return out


def row_layout(system: Any) -> tuple[int, dict[str, list[int]]]:
    """The recorder's rows for ``system``: how many at most, and the columns of each kind.

    Parameters
    ----------
    system : System
        The validated system (its ``recorded`` variables, steps and output interval).

    Returns
    -------
    n_samples : int
        Rows preallocated: one per output point, the start and a last partial step.
    columns : dict of str to list of int
        For each kind of :data:`cosim.fmi.components.KINDS`, the indices of its columns among the
        recorded variables.
    """
    cols: dict[str, list[int]] = {k: [] for k in KINDS}
    for col, (_i, p) in enumerate(system.recorded):
        cols[p.kind].append(col)
    return system.n_steps // system.output_every + 2, cols


def row_times(k: int, system: Any) -> list[float]:
    """The times of the rows recorded after ``k`` completed macro steps [s].

    Row j is at macro step ``j * every``; after the last step (``k = N``) a last row at the
    stop time when N is not a multiple of ``every``. Times are ``start + j*h`` (the stop time
    at ``j = N``), the arithmetic of the stepping loops.

    Parameters
    ----------
    k : int
        Completed macro steps (0 .. N).
    system : System
        The validated system.

    Returns
    -------
    times : list of float
        One time per row.
    """
    every, N, sim = system.output_every, system.n_steps, system.config.simulation
    steps = [j * every for j in range(k // every + 1)]
    if k == N and N % every:
        steps.append(N)
    return [sim.start + j * sim.step if j < N else sim.stop for j in steps]


class ProgressBar(Observer):
    """A one-line progress bar on ``stream`` (stderr), drawn only when it is a terminal and
    only for runs still going after ``delay`` seconds; redrawn at most every ``min_interval``.

    The line reads ``[#####.....]  50.0%  t = 0.5 s``; a newline ends it when the run finishes.

    Parameters
    ----------
    stream : IO[str], optional
        Where to draw; None (default) is ``sys.stderr``.
    min_interval : float, default 0.2
        Shortest time between redraws [s] (wall clock).
    delay : float, default 1.0
        Wall time [s] before the first draw, so short runs print nothing.
    """

    def __init__(
        self, stream: IO[str] | None = None, min_interval: float = 0.2, delay: float = 1.0
    ) -> None:
        self.stream = stream or sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_interval = min_interval
        self.delay = delay
        self._last = 0.0
        self._drawn = False

    def started(self, system: Any, execution: Any) -> None:
        self.t0 = system.config.simulation.start
        self.t1 = system.config.simulation.stop
        self._last = time.perf_counter() + self.delay - self.min_interval

    def progressed(self, k: int, t: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < self.min_interval:
            return
        self._last = now
        self._drawn = True
        frac = (t - self.t0) / (self.t1 - self.t0)
        n = int(30 * frac)
        self.stream.write(f"\r[{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f}%  t = {t:.4g} s")
        self.stream.flush()

    def finished(self, k: int, t: float, error: Exception | None) -> None:
        if self.enabled and self._drawn:
            self.stream.write("\n")
            self.stream.flush()


class Summary(Observer):
    """Wall time, simulated time, macro steps, FMU steps (doStep calls, algebraic-loop
    iterations included) and the real-time factor of a run; who ended it early, if anyone;
    the fmi2Warning statuses of each instance (``warnings_by_instance``: count and the first
    messages, from the execution's ``warnings``)."""

    def __init__(self) -> None:
        self.info: dict[str, Any] = {}

    def started(self, system: Any, execution: Any) -> None:
        self._system = system
        self._wall0 = time.perf_counter()
        self._t0 = system.config.simulation.start

    def finished(self, k: int, t: float, error: Exception | None) -> None:
        wall = time.perf_counter() - self._wall0
        sim = self._system.config.simulation
        extra = getattr(self, "loop_iterations", None) or [0] * len(self._system.instances)
        fmu_steps = {
            r.name: -(-k // r.decimation) + extra[j] for j, r in enumerate(self._system.instances)
        }
        simulated = t - self._t0
        ended = getattr(self, "terminated", None)
        warned = getattr(self, "warnings", None) or {}
        self.info = {
            "status": "ok" if error is None else "failed",
            "error": None if error is None else str(error),
            "terminated_by": ended,
            "algorithm": sim.algorithm,
            "start_time": sim.start,
            "stop_time": sim.stop,
            "step_size": sim.step,
            "final_time": t,
            "macro_steps": k,
            "fmu_steps": fmu_steps,
            "loop_iterations": sum(extra),
            "wall_time_s": wall,
            "real_time_factor": simulated / wall if wall > 0 else None,
            "warnings_by_instance": {name: dict(w) for name, w in warned.items()},
        }
