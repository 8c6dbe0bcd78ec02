"""``robocosim run`` in two processes: a child that loads and steps the FMUs, and the parent
that owns the output folder and outlives any FMU.

An FMU is foreign code in our address space: a NULL dereference, an ``abort()`` or an
``exit(3)`` ends the process that loaded it, an endless loop holds it (a Python signal handler
cannot run while the main thread is inside a C call), ``chdir`` and ``fesetround`` change it.
So the command line validates the config and marks the folder ``"running"`` in its own process,
then forks; the child runs the master and writes the results as before, and the parent:

- forwards the child's Python output to its own stdout/stderr, and sends what the FMUs write to
  the C ``stdout``/``stderr`` into ``fmu-output.log`` in the output folder (listed in the
  summary's ``"files"``; its last lines are printed when the run fails);
- watches the shared progress record (:class:`cosim.engine.progress.Progress`): when one FMI call
  has lasted ``call_timeout`` seconds of wall time it kills the child and fails the run;
- on SIGINT/SIGTERM, passes the signal on (the child stops at the next macro step and writes its
  results) and kills the child if it has not ended within :data:`GRACE` seconds (an FMU call
  that does not return); a second signal ends both at once, as ``kill -9`` would;
- when the child dies without having written its summary (a signal, an exit status of the FMU's
  choosing, a kill after a timeout), writes the rows it had recorded (they live in shared
  memory, :class:`cosim.engine.progress.SharedRows`) up to the last completed macro step, and a
  ``"failed"`` (or ``"interrupted"``) summary naming the instance, the FMI call, the time and
  how the child ended.

The child is in its own process group (a Ctrl-C at the terminal reaches the parent only, which
passes it on) and is killed by the kernel if the parent dies (``PR_SET_PDEATHSIG``), so
``kill -9`` of the command still leaves the folder ``"running"`` with the command's pid and a
stale lock, as before. The child ends with ``os._exit`` once its files are flushed and closed,
so an FMU's library cannot crash the interpreter's teardown.

The cost is that of the progress record: one store per FMI call and one per macro step
(``bench/bench_kernel.py`` measures it), and one ``fork`` per run.

Examples
--------
A child that ends with exit status 3 before it has written anything (as an FMU calling
``exit(3)`` would): the parent writes the summary, ``"failed"``, saying how the child ended
(a mock system stands in for a config; the messages go to stderr):

>>> import os, tempfile
>>> from pathlib import Path
>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.results.outdir import mark_running, read_summary
>>> from cosim.supervisor import supervise
>>> parts = {"clock": MockComponent("Clock", outputs={"t": 0.0})}
>>> system = mock_system(parts, [], stop=1.0, step=0.1)
>>> with tempfile.TemporaryDirectory() as tmp:
...     mark_running(Path(tmp))
...     code = supervise(system, Path(tmp), lambda progress, rows: os._exit(3))
...     summary = read_summary(Path(tmp))
>>> code, summary["status"], summary["crash"]["exit_status"], summary["crash"]["phase"]
(1, 'failed', 3, 'loading')
"""

from __future__ import annotations

import codecs
import contextlib
import ctypes
import io
import logging
import os
import selectors
import shutil
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cosim.engine.progress
from cosim.engine.observers import Summary, row_layout, row_times
from cosim.engine.progress import IDLE, Progress, SharedRows, describe_site

log = logging.getLogger("cosim")

#: seconds the child may take to stop at a macro step after a forwarded SIGINT / SIGTERM
GRACE = 2.0
#: seconds between two looks at the child
POLL = 0.01
#: name of the FMUs' C stdout/stderr in the output folder
FMU_LOG = "fmu-output.log"
#: lines of it printed when a run fails
LOG_TAIL = 10
_PR_SET_PDEATHSIG = 1
#: phases before the first row is recorded
_BEFORE_ROWS = ("loading", "initialising")


def available() -> bool:
    """Whether runs can be supervised here (a POSIX ``fork``).

    Returns
    -------
    available : bool
        True on Linux and other systems with ``os.fork``.
    """
    return hasattr(os, "fork")


class _Outcome:
    """Why the parent ended the child, if it did: "timeout" or "hung" (after a signal)."""

    def __init__(self) -> None:
        self.reason = ""
        self.signals: list[int] = []


