"""The live instances of a System: creation, the FMI call sequence, and the value buffers.

Lifecycle (FMI 2.0 co-simulation, in this order)::

    instantiate -> setupExperiment(start, stop) -> set parameters / start values
    -> enterInitializationMode -> initial values propagated through the connections
       (inputs set and outputs read in exchange order, repeated to a fixed point)
    -> exitInitializationMode -> one more propagation -> steps ... -> terminate -> freeInstance

Values move through typed buffers, one per kind (:data:`cosim.fmi.components.KINDS`: Real as
float64, Integer and Enumeration as int32, Boolean as int32 fmi2Boolean, String as Python
bytes). ``buf[kind]`` holds, per instance, its *published* slots (``out``: connected outputs,
and the recorded variables of a decimated instance, so they are held like its outputs), then
its *sampled* slots (``samp``: other recorded variables, read at output points), then one slot
per input-file column. ``inbuf[kind]`` holds every driven input (``inp``), each with its source
slot and an optional type conversion. Value references and ctypes views are resolved once, so
the per-step work is a handful of C calls and copies.

Any status above fmi2Warning raises :class:`cosim.common.problems.SimulationError` naming the
instance, the FMI function, the time and the FMU's last log lines; warnings are logged and counted
per instance (``warnings``, with the first :data:`WARNINGS_KEPT` messages). A Real value read from
an FMU that is NaN or infinite raises too, naming ``instance.variable`` and the time, unless
``[simulation] allow_non_finite`` is set. After every FMI call made from Python the master's
floating-point environment is put back (:meth:`Execution.keep_fenv`; the C kernel does the same).
The exception to the status rule is fmi2Discard from doStep with ``fmi2Terminated`` true: the FMU
asks to end the simulation, which raises :class:`Terminated` (a normal end, not a failure), unless
the FMU has logged a message of status fmi2Error or worse (then it stopped on a failure, and the
run fails).

Examples
--------
A constant source feeding an integrator (mocks, no FMU): after :meth:`Execution.start` the
source's output has been propagated to the integrator's input, before any step.

>>> from cosim.engine.execution import Execution
>>> from cosim.engine.mock import MockComponent, mock_system
>>> parts = {"src": MockComponent("Const", outputs={"y": 2.0}),
...          "int": MockComponent("Integrator", inputs={"u": 0.0}, outputs={"x": 0.0})}
>>> system = mock_system(parts, ["src.y -> int.u"], stop=1.0, step=0.1)
>>> ex = Execution(system, parts)
>>> ex.pos  # (instance, variable) -> (kind, slot) in the buffers
{(0, 'y'): ('Real', 0), (1, 'x'): ('Real', 1)}
>>> ex.start()
>>> parts["int"].v["u"], ex.buf["Real"].tolist()
(2.0, [2.0, 0.0])
>>> ex.stop()
>>> print(*parts["int"].calls, sep=" -> ")
instantiate -> setupExperiment -> enterInitializationMode -> exitInitializationMode ->
terminate -> freeInstance
"""

from __future__ import annotations

import ctypes
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.common.problems import SimulationError
from cosim.config.validate import System
from cosim.fmi.buffers import CTYPE, DTYPE, SIZE
from cosim.fmi.components import (
    INT_RANGE,
    KINDS,
    NUMERIC_KINDS,
    FmiInstance,
    Port,
    call_name,
    status_name,
)
from cosim.fmi.loader import extracted, fmu_component

log = logging.getLogger("cosim")
LOG_LINES = 20
#: warning messages kept per instance in the summary (all are counted)
WARNINGS_KEPT = 5


def _view(buf: np.ndarray, lo: int, hi: int, kind: str):
    """A ctypes array sharing memory with ``buf[lo:hi]``."""
    n = hi - lo
    return (CTYPE[kind] * n).from_buffer(buf, lo * SIZE[kind]) if n else None


