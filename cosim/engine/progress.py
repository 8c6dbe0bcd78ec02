"""What a run shares with the process supervising it: where it is, and the rows it recorded.

A run started by ``robocosim run`` steps in a child process (:mod:`cosim.supervisor`); the
parent must be able to say, after the child died in an FMU, which instance was in which FMI
call at what time, and to write the rows recorded until then. Both live in memory shared by
the two processes (anonymous ``MAP_SHARED`` mappings made before the fork), so they outlive the
child however it dies and cost no system call:

- :class:`Progress`, a few int64 cells: the *site* of the FMI call in progress (instance,
  call, and whether it belongs to the end of the macro step; :data:`IDLE` between calls outside
  the stepping), the macro step ``k`` in progress, the *phase* of the run (:data:`PHASES`) and
  the exit code the child chose. The master's compiled loop and the C kernel write the site
  before every FMI call and ``k`` once per macro step (two stores, no branch in the FMU's way).
- :class:`SharedRows`, the recorder's row arrays (time, and one 2-D array per numeric kind),
  which the recorder fills in place (:class:`cosim.engine.observers.Recorder` with ``store``).

Sites are small integers, ``(instance * 64 + call) * 2 + at_end``, ``call`` an index into
:data:`CALLS`; ``at_end`` marks the calls that belong to the end of macro step k (outputs read
after the step, recordings), whose time is ``t_{k+1}``.

Examples
--------
>>> from cosim.engine.progress import Progress, site, describe_site
>>> p = Progress()
>>> p.at(1, "fmi2DoStep"); p.step(500)
>>> p.site == site(1, "fmi2DoStep"), p.k
(True, 500)
>>> describe_site(p.site)
(1, 'fmi2DoStep', False)
>>> describe_site(site(0, "fmi2GetReal (recording)", at_end=True))
(0, 'fmi2GetReal', True)
"""

from __future__ import annotations

import ctypes
import mmap

import numpy as np

#: the FMI calls a site can name (index = call code)
CALLS = (
    "fmi2Instantiate",
    "fmi2SetupExperiment",
    "setting a parameter",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2DoStep",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2Terminate",
    "fmi2FreeInstance",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2GetBooleanStatus",
    "fmi2GetRealStatus",
    "fmi2GetRealOutputDerivatives",
    "fmi2SetRealInputDerivatives",
    "fmi2GetInt64",  # the 64-bit kinds of FMI 3.0 values (cosim.fmi.fmi3)
    "fmi2GetUInt64",
    "fmi2SetInt64",
    "fmi2SetUInt64",
)
IDLE = -1
#: the phases of a run, in order (index = phase code)
PHASES = ("loading", "initialising", "stepping", "finishing", "writing", "done")
SITE, K, PHASE, CODE = 0, 1, 2, 3
_CELLS = 8


def site(instance: int, call: str, at_end: bool = False) -> int:
    """The site code of an FMI call.

    Parameters
    ----------
    instance : int
        The instance's index.
    call : str
        One of :data:`CALLS`; anything after its first word (``"fmi2GetReal of y
        (recording)"``) is ignored (``"setting ..."`` is ``"setting a parameter"``).
    at_end : bool, default False
        The call belongs to the end of the macro step (its time is ``t_{k+1}``).

    Returns
    -------
    code : int
        ``(instance * 64 + call index) * 2 + at_end``.
    """
    name = call.split(" ")[0]
    if name == "setting":
        name = "setting a parameter"
    return (instance * 64 + CALLS.index(name)) * 2 + int(at_end)


def describe_site(code: int) -> tuple[int, str, bool]:
    """``(instance, call, at_end)`` of a site code (:func:`site`).

    Parameters
    ----------
    code : int
        A site code (not :data:`IDLE`).

    Returns
    -------
    where : tuple of (int, str, bool)
        The instance's index, the call's name and whether it belongs to the end of the step.
    """
    return code // 128, CALLS[(code // 2) % 64], bool(code % 2)


def _shared(nbytes: int) -> mmap.mmap:
    return mmap.mmap(-1, max(nbytes, 1), flags=mmap.MAP_SHARED)