def supervise(
    system: Any,
    out: Path,
    child: Callable[[cosim.engine.progress.Progress, cosim.engine.progress.SharedRows], int],
    *,
    call_timeout: float | None = None,
    close_in_child: tuple[int, ...] = (),
) -> int:
    """Run ``child(progress, rows)`` in a forked process and supervise it (module docstring).

    Parameters
    ----------
    system : System
        The validated system being run (names, time grid and recorded variables, to describe a
        crash and write its rows).
    out : Path
        The output folder (absolute), locked and marked ``"running"`` by the caller.
    child : callable
        Runs the simulation and writes its results; returns the exit code. Called in the child
        with the shared progress record and row store.
    call_timeout : float, optional
        Wall time [s] one FMI call may take; None for no limit.
    close_in_child : tuple of int, default ()
        File descriptors the child closes first (the folder's lock, which stays the parent's).

    Returns
    -------
    code : int
        The exit code: the child's, or 1 after a crash or a timeout, 128 + the signal number
        when a signal stopped the run.
    """
    progress = Progress()
    n_samples, columns = row_layout(system)
    rows = SharedRows(n_samples, {k: len(columns[k]) for k in SharedRows.DTYPES})
    from cosim.fmi.archive import temp_folder

    log_path = temp_folder("log") / FMU_LOG
    log_fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
    out_r, out_w = os.pipe()
    err_r, err_w = os.pipe()
    parent = os.getpid()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        for fd in (*close_in_child, out_r, err_r):
            with contextlib.suppress(OSError):
                os.close(fd)
        _child(parent, log_fd, out_w, err_w, progress, rows, child)
    os.close(out_w)
    os.close(err_w)
    os.close(log_fd)
    started = time.perf_counter()
    outcome = _Outcome()
    try:
        status = _watch(pid, progress, (out_r, err_r), call_timeout, outcome)
        return _conclude(
            system, out, progress, rows, status, outcome, log_path, call_timeout, started
        )
    finally:
        shutil.rmtree(log_path.parent, ignore_errors=True)


def _child(parent: int, log_fd: int, out_w: int, err_w: int, progress: Progress, rows, run) -> None:
    """The child's side: detach, send C output to the log, run, then ``os._exit``."""
    code = 1
    try:
        os.setpgid(0, 0)
        with contextlib.suppress(Exception):
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before we asked to follow it
            os._exit(1)
        import faulthandler

        faulthandler.disable()  # a crash is reported by the parent, not as a Python traceback
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        os.close(log_fd)
        old = {id(sys.stdout), id(sys.stderr), id(sys.__stdout__), id(sys.__stderr__)}
        sys.stdout = io.TextIOWrapper(os.fdopen(out_w, "wb"), "utf-8", "replace", None, True)
        sys.stderr = io.TextIOWrapper(os.fdopen(err_w, "wb"), "utf-8", "replace", None, True)
        for logger in (logging.getLogger(), log):
            for h in logger.handlers:
                if isinstance(h, logging.StreamHandler) and id(h.stream) in old:
                    h.setStream(sys.stderr)
        code = int(run(progress, rows))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    except BaseException:  # a bug: say so, as the command line would
        import traceback

        with contextlib.suppress(Exception):
            traceback.print_exc(file=sys.stderr)
        code = 1
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        progress.finish(code)
        os._exit(code)


