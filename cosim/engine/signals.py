"""Stopping a run cleanly on SIGINT (Ctrl-C) and SIGTERM.

Inside :func:`stop_on_signals` the first SIGINT or SIGTERM only sets :data:`STOP`; the master
checks it between macro steps (:meth:`StopRequest.check`) and ends the run with
:class:`RunInterruptedError` at the next macro-step boundary, so no FMU call is cut short and
the results up to that time are consistent. The caller then writes them with ``"status":
"interrupted"`` and exits with 128 + the signal number (130 for SIGINT, 143 for SIGTERM); the
normal exit runs the ``atexit`` handlers that remove the extracted FMUs and SSPs.

A second signal of either kind ends the process at once with the default action (temporary
folders may then stay behind; the next run removes those of dead processes).

Examples
--------
>>> from cosim.engine.signals import RunInterruptedError, stop_on_signals
>>> import signal
>>> with stop_on_signals() as stop:
...     stop.signum = signal.SIGINT  # what the handler does on the first Ctrl-C
...     try:
...         stop.check(k=42, t=0.042)
...     except RunInterruptedError as e:
...         print(e, "->", stop.exit_code)
interrupted by SIGINT at t = 0.042 s (macro step 42) -> 130
>>> stop.signum = 0  # the request outlives the block: no stop for later runs of this process
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator

from cosim.common.problems import SimulationError

HANDLED = (signal.SIGINT, signal.SIGTERM)


class RunInterruptedError(SimulationError):
    """The run was stopped by a signal at macro step ``k`` (time ``t`` in s).

    Parameters
    ----------
    signum : int
        The signal that asked for the stop (``signal.SIGINT``, ``signal.SIGTERM``).
    k : int
        The macro step that was not started (0-based).
    t : float
        Its communication time [s], the time the results reach.
    """

    def __init__(self, signum: int, k: int, t: float):
        self.signum, self.k, self.t = signum, k, t
        super().__init__(
            f"interrupted by {signal.Signals(signum).name} at t = {t:.12g} s (macro step {k})"
        )


class StopRequest:
    """Set by a signal handler, read by the master between macro steps (0: keep going)."""

    def __init__(self) -> None:
        self.signum = 0

    def check(self, k: int, t: float) -> None:
        """Raise :class:`RunInterruptedError` if a stop was requested (before macro step k).

        Parameters
        ----------
        k : int
            The macro step about to start (0-based).
        t : float
            Its communication time [s].

        Raises
        ------
        RunInterruptedError
            When a signal has been received since :func:`stop_on_signals` was entered.
        """
        if self.signum:
            raise RunInterruptedError(self.signum, k, t)

    @property
    def exit_code(self) -> int:
        """The shell's code for death by this signal: 128 + signal number (0 if none)."""
        return 128 + self.signum if self.signum else 0

    @property
    def name(self) -> str:
        """The signal's name (``"SIGINT"``, ``"SIGTERM"``), "" if none was received."""
        return signal.Signals(self.signum).name if self.signum else ""


STOP = StopRequest()


def _handler(signum: int, frame: object) -> None:
    if STOP.signum:  # the second signal: give up at once
        for s in HANDLED:
            signal.signal(s, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    STOP.signum = signum
    name = signal.Signals(signum).name
    os.write(2, f"\nrobocosim: {name}: stopping after the current macro step\n".encode())


@contextlib.contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Within the block, SIGINT and SIGTERM request a stop instead of ending the process.

    Outside the main thread (where handlers cannot be set) the handlers are left alone and
    :data:`STOP` is only reset. The previous handlers are restored on leaving the block.

    Yields
    ------
    stop : StopRequest
        :data:`STOP`, reset to "no stop requested".
    """
    STOP.signum = 0
    if threading.current_thread() is not threading.main_thread():
        yield STOP  # handlers can only be set in the main thread: leave them alone
        return
    previous = {s: signal.getsignal(s) for s in HANDLED}
    for s in HANDLED:
        signal.signal(s, _handler)
    try:
        yield STOP
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
