"""Observers: watch a run without being part of the algorithm (recording, progress, summary).

The master calls, on every observer:

- ``started(system, execution)`` once, before initialisation (components exist, not yet
  instantiated);
- ``sampled(k, t)`` at every output point (``k`` the macro-step counter, ``t`` its time in s),
  including ``k = 0`` and the last step, when all values are consistent;
- ``progressed(k, t)`` about every 1/200 of the run;
- ``finished(k, t, error)`` once, also after a failure (``error`` is then the exception).
"""

from __future__ import annotations

import ctypes
import sys
import time
from typing import IO, Any

import numpy as np


class Observer:
    def started(self, system: Any, execution: Any) -> None:
        pass

    def sampled(self, k: int, t: float) -> None:
        pass

    def progressed(self, k: int, t: float) -> None:
        pass

    def finished(self, k: int, t: float, error: Exception | None) -> None:
        pass


class Recorder(Observer):
    """Records the system's selected Real variables at the output points into a numpy array.

    After the run: ``times`` (s), ``data`` (samples x variables), ``names`` (``inst.var``) and
    ``units`` ("" when the FMU states none). Rows stop at the last sample before a failure.
    Outputs that feed connections are recorded as published (what their consumers see, so a
    decimated instance shows its held value); other variables are read from the FMU.
    """

    def __init__(self) -> None:
        self.names: list[str] = []
        self.units: list[str] = []
        self.rows = 0

    def started(self, system: Any, execution: Any) -> None:
        rec = system.recorded
        self.names = [f"{system.names[i]}.{p.name}" for i, p in rec]
        self.units = [p.unit or "" for _, p in rec]
        n_samples = system.n_steps // system.output_every + 2
        # storage order: [published outputs..., read per instance...]; permuted back at the end
        published = [c for c, (i, p) in enumerate(rec) if (i, p.name) in execution.out_pos]
        self._src = np.array(
            [execution.out_pos[(rec[c][0], rec[c][1].name)] for c in published], dtype=np.intp
        )
        order = list(published)
        self._groups = []
        by_inst: dict[int, list[int]] = {}
        for col, (i, p) in enumerate(rec):
            if (i, p.name) not in execution.out_pos:
                by_inst.setdefault(i, []).append(col)
        for i, cols in by_inst.items():
            vrs = (ctypes.c_uint * len(cols))(*[rec[c][1].vr for c in cols])
            vals = np.zeros(len(cols))
            view = (ctypes.c_double * len(cols)).from_buffer(vals)
            lo = len(order)
            order += cols
            self._groups.append(
                (execution.components[i], vrs, len(cols), view, vals, lo, lo + len(cols), i)
            )
        self._perm = np.argsort(np.array(order, dtype=np.intp)) if order else np.zeros(0, int)
        self._buf = np.zeros((n_samples, len(rec)))
        self._times = np.zeros(n_samples)
        self._npub = len(published)
        self._execution = execution
        # published columns: runs of consecutive outbuf entries, each copied by one memmove
        src = self._src.tolist()
        self._runs: list[tuple[int, int, int]] = []  # (column offset, source address, bytes)
        out_addr, j = execution.outbuf.ctypes.data, 0
        while j < len(src):
            r = j
            while r + 1 < len(src) and src[r + 1] == src[r] + 1:
                r += 1
            self._runs.append((8 * j, out_addr + 8 * src[j], 8 * (r - j + 1)))
            j = r + 1
        self._row_bytes = 8 * len(rec)
        self._buf_addr = self._buf.ctypes.data

    def sampled(self, k: int, t: float) -> None:
        if self.rows >= len(self._times):  # never write past the preallocated rows
            raise RuntimeError(f"recorder full at sample {self.rows} (t = {t} s)")
        base = self._buf_addr + self.rows * self._row_bytes
        for offset, src, nbytes in self._runs:
            ctypes.memmove(base + offset, src, nbytes)
        if self._groups:
            row = self._buf[self.rows]
            for comp, vrs, n, view, vals, lo, hi, i in self._groups:
                st = comp.get_real(vrs, n, view)
                if st:
                    self._execution.fail(st, i, "fmi2GetReal (recording)", t)
                row[lo:hi] = vals
        self._times[self.rows] = t
        self.rows += 1

    @property
    def times(self) -> np.ndarray:
        return self._times[: self.rows].copy()

    @property
    def data(self) -> np.ndarray:
        return (
            self._buf[: self.rows][:, self._perm] if len(self.names) else np.zeros((self.rows, 0))
        )


class ProgressBar(Observer):
    """A one-line progress bar on ``stream`` (stderr), drawn only when it is a terminal and
    only for runs still going after ``delay`` seconds; redrawn at most every ``min_interval``."""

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
    """Wall time, simulated time, macro steps, FMU steps and the real-time factor of a run."""

    def __init__(self) -> None:
        self.info: dict[str, Any] = {}

    def started(self, system: Any, execution: Any) -> None:
        self._system = system
        self._wall0 = time.perf_counter()
        self._t0 = system.config.simulation.start

    def finished(self, k: int, t: float, error: Exception | None) -> None:
        wall = time.perf_counter() - self._wall0
        sim = self._system.config.simulation
        fmu_steps = {r.name: -(-k // r.decimation) for r in self._system.instances}
        simulated = t - self._t0
        self.info = {
            "status": "ok" if error is None else "failed",
            "error": None if error is None else str(error),
            "algorithm": sim.algorithm,
            "start_time": sim.start,
            "stop_time": sim.stop,
            "step_size": sim.step,
            "final_time": t,
            "macro_steps": k,
            "fmu_steps": fmu_steps,
            "wall_time_s": wall,
            "real_time_factor": simulated / wall if wall > 0 else None,
        }