def _watch(pid: int, progress: Progress, pipes: tuple[int, int], limit: float | None,
           outcome: _Outcome) -> int:  # fmt: skip
    """Forward the child's output, pass signals on, enforce the call timeout; return the
    child's wait status once it has ended."""
    sel = selectors.DefaultSelector()
    sinks = {pipes[0]: sys.stdout, pipes[1]: sys.stderr}
    decoders = {fd: codecs.getincrementaldecoder("utf-8")("replace") for fd in pipes}
    for fd in pipes:
        sel.register(fd, selectors.EVENT_READ)

    def on_signal(signum: int, frame: object) -> None:
        outcome.signals.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    status = None
    seen, since = progress.snapshot(), time.monotonic()
    passed_on, deadline = 0, None
    try:
        while status is None or sel.get_map():
            ready = sel.select(POLL if status is None else 0.2)
            for key, _ in ready:
                data = os.read(key.fd, 65536)
                if not data:
                    sel.unregister(key.fd)
                    os.close(key.fd)
                    continue
                _write(sinks[key.fd], decoders[key.fd].decode(data))
            if status is not None:
                if not ready:  # ended; a process it left behind may hold the pipes open
                    break
                continue
            done, st = os.waitpid(pid, os.WNOHANG)
            if done:
                status = st
                continue
            now = time.monotonic()
            if len(outcome.signals) > passed_on:
                if passed_on:  # a second signal: end both at once
                    _kill(pid)
                    for s in previous:
                        signal.signal(s, signal.SIG_DFL)
                    os.kill(os.getpid(), outcome.signals[-1])
                os.kill(pid, outcome.signals[0])
                passed_on = len(outcome.signals)
                deadline = now + GRACE
            if deadline is not None and now > deadline and not outcome.reason:
                outcome.reason = "hung"
                _kill(pid)
            snap = progress.snapshot()
            if snap != seen:
                seen, since = snap, now
            elif (
                limit is not None and snap[0] != IDLE and now - since > limit and not outcome.reason
            ):
                outcome.reason = "timeout"
                _kill(pid)
    finally:
        for fd in list(sel.get_map()):
            with contextlib.suppress(OSError):
                os.close(fd)
        sel.close()
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
    return status


def _write(stream: Any, text: str) -> None:
    if text:
        with contextlib.suppress(Exception):
            stream.write(text)
            stream.flush()


def _kill(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGKILL)


def _how_it_ended(status: int) -> str:
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        name = signal.Signals(sig).name if sig in signal.Signals._value2member_map_ else str(sig)
        return f"was killed by {name} ({signal.strsignal(sig)})"
    return f"exited with status {os.WEXITSTATUS(status)}"


def where(system: Any, progress: cosim.engine.progress.Progress) -> tuple[str, str, float, str]:
    """``(instance, call, time, text)`` of the FMI call in progress, from the record.

    Parameters
    ----------
    system : System
        The system that runs (its names and time grid).
    progress : cosim.engine.progress.Progress
        The record.

    Returns
    -------
    where : tuple of (str, str, float, str)
        The instance's name ("" outside a call), the call ("" outside one), the time [s] of
        the call's communication point, and a sentence naming them (or the phase).
    """
    sim = system.config.simulation
    code, k, _ = progress.snapshot()
    N = system.n_steps
    phase = progress.phase
    if code == IDLE:
        t = sim.start + k * sim.step if k < N else sim.stop
        return "", "", t, f"outside any FMI call ({phase})"
    i, call, at_end = describe_site(code)
    kk = k + 1 if at_end else k
    t = sim.start + kk * sim.step if kk < N else sim.stop
    name = system.names[i] if 0 <= i < len(system.names) else f"#{i}"
    fmu = system.instances[i].config.fmu.name if 0 <= i < len(system.instances) else ""
    text = f"instance '{name}'" + (f" ({fmu})" if fmu else "") + f": {call} at t = {t:.12g} s"
    if phase != "stepping":
        text += f" ({phase})"
    return name, call, t, text


def _conclude(system, out, progress, rows, status, outcome, log_path, limit, started) -> int:
    """After the child: pass its code on, or write what a dead child could not."""
    from cosim.results.outdir import read_summary

    summary = read_summary(out)
    final = summary is not None and summary.get("status") in ("ok", "failed", "interrupted")
    sig = outcome.signals[0] if outcome.signals else 0
    if final and not outcome.reason:
        code = progress.code
        if code is None:  # it died after its summary: in the checks, or at its very end
            code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else 1
            if not os.WIFEXITED(status):
                print(f"robocosim: the run's process {_how_it_ended(status)} after writing "
                      f"its results", file=sys.stderr)  # fmt: skip
        _keep_log(out, log_path, summary, code != 0)
        return code
    inst, call, t, text = where(system, progress)
    if outcome.reason == "timeout":
        why = f"{text}: did not return within {limit:g} s (call_timeout); its process was killed"
    elif outcome.reason == "hung" or (sig and not final):
        name = signal.Signals(sig).name
        why = (
            f"interrupted by {name}; {text}: did not return within {GRACE:g} s, its process "
            "was killed"
        )
    else:
        why = f"{text}: the process running the FMUs {_how_it_ended(status)}"
    interrupted = bool(sig) and outcome.reason != "timeout"
    crash = {"instance": inst or None, "call": call or None, "time": t, "phase": progress.phase}
    if os.WIFSIGNALED(status) and not outcome.reason:
        crash["signal"] = signal.Signals(os.WTERMSIG(status)).name
    elif os.WIFEXITED(status):
        crash["exit_status"] = os.WEXITSTATUS(status)
    code = (128 + sig) if interrupted else 1
    try:
        files = _write_recovered(
            system, out, progress, rows, why, crash, started, sig if interrupted else 0
        )
    except OSError as e:
        print(f"robocosim: run failed: {why}", file=sys.stderr)
        print(f"robocosim: cannot write the results in {out}: {e}", file=sys.stderr)
        return 1
    from cosim.results.files import results_written

    s = read_summary(out) or {}
    print(f"robocosim: run {'stopped' if interrupted else 'failed'}: {why}", file=sys.stderr)
    rows = len(row_times(progress.k, system)) if progress.phase not in _BEFORE_ROWS else 0
    print(results_written(rows, s.get("final_time"), files), file=sys.stderr)
    _keep_log(out, log_path, s, True)
    return code