class Progress:
    """The shared progress cells (module docstring); a fresh record is idle, phase "loading".

    Parameters
    ----------
    shared : bool, default True
        Map the cells as shared memory (seen by a forked child's parent); False keeps them
        private (an in-process run).
    """

    def __init__(self, shared: bool = True) -> None:
        self._mm = _shared(_CELLS * 8) if shared else bytearray(_CELLS * 8)
        self.cells = (ctypes.c_int64 * _CELLS).from_buffer(self._mm)
        self.cells[SITE] = IDLE
        self.cells[CODE] = -1

    @property
    def address(self) -> int:
        """The cells' address (for the C kernel: site at index 0, k at index 1)."""
        return ctypes.addressof(self.cells)

    def at(self, instance: int, call: str, at_end: bool = False) -> None:
        """Note that instance ``instance`` is about to make ``call`` (:func:`site`).

        Parameters
        ----------
        instance : int
            The instance's index.
        call : str
            The FMI call.
        at_end : bool, default False
            The call belongs to the end of the macro step.
        """
        self.cells[SITE] = site(instance, call, at_end)

    def idle(self) -> None:
        """No FMI call is in progress (the run is in its own code)."""
        self.cells[SITE] = IDLE

    def step(self, k: int) -> None:
        """Macro step ``k`` is in progress (steps before it are complete).

        Parameters
        ----------
        k : int
            The macro step (0-based; N after the last).
        """
        self.cells[K] = k

    def enter(self, phase: str) -> None:
        """The run enters ``phase`` (one of :data:`PHASES`); no FMI call is in progress.

        Parameters
        ----------
        phase : str
            The phase's name.
        """
        self.cells[SITE] = IDLE
        self.cells[PHASE] = PHASES.index(phase)

    def finish(self, code: int) -> None:
        """Everything is written; the process exits with ``code``.

        Parameters
        ----------
        code : int
            The exit code.
        """
        self.enter("done")
        self.cells[CODE] = code

    @property
    def site(self) -> int:
        """The site of the FMI call in progress, or :data:`IDLE`."""
        return int(self.cells[SITE])

    @property
    def k(self) -> int:
        """The macro step in progress."""
        return int(self.cells[K])

    @property
    def phase(self) -> str:
        """The run's phase (:data:`PHASES`)."""
        return PHASES[int(self.cells[PHASE])]

    @property
    def code(self) -> int | None:
        """The exit code the run chose, None before :meth:`finish`."""
        c = int(self.cells[CODE])
        return None if c < 0 else c

    def snapshot(self) -> tuple[int, int, int]:
        """The cells that move while the run makes progress.

        Returns
        -------
        cells : tuple of (int, int, int)
            ``(site, k, phase code)`` now: unchanged over a while means a call that hangs.
        """
        c = self.cells
        return int(c[SITE]), int(c[K]), int(c[PHASE])


class SharedRows:
    """The recorder's arrays in shared memory: a ``store`` for
    :class:`cosim.engine.observers.Recorder`.

    Parameters
    ----------
    n_samples : int
        Rows to hold.
    counts : dict of str to int
        Columns of each numeric kind (:data:`cosim.fmi.components.NUMERIC_KINDS`).
    """

    DTYPES = {
        "Real": np.float64,
        "Integer": np.int32,
        "Boolean": np.int32,
        "Int64": np.int64,
        "UInt64": np.uint64,
    }

    def __init__(self, n_samples: int, counts: dict[str, int]) -> None:
        self.n_samples = n_samples
        self.counts = {k: counts.get(k, 0) for k in self.DTYPES}
        sizes = [8 * n_samples] + [
            np.dtype(dt).itemsize * n_samples * self.counts[k] for k, dt in self.DTYPES.items()
        ]
        self._mm = _shared(sum(-(-s // 8) * 8 for s in sizes))
        self.times = np.ndarray((n_samples,), np.float64, self._mm, 0)
        self.rows: dict[str, np.ndarray] = {}
        offset = -(-sizes[0] // 8) * 8
        for (kind, dt), size in zip(self.DTYPES.items(), sizes[1:], strict=True):
            self.rows[kind] = np.ndarray((n_samples, self.counts[kind]), dt, self._mm, offset)
            offset += -(-size // 8) * 8

    def __call__(self, n_samples: int, counts: dict[str, int]) -> tuple[np.ndarray, dict]:
        """The arrays for a recorder of ``n_samples`` rows and ``counts`` columns per kind.

        Parameters
        ----------
        n_samples : int
            Rows the recorder needs.
        counts : dict of str to int
            Columns per numeric kind.

        Returns
        -------
        arrays : tuple of (numpy.ndarray, dict of str to numpy.ndarray)
            The time array and the row arrays by kind (zeros).

        Raises
        ------
        ValueError
            When the shape differs from the one this store was made for.
        """
        if n_samples != self.n_samples or any(
            counts.get(k, 0) != self.counts[k] for k in self.DTYPES
        ):
            raise ValueError(
                f"shared rows made for {self.n_samples} x {self.counts}, asked for "
                f"{n_samples} x {counts}"
            )
        return self.times, self.rows

    def table(self, kinds: dict[str, list[int]], n_columns: int, rows: int) -> np.ndarray:
        """The first ``rows`` rows as one float64 table (as ``Recorder.data``).

        Parameters
        ----------
        kinds : dict of str to list of int
            The column indices of each kind (String columns stay NaN).
        n_columns : int
            Columns in all.
        rows : int
            Rows to take.

        Returns
        -------
        data : numpy.ndarray
            Shape (rows, n_columns).
        """
        out = np.full((rows, n_columns), np.nan)
        for kind, cols in kinds.items():
            if cols and kind in self.rows:
                out[:, cols] = self.rows[kind][:rows]
        return out