def convert(value: Any, to: str) -> Any:
    """A value converted for a connection with ``convert = true`` into an FMI type ``to``:
    to an integer type rounds a float to the nearest integer (halves away from zero; an
    integer stays exact) and wraps it into the type's range as a C cast does (NaN and
    infinities give 0), to Boolean is ``value != 0``, to Real/Float64 is exact for values of
    32 bits, to Float32 rounds to the nearest float32.

    Parameters
    ----------
    value : float or int
        The source output's value.
    to : str
        The target input's FMI type (:data:`cosim.fmi.components.TYPES`, not String/Binary).

    Returns
    -------
    converted : float or int
        A float for Real, else an int (a Boolean as 1 or 0, as fmi2Boolean).

    Examples
    --------
    >>> convert(2.5, "Integer"), convert(-2.5, "Integer"), convert(0.2, "Boolean")
    (3, -3, 1)
    >>> convert(300, "UInt8"), convert(2**63 + 1, "UInt64"), convert(0.1, "Float32")
    (44, 9223372036854775809, 0.10000000149011612)
    """
    if to in ("Real", "Float64"):
        return float(value)
    if to == "Float32":
        return float(np.float32(value))
    if to == "Boolean":
        return 1 if value else 0
    if isinstance(value, int | np.integer):
        n = int(value)
    else:
        x = float(value)
        if not math.isfinite(x):
            return 0
        n = int(math.copysign(math.floor(abs(x) + 0.5), x))
    lo, hi = INT_RANGE.get(to, INT_RANGE["Integer"])
    return (n - lo) % (hi - lo + 1) + lo


def _whole_arrays(ports: list[Port], info: Any) -> list[Port]:
    """``ports`` with every FMI 3.0 array element replaced by all of its variable's elements
    in order (where the first of them stands), so that a variable is read with one call and
    no scatter; each port once."""
    out: list[Port] = []
    seen: set[str] = set()
    for q in ports:
        base = q.name.split("[", 1)[0]
        group = [info.variables[n] for n in info.arrays[base]] if base in info.arrays else [q]
        for e in group:
            if e.name not in seen:
                seen.add(e.name)
                out.append(e)
    return out


@dataclass
class Slots:
    """One instance's variables of one kind in that kind's buffer: ``buf[lo:lo+n]``.

    ``view`` is the ctypes array the FMI call fills or reads (for String a separate
    ``char*`` array: strings are copied into the buffer as Python bytes). For inputs, ``src``
    lists where each value comes from: ``(kind, slot, conversion type or None)``.

    Parameters
    ----------
    vr : ctypes array of c_uint
        The value references of the variables, in slot order.
    n : int
        Number of variables.
    lo : int
        Index of the first slot in the kind's buffer.
    view : ctypes array or None
        The array the FMI call fills or reads; None when ``n`` is 0.
    ports : list of cosim.fmi.components.Port
        The variables, in slot order.
    src : list of (str, int, str or None)
        For inputs, each value's source: (kind of the source buffer, its slot, the FMI type
        to convert to or None). Default: empty (outputs).
    """

    vr: Any
    n: int
    lo: int
    view: Any
    ports: list[Port]
    src: list[tuple[str, int, str | None]] = field(default_factory=list)


class Terminated(Exception):  # noqa: N818 - a normal end, not an error
    """Instance ``index`` (``name``) asked to end the simulation in the step from ``t``
    (fmi2Discard with fmi2Terminated = true); ``end`` is its last successful time.

    Parameters
    ----------
    index : int
        The instance's index.
    name : str
        The instance's name.
    t : float
        Start of the step it refused [s].
    end : float
        Its last successful time [s] (fmi2LastSuccessfulTime when it lies inside the step,
        else ``t``): where the run ends.
    """

    def __init__(self, index: int, name: str, t: float, end: float):
        super().__init__(f"instance '{name}' asked to terminate at t = {end:.12g} s")
        self.index, self.name, self.t, self.end = index, name, t, end


