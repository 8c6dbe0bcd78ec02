"""The stepping kernel: blocks of macro steps run in C (``cosim/common/kernel.c``).

The master still loads, validates, instantiates and initialises every FMU through fmpy, and it
still owns the schedule. :class:`Plan` translates that schedule (step / set inputs / get
outputs, with their decimation conditions) and the recorder's columns into flat arrays: one
operation record per action, the value references, the connection gathers and the addresses of
every FMU's C functions (fmi2DoStep, fmi2Get/SetReal, ... taken from fmpy's ctypes objects) and
component handles. One ctypes call then runs a whole block of macro steps with no Python in
between; between blocks Python calls the observers (progress, samplers other than the recorder)
and sees Ctrl-C. The kernel makes exactly the FMI calls the Python loop makes, in the same order,
with the same arguments (time ``start + k*h`` in the same double arithmetic), so both paths give
bit-identical results; the test suite checks that on every configuration it runs.

Why plain C compiled on first use and loaded with ctypes: it needs no new dependency (cffi) and
no compiler at install time (a C extension would make ``pip install`` fail where gcc is
missing); it reuses the project's compiler lookup and per-user cache (:mod:`plant.compiled`), so
the library is built once per user and source version (about 0.1 s of gcc -O2). One ctypes
call costs a couple of microseconds, so one call per *block* leaves the master a fraction of a
microsecond per macro step (measured by bench/bench_kernel.py: 0.14 µs for a three-FMU chain
with ten FMI calls and four recorded values).

Where the kernel is not used, the Python loop runs (same results): no C compiler (or
``ROBOCOSIM_NO_COMPILE=1``) or not Linux, and no cached library; ``ROBOCOSIM_KERNEL=0`` (or
``Master.kernel = False``); a component that is not an FMU (mocks); algebraic-loop groups;
String variables in connections or recording; an input table the kernel cannot copy row by
row. ``Master.stepping`` says which path ran.
Blocks end at every progress point (1/200 of the run), at every output point when an observer
other than the recorder samples, and after :data:`MAX_BLOCK` macro steps.

Status handling is the Python loop's: the kernel stops at the first FMI status other than OK and
reports the macro step, the operation and the status; :meth:`Execution.fail` names the instance,
the call and the time and raises (a warning is logged and the block resumes at the next call).
A Real value read that is NaN or infinite stops it too (:meth:`Execution.non_finite` names
``instance.variable``), unless the master allows them. Like the Python loop, the kernel notes
each FMI call in the master's progress record, if it has one (:mod:`cosim.engine.progress`), and
puts the floating-point environment back after each call.

Examples
--------
Mock components have no C functions, so their systems step in Python:

>>> from cosim.engine.kernel import plan_for
>>> from cosim.engine.master import Master
>>> from cosim.engine.mock import MockComponent, mock_system
>>> parts = {"clock": MockComponent("Clock", outputs={"t": 0.0})}
>>> master = Master(mock_system(parts, [], stop=1.0, step=0.1), parts)
>>> plan_for(master, master.schedule("jacobi")) is None
True
"""

from __future__ import annotations

import ctypes
import logging
import os
from typing import Any

import numpy as np

from cosim.common.clib import Gather, Op, PlanStruct, Run, State, library

log = logging.getLogger("cosim")

#: Macro steps per ctypes call at most (bounds the time to react to Ctrl-C).
MAX_BLOCK = 4096