def _write_recovered(system, out, progress, rows, why, crash, started, sig) -> dict[str, Path]:
    """The rows a dead child recorded, and a summary saying what happened."""
    from cosim.common.problems import SimulationError
    from cosim.engine.master import RunResult
    from cosim.results.files import write_results

    sim = system.config.simulation
    k = max(0, min(progress.k, system.n_steps))
    recorded = progress.phase not in _BEFORE_ROWS
    times = row_times(k, system) if recorded else []
    _, columns = row_layout(system)
    rec = system.recorded
    names = [f"{system.names[i]}.{p.name}" for i, p in rec]
    table = rows.table(columns, len(rec), len(times))
    keep = [j for j, (_, p) in enumerate(rec) if p.kind != "String"]  # text is not shared
    t_end = sim.start + k * sim.step if k < system.n_steps else sim.stop
    error = SimulationError(why)
    summary = Summary()
    summary.started(system, None)
    summary._wall0 = started
    summary.finished(k if recorded else 0, t_end if recorded else sim.start, error)
    info = summary.info
    info["crash"] = crash
    if sig:  # stopped by a signal, the child being stuck in a call
        info.update(status="interrupted", signal=signal.Signals(sig).name)
        info["interrupted_at"] = info["final_time"]
    lost = [names[j] for j, (_, p) in enumerate(rec) if p.kind == "String"]
    if lost:
        info["columns_not_recovered"] = lost
    import numpy as np

    result = RunResult(
        [names[j] for j in keep],
        [rec[j][1].unit or "" for j in keep],
        np.array(times, dtype=float),
        table[:, keep],
        info,
        error,
        [str(w) for w in system.warnings],
        [rec[j][1].type for j in keep],
        {},
        None,
    )
    return write_results(result, system.config, out)


def _keep_log(out: Path, log_path: Path, summary: dict | None, failed: bool) -> None:
    """Move the FMUs' output into the folder (atomically) and list it in the summary; print
    its last lines after a failure. Nothing when the FMUs wrote nothing."""
    from cosim.results.outdir import atomic_path, write_json

    try:
        size = log_path.stat().st_size
    except OSError:
        return
    if not size:
        return
    target = out / FMU_LOG
    try:
        with atomic_path(target) as tmp:
            shutil.copyfile(log_path, tmp)
        if summary is not None:
            files = list(summary.get("files", []))
            if FMU_LOG not in files:
                summary["files"] = [*files, FMU_LOG]
                write_json(out / "summary.json", summary)
    except OSError as e:
        print(f"robocosim: cannot keep the FMUs' output in {target}: {e}", file=sys.stderr)
        return
    if failed:
        tail = _tail(log_path, LOG_TAIL)
        if tail:
            print(f"  the FMUs' last output ({target}):", file=sys.stderr)
            for line in tail:
                print(f"    {line}", file=sys.stderr)


def _tail(path: Path, n: int) -> list[str]:
    with path.open("rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - 64 * 1024))
        lines = f.read().decode("utf-8", "replace").splitlines()
    return [s[:200] for s in lines[-n:]]