class Execution:
    """Owns the components of a System and the FMI calls on them (not the stepping algorithm).

    Creating it loads every FMU not given in ``components`` (extracted once per process) and
    lays out the buffers; no FMI function is called until :meth:`start`.

    Parameters
    ----------
    system : System
        The validated system.
    components : dict of str to cosim.fmi.components.FmiInstance, optional
        Components by instance name used instead of loading their FMUs (mocks).

    Raises
    ------
    SimulationError
        When an FMU cannot be loaded (no binary for this platform, bad archive, ...); the
        instances loaded so far are freed.
    """

    def __init__(self, system: System, components: dict[str, FmiInstance] | None = None):
        self.system = system
        self.names = system.names
        self.components: list[FmiInstance] = []
        self.failed: set[int] = set()
        self.fatal: set[int] = set()  # fmi2Fatal: no further FMI calls at all
        self.initialized = False
        self.progress: Any = None  # a cosim.engine.progress.Progress the calls are noted in, if any
        self.allow_non_finite = bool(
            getattr(system.config.simulation, "allow_non_finite", False)
        )
        #: per instance name: {"count": fmi2Warning statuses, "first": the first messages}
        self.warnings: dict[str, dict[str, Any]] = {}
        self._fenv = _FloatEnvironment()
        for r in system.instances:
            if components is not None and r.name in components:
                self.components.append(components[r.name])
            else:
                try:
                    self.components.append(self._fmu_component(r))
                except Exception as e:  # no binary for this platform, bad zip, ...
                    self.stop()
                    raise SimulationError(
                        f"instance '{r.name}' ({r.config.fmu.name}): cannot load the FMU: {e}"
                    ) from e
        self._build_buffers()

    def _fmu_component(self, r) -> FmiInstance:
        return fmu_component(r.name, r.info, extracted(r.config.fmu), r.config.fmu)

    def _build_buffers(self) -> None:
        """Lay out the typed buffers (see the module docstring)."""
        sys = self.system
        n = len(sys.instances)
        published: list[list[Port]] = [[] for _ in range(n)]
        sampled: list[list[Port]] = [[] for _ in range(n)]
        seen: set[tuple[int, str]] = set()
        for lk in sys.links:
            if (lk.src, lk.src_port.name) not in seen:
                seen.add((lk.src, lk.src_port.name))
                published[lk.src].append(lk.src_port)
        for i, port in sys.recorded:
            if (i, port.name) not in seen:
                seen.add((i, port.name))
                # a decimated instance's recorded values are held like its outputs
                (published if sys.instances[i].decimation > 1 else sampled)[i].append(port)
        for i, r in enumerate(sys.instances):  # FMI 3.0 arrays are read whole (cosim.fmi.fmi3)
            if r.info is not None and r.info.arrays:
                published[i] = _whole_arrays(published[i], r.info)
                taken = {q.name for q in published[i]}
                sampled[i] = _whole_arrays([q for q in sampled[i] if q.name not in taken], r.info)
                sampled[i] = [q for q in sampled[i] if q.name not in taken]
        sources = getattr(sys, "inputs", None)
        size = dict.fromkeys(KINDS, 0)
        self.pos: dict[tuple[int, str], tuple[str, int]] = {}

        def lay(ports_of: list[list[Port]]) -> dict[str, list[Slots]]:
            table: dict[str, list[Slots]] = {k: [] for k in KINDS}
            for i in range(n):
                for kind in KINDS:
                    ps = [q for q in ports_of[i] if q.kind == kind]
                    lo = size[kind]
                    for j, q in enumerate(ps):
                        self.pos[(i, q.name)] = (kind, lo + j)
                    size[kind] += len(ps)
                    table[kind].append(
                        Slots((ctypes.c_uint * len(ps))(*[q.vr for q in ps]), len(ps), lo, None, ps)
                    )
            return table

        self.out = lay(published)
        self.samp = lay(sampled)
        # input-file columns: one slot each, after the instances' slots
        self.source_lo = dict(size)
        self.source_pos: list[tuple[str, int]] = []
        for col in sources.columns if sources is not None else []:
            kind = col.port.kind
            self.source_pos.append((kind, size[kind]))
            size[kind] += 1
        self.source_hi = dict(size)
        self.buf: dict[str, Any] = {
            k: (np.zeros(size[k], dtype=DTYPE[k]) if k != "String" else [b""] * size[k])
            for k in KINDS
        }
        for table in (self.out, self.samp):
            for kind in KINDS:
                for sl in table[kind]:
                    sl.view = self._make_view(kind, sl.lo, sl.n)
        # inputs: every connected (or file-driven) input, by kind of the input
        drives: list[list[tuple[Port, tuple[str, int], str | None]]] = [[] for _ in range(n)]
        for lk in sys.links:
            conv = lk.dst_port.type if lk.src_port.type != lk.dst_port.type else None
            if conv is not None and lk.src_port.kind == lk.dst_port.kind:
                # same buffer (Integer <-> Enumeration, FMI 3.0 Float32 <-> Float64, Int8 ->
                # Int16, ...): the value is copied and the FMI 3.0 instance casts it to its
                # type as convert() would (cosim.fmi.fmi3)
                conv = None
            drives[lk.dst].append((lk.dst_port, self.pos[(lk.src, lk.src_port.name)], conv))
        if sources is not None:
            for col, where in zip(sources.columns, self.source_pos, strict=True):
                drives[col.instance].append((col.port, where, None))
        self.inp: dict[str, list[Slots]] = {k: [] for k in KINDS}
        isize = dict.fromkeys(KINDS, 0)
        self.inbuf: dict[str, Any] = {}
        for kind in KINDS:
            for i in range(n):
                ds = [d for d in drives[i] if d[0].kind == kind]
                sl = Slots(
                    (ctypes.c_uint * len(ds))(*[d[0].vr for d in ds]),
                    len(ds),
                    isize[kind],
                    None,
                    [d[0] for d in ds],
                    [(w[0], w[1], c) for _, w, c in ds],
                )
                isize[kind] += len(ds)
                self.inp[kind].append(sl)
            self.inbuf[kind] = (
                np.zeros(isize[kind], dtype=DTYPE[kind]) if kind != "String" else None
            )
            for sl in self.inp[kind]:
                if kind == "String":
                    sl.view = (ctypes.c_char_p * sl.n)() if sl.n else None
                else:
                    sl.view = _view(self.inbuf[kind], sl.lo, sl.lo + sl.n, kind)
        self.in_n = [sum(self.inp[k][i].n for k in KINDS) for i in range(n)]
        self.out_n = [sum(self.out[k][i].n for k in KINDS) for i in range(n)]

    def _make_view(self, kind: str, lo: int, n: int):
        if not n:
            return None
        if kind == "String":
            return (ctypes.c_char_p * n)()
        return _view(self.buf[kind], lo, lo + n, kind)

    # ---- status handling -------------------------------------------------------------------
    def fail(self, status: int, i: int, call: str, t: float, h: float | None = None) -> None:
        """Handle a non-OK status from instance ``i``: log a warning, raise on worse.

        Parameters
        ----------
        status : int
            The FMI status returned (1 warning, 2 discard, 3 error, 4 fatal, 5 pending).
        i : int
            The instance's index.
        call : str
            The FMI function (``"fmi2DoStep"``), named in the message.
        t : float
            The communication time of the call [s].
        h : float, optional
            The step size of a doStep [s], named in the message.

        Raises
        ------
        Terminated
            For fmi2Discard from doStep when the FMU asks to terminate and logged no error.
        SimulationError
            For any status above fmi2Warning otherwise, with the FMU's last log lines; the
            instance is not terminated afterwards (and, after fmi2Fatal, not freed either).
        """
        comp = self.components[i]
        # a termination request is a normal end, unless the FMU logged an error: then it is
        # the FMU's way of stopping on a failure (pythonfmu's do_step returning False)
        if (
            status == 2
            and call.startswith("fmi2DoStep")
            and not comp.errors_logged
            and comp.terminated()
        ):
            last = comp.last_successful_time()
            end = last if last is not None and t <= last <= t + (h or 0.0) else t
            raise Terminated(i, self.names[i], t, end)
        fmi3 = getattr(comp.info, "fmi_version", "2.0") == "3.0"
        if fmi3:  # the FMI 3.0 names of the call and the status
            call = call.replace("fmi2", "fmi3", 1)
            if call.startswith("fmi3DoStep") and hasattr(comp, "step_failed"):
                comp.step_failed(status)
        what = f"{call} at t = {t:.12g} s" + (f" (step {h:.12g} s)" if h is not None else "")
        name = status_name(status).replace("fmi2", "fmi3") if fmi3 else status_name(status)
        if status == 1:
            log.warning("instance '%s': %s returned %s", self.names[i], what, name)
            seen = self.warnings.setdefault(self.names[i], {"count": 0, "first": []})
            seen["count"] += 1
            if len(seen["first"]) < WARNINGS_KEPT:
                last = list(comp.log_lines)[-1:]
                seen["first"].append(f"{what}" + (f": {last[0]}" if last else ""))
            return
        self.failed.add(i)
        if status >= 4:
            self.fatal.add(i)
        raise SimulationError(
            f"{self._where(i)}: {what} returned {name}\n  FMU log:\n{self._log_text(i)}"
        )

    def _where(self, i: int) -> str:
        src = getattr(self.components[i], "fmu_path", None)
        return f"instance '{self.names[i]}'" + (f" ({Path(src).name})" if src else "")

    def _log_text(self, i: int) -> str:
        lines = list(self.components[i].log_lines)[-LOG_LINES:]
        return "\n".join("    " + s for s in lines) if lines else "    (no log messages)"

    def non_finite(self, i: int, port: Port, value: float, call: str, t: float) -> None:
        """Fail the run on a NaN or infinite value read from instance ``i``.

        Parameters
        ----------
        i : int
            The instance's index.
        port : cosim.fmi.components.Port
            The variable read.
        value : float
            The value it gave.
        call : str
            The FMI call that read it.
        t : float
            The time of the value [s].

        Raises
        ------
        SimulationError
            Always, naming ``instance.variable``, the value, the call and the time.
        """
        self.failed.add(i)
        raise SimulationError(
            f"{self.names[i]}.{port.name} = {value!r} at t = {t:.12g} s ({call}): not a finite "
            "number (set [simulation] allow_non_finite = true to let such values through)"
        )

    def check_finite(self, i: int, sl: Slots, call: str, t: float) -> None:
        """:meth:`non_finite` for the first value of a Real read that is NaN or infinite.

        Parameters
        ----------
        i : int
            The instance's index.
        sl : Slots
            The Real slots just read (their ``view``).
        call : str
            The FMI call that read them.
        t : float
            The time of the values [s].

        Raises
        ------
        SimulationError
            When a value is not finite (and they are not allowed).
        """
        if self.allow_non_finite:
            return
        for j in range(sl.n):
            v = sl.view[j]
            if not math.isfinite(v):
                self.non_finite(i, sl.ports[j], v, call, t)

    def at(self, i: int, call: str) -> None:
        """Note in the progress record (if any) that instance ``i`` makes ``call`` now.

        Parameters
        ----------
        i : int
            The instance's index.
        call : str
            The FMI call (:data:`cosim.engine.progress.CALLS`).
        """
        if self.progress is not None:
            self.progress.at(i, call)

    def keep_fenv(self) -> None:
        """Put the master's floating-point environment back after an FMU call (no-op without
        the kernel library)."""
        self._fenv.keep()

    # ---- value exchange (the slow, general path; the master compiles its own) ---------------
    def set_inputs(self, i: int, t: float) -> None:
        """Set every driven input of instance ``i`` from its source slots (converting where
        the connection says so).

        Parameters
        ----------
        i : int
            The instance's index.
        t : float
            The communication time [s], for messages.

        Raises
        ------
        SimulationError
            When an fmi2Set call returns a status above fmi2Warning.
        """
        comp = self.components[i]
        for kind in KINDS:
            sl = self.inp[kind][i]
            if not sl.n:
                continue
            view = sl.view
            cast = float if kind == "Real" else (bytes if kind == "String" else int)
            for j, (sk, slot, conv) in enumerate(sl.src):
                v = self.buf[sk][slot]
                view[j] = convert(v, conv) if conv is not None else cast(v)
            self.at(i, f"fmi2Set{kind}")
            st = comp.setter(kind)(sl.vr, sl.n, view)
            self._fenv.keep()
            if st:
                self.fail(st, i, call_name(f"fmi2Set{kind}", sl.ports), t)

    def get_outputs(self, i: int, t: float, table: str = "out") -> None:
        """Read instance ``i``'s slots of every kind from the FMU.

        Parameters
        ----------
        i : int
            The instance's index.
        t : float
            The communication time [s], for messages.
        table : str, default "out"
            ``"out"`` (published: connected outputs) or ``"samp"`` (sampled for recording).

        Raises
        ------
        SimulationError
            When an fmi2Get call returns a status above fmi2Warning.
        """
        for kind in KINDS:
            self.get_outputs_of(i, kind, t, table)

    def get_outputs_of(self, i: int, kind: str, t: float, table: str = "samp") -> None:
        """Read instance i's slots of one kind (``table`` "out" or "samp") from the FMU.

        Parameters
        ----------
        i : int
            The instance's index.
        kind : str
            ``"Real"``, ``"Integer"``, ``"Boolean"`` or ``"String"``.
        t : float
            The communication time [s], for messages.
        table : str, default "samp"
            ``"out"`` (published slots) or ``"samp"`` (sampled slots).

        Raises
        ------
        SimulationError
            When the fmi2Get call returns a status above fmi2Warning.
        """
        sl = getattr(self, table)[kind][i]
        if not sl.n:
            return
        call = call_name(f"fmi2Get{kind}", sl.ports, table == "samp")
        self.at(i, call)
        st = self.components[i].getter(kind)(sl.vr, sl.n, sl.view)
        self._fenv.keep()
        if st:
            self.fail(st, i, call, t)
        if kind == "Real":
            self.check_finite(i, sl, call, t)
        if kind == "String":
            buf = self.buf["String"]
            for j in range(sl.n):
                buf[sl.lo + j] = sl.view[j] or b""

    def numeric_state(self) -> np.ndarray:
        """Every numeric value of the buffers as one float array (for fixed-point tests).

        Returns
        -------
        values : numpy.ndarray
            The numeric buffers (:data:`cosim.fmi.components.NUMERIC_KINDS`) concatenated, as
            float64 (a copy).
        """
        return np.concatenate([self.buf[k].astype(float) for k in NUMERIC_KINDS])

    def propagate(self, t: float, passes: int, tol: float, what: str) -> None:
        """Set inputs and read outputs in exchange order until nothing changes (fixed point).

        Every numeric value of the buffers must change by at most ``tol * (1 + |value|)`` from
        one pass to the next, and no String may change.

        Parameters
        ----------
        t : float
            The communication time [s].
        passes : int
            The most passes tried.
        tol : float
            Relative tolerance of the fixed point.
        what : str
            The phase, named in the error (``"initialization mode"``).

        Raises
        ------
        SimulationError
            When no fixed point is reached in ``passes`` passes (naming any algebraic loop),
            or an FMI call fails.
        """
        order = self.system.graph.exchange_order
        for i in order:
            self.get_outputs(i, t)
        for _ in range(passes):
            before = self.numeric_state()
            strings = list(self.buf["String"])
            for i in order:
                self.set_inputs(i, t)
                self.get_outputs(i, t)
            now = self.numeric_state()
            if np.all(np.abs(now - before) <= tol * (1.0 + np.abs(now))) and strings == list(
                self.buf["String"]
            ):
                return
        loops = "; ".join(lp.describe(self.names) for lp in self.system.graph.loops)
        raise SimulationError(
            f"{what}: initial values did not reach a fixed point after {passes} passes"
            + (f" (algebraic loop {loops})" if loops else "")
        )

    # ---- lifecycle -------------------------------------------------------------------------
    def start(self) -> None:
        """Instantiate, set up, set parameters, initialise with propagation, exit init."""
        sim = self.system.config.simulation
        t0 = sim.start
        self._fenv.save()
        for i, comp in enumerate(self.components):
            self.at(i, "fmi2Instantiate")
            st = comp.instantiate()
            self._fenv.keep()
            if st:
                if getattr(comp, "instantiate_null", False):
                    self.failed.add(i)
                    raise SimulationError(
                        f"{self._where(i)}: fmi2Instantiate returned NULL (no instance was "
                        f"created)\n  FMU log:\n{self._log_text(i)}"
                    )
                self.fail(st, i, "fmi2Instantiate", t0)
        for i, comp in enumerate(self.components):
            self.at(i, "fmi2SetupExperiment")
            st = comp.setup_experiment(t0, sim.stop)
            self._fenv.keep()
            if st:
                self.fail(st, i, "fmi2SetupExperiment", t0)
            for port, value, _key in self.system.instances[i].settings:
                self.at(i, "setting a parameter")
                st = comp.set_value(port, value)
                self._fenv.keep()
                if st:
                    self.fail(st, i, f"setting '{port.name}' = {value!r}", t0)
        for i, comp in enumerate(self.components):
            self.at(i, "fmi2EnterInitializationMode")
            st = comp.enter_initialization_mode()
            self._fenv.keep()
            if st:
                self.fail(st, i, "fmi2EnterInitializationMode", t0)
        passes = sim.loop_max_iterations + len(self.components)
        self.propagate(t0, passes, sim.loop_tolerance, "initialization mode")
        for i, comp in enumerate(self.components):
            self.at(i, "fmi2ExitInitializationMode")
            st = comp.exit_initialization_mode()
            self._fenv.keep()
            if st:
                self.fail(st, i, "fmi2ExitInitializationMode", t0)
        self.initialized = True
        self.propagate(t0, passes, sim.loop_tolerance, "after initialization")

    def stop(self) -> None:
        """Terminate (instances that did not fail) and free every instance."""
        for i, comp in enumerate(self.components):
            try:
                if self.initialized and i not in self.failed:
                    self.at(i, "fmi2Terminate")
                    st = comp.terminate()
                    self._fenv.keep()
                    if st > 1:
                        log.warning(
                            "instance '%s': fmi2Terminate returned %s",
                            self.names[i],
                            status_name(st),
                        )
                if i not in self.fatal:
                    self.at(i, "fmi2FreeInstance")
                    comp.free()
                    self._fenv.keep()
            except Exception as e:  # freeing must never hide the run's own error
                log.warning("instance '%s': cleanup failed: %s", self.names[i], e)
        if self.progress is not None:
            self.progress.idle()


class _FloatEnvironment:
    """The master's floating-point environment, saved once and put back after FMU calls
    (through the kernel library's ``rk_fenv_save`` / ``rk_fenv_keep``; nothing without it)."""

    def __init__(self) -> None:
        from cosim.engine import kernel

        lib = kernel.library()
        self._lib = lib
        self.buffer = None if lib is None else ctypes.create_string_buffer(lib.rk_layout(5))
        self.saved = False

    def save(self) -> None:
        if self._lib is not None:
            self._lib.rk_fenv_save(self.buffer)
            self.saved = True

    def keep(self) -> None:
        if self.saved:
            self._lib.rk_fenv_keep(self.buffer)