OP_STEP, OP_SET, OP_GET, OP_TABLE, OP_ROW, OP_GETDER, OP_SETDER = 0, 1, 2, 3, 4, 5, 6
W_ALWAYS, W_START, W_END, W_END_OR_LAST, W_SAMPLE = 0, 1, 2, 3, 4
RK_DONE, RK_STATUS, RK_FULL, RK_NONFINITE = 0, 1, 2, 3
#: The conversion code of a Real value set ``value - hk * slope`` (cosim.engine.derivatives).
SHIFTED = 6
#: value types in the kernel, and the conversions of a gathered value
TYPE_CODE = {"Real": 0, "Integer": 1, "Boolean": 2, "Int64": 3, "UInt64": 4}
NUMERIC = ("Real", "Integer", "Boolean", "Int64", "UInt64")
#: the conversion of a gathered value, by the target's FMI type (only the types an operation
#: of the kernel sets: FMI 3.0 instances give it Float64, Int32, Int64 and UInt64 alone)
CONV_CODE = {
    None: 0,
    "Real": 1,
    "Float64": 1,
    "Integer": 2,
    "Enumeration": 2,
    "Int32": 2,
    "Boolean": 3,
    "Int64": 4,
    "UInt64": 5,
}
#: added to an operation's type: call the FMI 3.0 function (kernel.c)
FMI3 = 8
FUNCTIONS = (
    "fmi2DoStep",
    "fmi2GetReal",
    "fmi2SetReal",
    "fmi2GetInteger",
    "fmi2SetInteger",
    "fmi2GetBoolean",
    "fmi2SetBoolean",
)



def enabled() -> bool:
    """False when ``ROBOCOSIM_KERNEL=0`` forces the Python loop.

    Returns
    -------
    enabled : bool
        Whether the environment allows the kernel (it may still be unavailable).
    """
    return os.environ.get("ROBOCOSIM_KERNEL", "1") != "0"


def c_functions(component: Any) -> tuple[int, dict[str, int]] | None:
    """(component handle, name -> address of each of :data:`FUNCTIONS`) of an instantiated
    component with C functions (``FmiInstance.c_function``), or ``None`` (a mock).

    Parameters
    ----------
    component : cosim.fmi.components.FmiInstance
        An instantiated component.

    Returns
    -------
    functions : tuple of (int, dict of str to int) or None
        The FMU's component handle and the address of each function; None when any is
        missing. An FMI 3.0 instance gives its handle and ``fmi2DoStep``: the address of its
        ``fmi3DoStep`` (its getters and setters come per operation, :class:`Plan`).
    """
    if hasattr(component, "kernel_handle"):  # FMI 3.0 (cosim.fmi.fmi3.Fmu3Component)
        return component.kernel_handle()
    found = {}
    handle = None
    for f in FUNCTIONS:
        direct = component.c_function(f)
        if direct is None:
            return None
        fn, h = direct
        handle = h.value if isinstance(h, ctypes.c_void_p) else h
        found[f] = ctypes.cast(fn, ctypes.c_void_p).value
    if not handle or not all(found.values()):
        return None
    return handle, found


class Unsupported(Exception):  # noqa: N818 - a reason, not a failure
    """What a plan cannot run (its message says what); :func:`plan_for` then returns None."""


# ---- a plan ----------------------------------------------------------------------------------
class Plan:
    """The master's macro step as arrays for the kernel, and the block loop that runs it.

    ``actions`` is :meth:`cosim.engine.master.Master.schedule`'s list. Use :func:`plan_for`, which
    returns ``None`` where the kernel does not apply. Every address handed to the kernel is
    of an array the master, its execution or its recorder owns for the whole run (or of this
    plan's own arrays, kept here).

    Parameters
    ----------
    master : Master
        The master whose schedule, execution and recorder the plan uses.
    actions : list of (str, int, int)
        The schedule (``step``, ``get``, ``set`` and ``inputs`` actions only).
    lib : ctypes.CDLL
        The kernel library (:func:`library`).
    record : bool, default True
        Also read the sampled variables and record a row at each output point; False runs
        the schedule's FMI calls alone (for benchmarks).

    Raises
    ------
    ValueError
        When an action has no kernel operation (an algebraic-loop group).
    """

    def __init__(
        self, master: Any, actions: list[tuple[str, int, int]], lib: Any, record: bool = True
    ):
        self.lib = lib
        self.record = record
        self.master = master
        self.ex = master.execution
        sys_ = master.system
        sim = sys_.config.simulation
        self.N, self.h = master.N, master.h
        self.start, self.stop = sim.start, sim.stop
        self.every = sys_.output_every
        self.k = 0
        self._ops: list[tuple] = []
        self._gathers: list[tuple[int, int, int]] = []
        self._runs: list[tuple[int, int, int, int]] = []
        self._keep: list[Any] = []  # arrays whose addresses the kernel holds
        self.calls: list[tuple[int, str, bool]] = []  # per op: (instance, FMI call, at t_{k+1})
        self.ports: list[list[Any]] = []  # per op: the variables it reads or writes
        self._handles = [c_functions(c) for c in self.ex.components]
        self._layout(actions)
        self._freeze()

    # ---- building the operations -------------------------------------------------------
    def _add(self, op, when, period, typ, n, first, i, fn, vr, dst, call, at_end, table=0,
             stride=0, ports=()) -> None:  # fmt: skip
        handle, fns = self._handles[i] if i >= 0 else (0, {})
        comp = self.ex.components[i] if i >= 0 else None
        if comp is not None and hasattr(comp, "kernel_access"):  # FMI 3.0
            if op == OP_STEP:
                typ, dst = typ | FMI3, comp.kernel_flags()
                address = fns["fmi2DoStep"]
            elif op not in (OP_SET, OP_GET):
                raise Unsupported(f"input or output derivatives of FMI 3.0 instance '{comp.name}'")
            else:
                vrs = ctypes.cast(vr, ctypes.POINTER(ctypes.c_uint))
                access = comp.kernel_access([vrs[j] for j in range(n)], op == OP_SET)
                if access is None:
                    raise Unsupported(
                        f"FMI 3.0 values of instance '{comp.name}' that the kernel does not "
                        "move (types other than Float64, Int32, Int64 and UInt64, or arrays "
                        "in part)"
                    )
                address, fmu_vrs, stride = access
                typ, vr = typ | FMI3, self._vr(fmu_vrs)
        else:
            address = fns.get(fn, 0)
        self._ops.append((op, when, period, typ, n, first, handle, address, vr, dst, table, stride))
        self.calls.append((i, call, at_end))
        self.ports.append(list(ports))

    def _vr(self, vrs: Any) -> int:
        arr = vrs if isinstance(vrs, ctypes.Array) else (ctypes.c_uint * len(vrs))(*vrs)
        self._keep.append(arr)
        return ctypes.addressof(arr)

    def step(self, i: int, when: int, d: int) -> None:
        """Add an fmi2DoStep of instance ``i`` (step size as :meth:`step_size` computes it).

        Parameters
        ----------
        i : int
            The instance's index.
        when : int
            Its condition on k (``W_ALWAYS``, or ``W_START`` when decimated).
        d : int
            The instance's decimation (the condition's period).
        """
        self._add(OP_STEP, when, d, 0, 0, 0, i, "fmi2DoStep", 0, 0, "fmi2DoStep", False)

    def get(self, i: int, kind: str, when: int, d: int, vrs: Any, n: int, dst: int,
            recording: bool = False, ports: Any = ()) -> None:  # fmt: skip
        """Add an fmi2Get<kind> of ``n`` values of instance ``i`` into ``dst``.

        Parameters
        ----------
        i : int
            The instance's index.
        kind : str
            ``"Real"``, ``"Integer"`` or ``"Boolean"``.
        when : int
            Its condition on k (``W_*``).
        d : int
            The condition's period (the instance's decimation).
        vrs : ctypes array or sequence of int
            The value references.
        n : int
            Number of values.
        dst : int
            Address of the first destination slot.
        recording : bool, default False
            A read for recording at an output point (named so in messages).
        ports : sequence of cosim.fmi.components.Port, optional
            The variables read (named when a value is not finite).
        """
        from cosim.fmi.components import call_name

        call = (
            call_name(f"fmi2Get{kind}", list(ports), recording)
            if ports
            else (f"fmi2Get{kind}" + (" (recording)" if recording else ""))
        )
        self._add(OP_GET, when, d, TYPE_CODE[kind], n, 0, i, f"fmi2Get{kind}", self._vr(vrs),
                  dst, call, recording, ports=ports)  # fmt: skip

    def set(self, i: int, kind: str, when: int, d: int, vrs: Any, dst: int,
            sources: list[tuple[int, str, str | None]], ports: Any = ()) -> None:  # fmt: skip
        """Add a gather of input values into ``dst`` and an fmi2Set<kind> of instance ``i``.

        Parameters
        ----------
        i : int
            The instance's index.
        kind : str
            ``"Real"``, ``"Integer"`` or ``"Boolean"``: the inputs' kind.
        when : int
            Its condition on k (``W_*``).
        d : int
            The condition's period (the instance's decimation).
        vrs : ctypes array or sequence of int
            The inputs' value references.
        dst : int
            Address of the first slot of the inputs' buffer.
        sources : list of (int, str, str or None) or (int, str, str or None, int)
            Per value: the source slot's address, its kind, and the FMI type to convert to
            (None for no conversion); a fourth entry is the address of the slope the value is
            shifted back along (``value - hk * slope``, :data:`SHIFTED`).
        ports : sequence of cosim.fmi.components.Port, optional
            The inputs set (named in messages).
        """
        from cosim.fmi.components import call_name

        first = len(self._gathers)
        self._gathers += [(e[0], TYPE_CODE[e[1]], CONV_CODE[e[2]]) if len(e) == 3 else
                          (e[0], TYPE_CODE[e[1]], SHIFTED, e[3]) for e in sources]
        self._add(OP_SET, when, d, TYPE_CODE[kind], len(sources), first, i, f"fmi2Set{kind}",
                  self._vr(vrs), dst, call_name(f"fmi2Set{kind}", list(ports)), False,
                  ports=ports)  # fmt: skip

    def _function(self, i: int, fname: str) -> int:
        fn, _handle = self.ex.components[i].c_function(fname)
        return ctypes.cast(fn, ctypes.c_void_p).value

    def _vr_order(self, vrs: Any, order: Any) -> int:
        arr = (ctypes.c_uint * (2 * len(vrs)))(*vrs, *order)
        self._keep.append(arr)
        return ctypes.addressof(arr)

    def get_derivatives(self, i: int) -> None:
        """Add an fmi2GetRealOutputDerivatives of source ``i`` (:mod:`cosim.engine.derivatives`).

        Parameters
        ----------
        i : int
            The source instance's index (never decimated).
        """
        src = self.master.derivatives.sources[i]
        n = len(src.vr)
        self._add(OP_GETDER, W_ALWAYS, 1, 0, n, 0, i, "", 0, 0,
                  "fmi2GetRealOutputDerivatives", True)  # fmt: skip
        self._ops[-1] = self._ops[-1][:7] + (
            self._function(i, "fmi2GetRealOutputDerivatives"),
            self._vr_order(src.vr, src.order),
            ctypes.addressof(src.view),
            0,
            0,
        )

    def set_derivatives(self, i: int, when: int, d: int) -> None:
        """Add the input derivatives of target ``i``: the slopes (a shifted value is set by
        its SET, :meth:`cosim.derivatives.DerivativeExchange.shifts`).

        Parameters
        ----------
        i : int
            The target instance's index.
        when : int
            Its condition on k (``W_*``).
        d : int
            The condition's period (the instance's decimation).
        """
        dx = self.master.derivatives
        tg = dx.targets[i]
        n = len(tg.vr)
        slopes = np.zeros(n)
        self._keep.append(slopes)
        first = len(self._gathers)
        self._gathers += [(dx.der.ctypes.data + 8 * ds, 0, 0) for _vs, ds, _f in tg.elements]
        self._add(OP_SETDER, when, d, 0, n, first, i, "", 0, 0,
                  "fmi2SetRealInputDerivatives", False)  # fmt: skip
        self._ops[-1] = self._ops[-1][:7] + (
            self._function(i, "fmi2SetRealInputDerivatives"),
            self._vr_order(tg.vr, tg.order),
            slopes.ctypes.data,
            0,
            0,
        )

    def table(self, dst: int, table: np.ndarray, nbytes: int) -> None:
        """Copy ``nbytes`` of row k+1 of ``table`` (C-contiguous) to ``dst`` in every macro
        step (where the action stands in the schedule).

        Parameters
        ----------
        dst : int
            Address of the first destination slot.
        table : numpy.ndarray
            The input-file table, (N + 1) rows, kept alive by the plan.
        nbytes : int
            Bytes per row to copy.
        """
        self._keep.append(table)
        self._add(OP_TABLE, W_ALWAYS, 1, 0, nbytes, 0, -1, "", 0, dst, "input table", True,
                  table.ctypes.data, table.strides[0])  # fmt: skip

    def row(self, runs: list[tuple[int, int, int, int]], times: np.ndarray) -> None:
        """Record a row at each output point: ``runs`` of (row-0 address, row stride, source
        address, bytes) into the recorder's arrays, the time into ``times``.

        Parameters
        ----------
        runs : list of (int, int, int, int)
            The copies making one row.
        times : numpy.ndarray
            The recorder's time array [s].
        """
        first = len(self._runs)
        self._runs += runs
        self._add(OP_ROW, W_SAMPLE, 1, 0, len(runs), first, -1, "", 0, 0, "recording", True)
        self._times = times

    def _layout(self, actions: list[tuple[str, int, int]]) -> None:
        """The operations of ``actions`` and of the recorder on the execution's typed buffers
        (``buf``/``inbuf`` per kind, ``out``/``inp``/``samp`` slots; see cosim.engine.execution)."""
        from cosim.fmi.buffers import SIZE

        ex, sys_ = self.ex, self.master.system

        def addr(buf: np.ndarray, kind: str, slot: int) -> int:
            return buf.ctypes.data + SIZE[kind] * slot

        for kind, i, phase in actions:
            if kind == "inputs":
                self._inputs()
                continue
            d = sys_.instances[i].decimation
            if kind == "step":
                self.step(i, W_START if d > 1 else W_ALWAYS, d)
            elif kind == "get":
                when = (W_END_OR_LAST if phase else W_START) if d > 1 else W_ALWAYS
                for K in NUMERIC:
                    sl = ex.out[K][i]
                    if sl.n:
                        self.get(i, K, when, d, sl.vr, sl.n, addr(ex.buf[K], K, sl.lo),
                                 ports=sl.ports)  # fmt: skip
            elif kind == "getder":
                self.get_derivatives(i)
            elif kind == "setder":
                self.set_derivatives(i, (W_END if phase else W_START) if d > 1 else W_ALWAYS, d)
            elif kind == "set":
                when = (W_END if phase else W_START) if d > 1 else W_ALWAYS
                for K in NUMERIC:
                    sl = ex.inp[K][i]
                    if sl.n:
                        src = [(addr(ex.buf[sk], sk, slot), sk, c) for sk, slot, c in sl.src]
                        der = getattr(self.master, "derivatives", None)
                        if der and K == "Real" and not phase:  # values shifted along a slope
                            for j, ds in der.shifts(i, sl.vr).items():
                                src[j] = (*src[j], der.der.ctypes.data + 8 * ds)
                        self.set(i, K, when, d, sl.vr, addr(ex.inbuf[K], K, sl.lo), src,
                                 ports=sl.ports)  # fmt: skip
            else:
                raise ValueError(f"the kernel has no operation for {kind!r}")
        rec = self.rec = self.master.recorder
        self._times = rec._times
        if not self.record:  # the FMI calls of the schedule alone (for benchmarks)
            return
        for i in range(len(ex.components)):  # variables read at the output points, in the
            for K in NUMERIC:  # master's order (instance by instance)
                sl = ex.samp[K][i]
                if sl.n:
                    dst = addr(ex.buf[K], K, sl.lo)
                    self.get(i, K, W_SAMPLE, 1, sl.vr, sl.n, dst, recording=True,
                             ports=sl.ports)  # fmt: skip
        self.row(list(rec._runs), rec._times)

    def _inputs(self) -> None:
        """Input-file values at t_{k+1}: one table-row copy per kind into its buffer slots."""
        from cosim.fmi.buffers import SIZE

        ex = self.ex
        tables = self.master.system.inputs.tables
        for K in NUMERIC:
            lo, hi = ex.source_lo[K], ex.source_hi[K]
            if hi > lo:
                table = tables[K]
                dst = ex.buf[K].ctypes.data + SIZE[K] * lo
                self.table(dst, table, SIZE[K] * (hi - lo))

    def _value(self, a: int, j: int) -> float:
        """Value j of the Real GET operation a, as it was read."""
        return ctypes.c_double.from_address(self._ops[a][9] + 8 * j).value

    def _freeze(self) -> None:
        ops, gathers, runs = self._ops, self._gathers, self._runs
        self._op_arr = (Op * len(ops))(*[Op(*o) for o in ops])
        self._gather_arr = (Gather * max(1, len(gathers)))(*[Gather(*g) for g in gathers])
        self._run_arr = (Run * max(1, len(runs)))(*[Run(*r) for r in runs])
        p = PlanStruct()
        p.ops, p.n_ops = self._op_arr, len(ops)
        p.gathers, p.runs = self._gather_arr, self._run_arr
        p.N, p.every, p.start, p.stop, p.h = self.N, self.every, self.start, self.stop, self.h
        p.exact = int(getattr(self.master, "exact", True))
        p.h_last = getattr(self.master, "h_last", self.h)
        p.times, p.capacity = self._times.ctypes.data, len(self._times)
        progress = getattr(self.master, "progress", None)
        if progress is not None:
            from cosim.engine.progress import site

            self._sites = (ctypes.c_int64 * max(1, len(ops)))(
                *[site(i, call, at_end) if i >= 0 else -1 for i, call, at_end in self.calls]
            )
            p.progress, p.sites = progress.address, ctypes.addressof(self._sites)
        p.check_finite = int(not getattr(self.master, "allow_non_finite", False))
        self._plan = p
        self._state = State()

    # ---- running ---------------------------------------------------------------------------
    def step_size(self, i: int, k: int) -> float:
        """The step size instance ``i`` gets in macro step ``k`` (as the kernel computes it).

        Parameters
        ----------
        i : int
            The instance's index.
        k : int
            The macro step.

        Returns
        -------
        h : float
            The step size [s]: h (``h_last`` in the last macro step) for decimation 1; ``d*h``
            for decimation d, shortened to end at the stop time.
        """
        d = self.master.system.instances[i].decimation
        N, h = self.N, self.h
        if d == 1:
            return h if k + 1 < N else self._plan.h_last
        if self._plan.exact:
            return d * h if k + d <= N else (N - k) * h
        return d * h if k + d < N else self.stop - (self.start + k * h)

    def run(
        self,
        samplers: list[Any],
        observers: list[Any],
        progress_every: int,
        between: Any = None,
    ) -> None:
        """Macro steps 0 .. N-1 in blocks; ``samplers`` (other than the recorder) and
        ``observers.progressed`` are called at the same points as in the Python loop (the
        master calls ``progressed(N, stop)`` after the last block).
        ``between(k, t)``, if given, is called before every block (e.g. to stop on a signal).
        ``self.k`` is the macro step reached (the failing one after an error).

        Parameters
        ----------
        samplers : list of Observer
            The observers that sample (the recorder among them is filled by the kernel).
        observers : list of Observer
            Every observer, for ``progressed``.
        progress_every : int
            Macro steps between progress points.
        between : callable, optional
            ``between(k, t)`` before every block; it may raise to stop the run.

        Raises
        ------
        SimulationError
            When an FMI call returns an error status (:meth:`Execution.fail`).
        Terminated
            When an FMU asks to end the simulation.
        RuntimeError
            When the recorder's rows are used up.
        """
        others = [o for o in samplers if o is not self.rec]
        N, every, start, h = self.N, self.every, self.start, self.h
        st = self._state
        st.row = self.rec.rows
        k, a0 = 0, 0
        try:
            while k < N:
                if between is not None:
                    between(k, start + k * h)
                end = min(N, (k // progress_every + 1) * progress_every, k + MAX_BLOCK)
                if others:
                    end = min(end, (k // every + 1) * every)
                code = self.lib.rk_run(self._plan, st, k, end, a0)
                self.rec.rows = st.row
                if code == RK_STATUS:
                    self.k = st.k
                    i, call, at_end = self.calls[st.op]
                    kk = st.k + 1 if at_end else st.k
                    t = start + kk * h if kk < N else self.stop
                    hk = self.step_size(i, st.k) if call == "fmi2DoStep" else None
                    self.ex.fail(st.status, i, call, t, hk)  # raises unless a warning
                    k, a0 = st.k, st.op + 1
                    continue
                if code == RK_NONFINITE:
                    self.k = st.k
                    i, call, at_end = self.calls[st.op]
                    kk = st.k + 1 if at_end else st.k
                    t = start + kk * h if kk < N else self.stop
                    port = self.ports[st.op][st.status]
                    self.ex.non_finite(i, port, self._value(st.op, st.status), call, t)
                if code == RK_FULL:
                    self.k = st.k
                    raise RuntimeError(
                        f"recorder full at sample {st.row} (t = {start + (st.k + 1) * h} s)"
                    )
                k, a0 = end, 0
                self.k = k
                t1 = start + k * h if k < N else self.stop
                if others and (k % every == 0 or k == N):
                    for o in others:
                        o.sampled(k, t1)
                if k % progress_every == 0 and k < N:  # the master reports k = N itself
                    for o in observers:
                        o.progressed(k, t1)
        finally:
            self.rec.rows = st.row


def plan_for(master: Any, actions: list[tuple[str, int, int]]) -> Plan | None:
    """A :class:`Plan` for ``actions``, or ``None`` where the Python loop must run (logged at
    debug level with the reason).

    Parameters
    ----------
    master : Master
        The master, its execution built and its components instantiated.
    actions : list of (str, int, int)
        Its schedule.

    Returns
    -------
    plan : Plan or None
        The plan, or None when the kernel is disabled or unavailable, or the system has what
        it does not run (the module docstring lists them).
    """
    from cosim.engine.observers import Recorder

    why = None
    if not getattr(master, "kernel", True) or not enabled():
        why = "disabled (ROBOCOSIM_KERNEL=0 or Master.kernel = False)"
    elif any(kind == "group" for kind, _i, _p in actions):
        why = "algebraic-loop groups"
    elif (why := _unsupported(master, actions)) is not None:
        pass
    elif any(c_functions(c) is None for c in master.execution.components):
        why = "a component that is not an FMU"
    elif type(master.recorder).sampled is not Recorder.sampled:
        why = "a custom recorder"
    if why is None:
        lib = library()
        if lib is None:
            why = "no compiled kernel"
        else:
            try:
                return Plan(master, actions, lib)
            except Unsupported as e:
                why = str(e)
    log.debug("stepping in Python: %s", why)
    return None


def _unsupported(master: Any, actions: list[tuple[str, int, int]]) -> str | None:
    """Why the kernel cannot run these actions (String values, odd input tables), or None."""
    ex = master.execution
    if any(sl.n for table in (ex.out, ex.inp, ex.samp) for sl in table["String"]):
        return "String variables in connections or recording"
    if any(
        kind not in ("step", "get", "set", "inputs", "getder", "setder") for kind, _i, _p in actions
    ):
        return "an action the kernel does not know"
    if any(kind == "inputs" for kind, _i, _p in actions):
        tables = master.system.inputs.tables
        for K in NUMERIC:
            n = ex.source_hi[K] - ex.source_lo[K]
            if n:
                t = tables.get(K)
                ok = isinstance(t, np.ndarray) and t.flags.c_contiguous and t.ndim == 2
                if not ok or t.dtype != ex.buf[K].dtype or t.shape != (master.N + 1, n):
                    return f"an input table of {K} values in another layout"
    return None
