"""The co-simulation algorithm: one fixed-step loop, ordered as Jacobi or as Gauss-Seidel.

Time comes from an integer counter: macro step ``k`` runs from ``t_k = start + k*h`` and the
last point is ``stop`` exactly (``t_N := stop``), so no time drifts however many steps run. When
``h`` does not divide ``stop - start``, ``N = ceil((stop - start) / h)`` and the last macro step
is shortened to end at ``stop``.

**The schedule.** A macro step is a list of actions, plain data that any interpreter can run
(this module compiles it into one Python function with every value reference, ctypes array and
C function bound as a constant; ``Master.source`` shows it). Each action is a tuple
``(kind, index, phase)``:

- ``("set", i, phase)``: for each kind K (Real, Integer, Boolean, String) with driven inputs of
  instance i, copy ``inbuf[K][inp[K][i].lo + j] = convert(buf[src_kind][src_slot])`` for every
  ``j`` (``Execution.inp[K][i].src``), then ``fmi2Set<K>(inp[K][i].vr, n, ...)``;
- ``("step", i, 0)``: ``fmi2DoStep(t_k, h_i)``, where ``h_i = d*h`` (``d`` the decimation),
  shortened to end at ``stop``; fmi2Discard with fmi2Terminated ends the run normally;
- ``("get", i, phase)``: for each kind K, ``fmi2Get<K>(out[K][i].vr, n, buf[K] + out[K][i].lo)``
  (strings are copied out of the FMU's memory);
- ``("inputs", -1, 1)``: write the input-file values for ``t_{k+1}`` into their slots;
- ``("group", g, 0)``: iterate algebraic-loop group g (below).

``phase`` says when a decimated instance acts: 0 at the start of its step (``k % d == 0``), 1
at the end of it (``(k + 1) % d == 0``, or the last macro step). After every macro step that is
an output point, the recorder copies its slots (``Execution.pos``) into the result rows, after
reading the sampled variables (``Execution.samp``, non-decimated instances only).

The two algorithms are two orderings:

- **Jacobi**: every instance (or loop group) steps from the values at ``t_k``; then every
  output is read; then inputs are set (and feedthrough outputs re-read) in exchange order, so
  the values at ``t_{k+1}`` are consistent. A value crosses one connection per macro step.
- **Gauss-Seidel**: in Gauss-Seidel order, each instance gets its inputs set from the freshest
  outputs, steps, and publishes its outputs; downstream instances see them in the same step.
  A final pass re-sets inputs of non-decimated feedthrough instances so recorded values are
  consistent.

Multi-rate: an instance with decimation ``d`` steps at ``k = 0, d, 2d, ...`` with step ``d*h``
(the last one shortened to end at ``stop``). It reads its inputs once per step, when it steps
(Jacobi: the values at its step's start; Gauss-Seidel: the freshest ones), and everything others
see of it (connections) and everything recorded of it is held from the start to the end of its
step, then updated at once (zero-order hold).

Algebraic loops (see :mod:`cosim.config.graph`) are stepped as a group: save every member's FMU
state, then repeat {restore, set inputs, step, read outputs} in Gauss-Seidel order until the loop's
outputs change by at most ``loop_tolerance * (1 + |value|)``. All members of a group share one
decimation; a group publishes its outputs as soon as it has stepped. Every iteration counts as
one FMU step in the summary.

Examples
--------
An integrator ``x' = u`` (explicit Euler inside its doStep) fed the constant ``u = 2`` from a
source: every step adds ``h * 2``, so ``x(t) = 2 t`` exactly on the grid. Mock components
(:mod:`cosim.engine.mock`) stand in for FMUs.

>>> import numpy as np
>>> from cosim.engine.master import Master
>>> from cosim.engine.mock import MockComponent, mock_system
>>> parts = {
...     "src": MockComponent("Const", outputs={"y": 2.0}),
...     "int": MockComponent("Integrator", inputs={"u": 0.0}, outputs={"x": 0.0},
...                          step=lambda t, h, v: v.update(x=v["x"] + h * v["u"])),
... }
>>> system = mock_system(parts, ["src.y -> int.u"], stop=1.0, step=0.1, outputs=["int.x"])
>>> master = Master(system, parts)
>>> master.schedule("jacobi")
[('step', 0, 0), ('step', 1, 0), ('get', 0, 1), ('set', 1, 1)]
>>> master.schedule("gauss-seidel")
[('step', 0, 0), ('get', 0, 1), ('set', 1, 0), ('step', 1, 0)]
>>> result = master.run()
>>> result.ok, result.summary["macro_steps"]
(True, 10)
>>> np.round(result.column("int.x"), 6)
array([0. , 0.2, 0.4, 0.6, 0.8, 1. , 1.2, 1.4, 1.6, 1.8, 2. ])
>>> bool(np.allclose(result.column("int.x"), 2.0 * result.times))
True
>>> print(*parts["int"].calls, sep=", ")  # the FMI calls around the steps (doStep not logged)
instantiate, setupExperiment, enterInitializationMode, exitInitializationMode, terminate,
freeInstance
"""

from __future__ import annotations

import ctypes
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.common.problems import SimulationError
from cosim.config.validate import System
from cosim.engine import kernel
from cosim.engine.derivatives import DerivativeExchange
from cosim.engine.execution import Execution, Terminated, convert
from cosim.engine.observers import Observer, Recorder, Summary, row_times
from cosim.engine.signals import STOP
from cosim.fmi.buffers import SIZE
from cosim.fmi.components import KINDS, NUMERIC_KINDS, FmiInstance, call_name

log = logging.getLogger("cosim")

Action = tuple[str, int, int]
#: a short tag per buffer kind for the names in the compiled loop
TAG = {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S", "Int64": "L", "UInt64": "U"}


@dataclass
class RunResult:
    """What a run produced. ``error`` is set when it failed; the data up to it are kept.

    ``data`` holds every column as float64 (Integer, Enumeration and Boolean values exactly;
    String columns are NaN there and their text is in ``text[column]``); ``types`` gives each
    column's FMI type. ``terminated`` names the instance that ended the run early, and when.

    Parameters
    ----------
    names : list of str
        Column names, ``"instance.variable"``, in recording order.
    units : list of str
        Each column's unit as the FMU declares it ("" when none).
    times : numpy.ndarray
        Sample times [s], shape (n,): the start, every output point, and the time the run
        reached.
    data : numpy.ndarray
        Samples, shape (n, len(names)), float64.
    summary : dict
        The run summary (:class:`cosim.engine.observers.Summary`): status, error, times [s], macro
        and FMU steps, loop iterations, wall time [s], real-time factor.
    error : SimulationError, optional
        Why the run failed; None when it succeeded.
    warnings : list of str
        The system's validation warnings, as printed.
    types : list of str
        Each column's FMI type (Real, Integer, Boolean, String, Enumeration).
    text : dict of int to list of str
        The values of String columns by column index, one per sample.
    terminated : dict, optional
        ``{"instance", "time", "macro_step"}`` when an instance ended the run early
        (fmi2Discard with fmi2Terminated); None otherwise.
    """

    names: list[str]
    units: list[str]
    times: np.ndarray
    data: np.ndarray
    summary: dict[str, Any]
    error: SimulationError | None = None
    warnings: list[str] = field(default_factory=list)
    types: list[str] = field(default_factory=list)
    text: dict[int, list[str]] = field(default_factory=dict)
    terminated: dict[str, Any] | None = None

    @property
    def ok(self) -> bool:
        """True when the run did not fail (an early, requested termination is ok)."""
        return self.error is None

    def column(self, name: str) -> np.ndarray:
        """The samples of one recorded variable.

        Parameters
        ----------
        name : str
            The column, ``"instance.variable"``.

        Returns
        -------
        values : numpy.ndarray
            Shape (n,), one value per entry of :attr:`times` (NaN for a String column).

        Raises
        ------
        ValueError
            When ``name`` is not recorded.
        """
        return self.data[:, self.names.index(name)]


class Master:
    """Runs a validated System. ``components`` replaces FMUs by instance name (mocks).

    Parameters
    ----------
    system : System
        The validated system (:func:`cosim.config.validate.validate`).
    components : dict of str to cosim.fmi.components.FmiInstance, optional
        Components by instance name used instead of loading their FMUs (for example
        :class:`cosim.engine.mock.MockComponent`); the others are loaded from their FMU files.
    observers : list of Observer, optional
        Further observers (progress, live output), called after the master's own recorder
        and summary.
    progress : cosim.engine.progress.Progress, optional
        A progress record to note every FMI call in (site and macro step) for a supervising
        process (:mod:`cosim.supervisor`); None (default) notes nothing.
    store : callable, optional
        Where the recorder keeps its rows (:class:`cosim.engine.observers.Recorder`'s ``store``).
    """

    def __init__(
        self,
        system: System,
        components: dict[str, FmiInstance] | None = None,
        observers: list[Observer] | None = None,
        progress: Any = None,
        store: Any = None,
    ):
        self.system = system
        self.progress = progress
        if progress is not None:
            progress.enter("loading")
        self.execution = Execution(system, components)
        self.execution.progress = progress
        self.allow_non_finite = self.execution.allow_non_finite
        self.recorder = Recorder(store)
        self.summary = Summary()
        self.observers = [self.recorder, self.summary, *(observers or [])]
        sim = system.config.simulation
        self.N = system.n_steps
        self.h = sim.step
        self.groups: list[list[int]] = []
        self.loop_iterations = [0] * len(system.instances)  # extra doSteps of loop iterations
        self.source = ""  # the compiled macro step, for inspection
        span = sim.stop - sim.start
        self.exact = abs(self.N * self.h - span) <= 1e-11 * max(1.0, span / self.h) * self.h
        self.h_last = self.h if self.exact else sim.stop - (sim.start + (self.N - 1) * self.h)
        self.kernel = True  # run blocks of macro steps in C where possible (cosim.engine.kernel)
        #: the connections' input derivatives (cosim.engine.derivatives)
        self.derivatives = DerivativeExchange(system, self.execution, sim.algorithm)
        self.stepping = ""  # which loop ran: "kernel" or "python"

    # ---- the schedule: one loop, two orderings ---------------------------------------------
    def schedule(self, algorithm: str) -> list[Action]:
        """The actions of one macro step (see the module docstring).

        Actions that would set no input or read no output are left out.

        Parameters
        ----------
        algorithm : str
            ``"jacobi"`` or ``"gauss-seidel"``.

        Returns
        -------
        actions : list of (str, int, int)
            ``(kind, index, phase)`` tuples, in the order they run.
        """
        g = self.system.graph
        acts: list[Action] = []
        self.groups = [u for u in g.units if len(u) > 1]
        gid = {tuple(u): k for k, u in enumerate(self.groups)}
        insts = self.system.instances
        has_inputs = bool(self.execution.source_pos)
        if algorithm == "jacobi":
            for unit in g.units:
                acts.append(
                    ("group", gid[tuple(unit)], 0) if len(unit) > 1 else ("step", unit[0], 0)
                )
            acts += [("get", i, 1) for i in range(len(insts))]
            if has_inputs:
                acts.append(("inputs", -1, 1))
            for _ in range(g.exchange_passes):
                for i in g.exchange_order:
                    acts.append(("set", i, 1))
                    if g.has_feedthrough(i):
                        acts.append(("get", i, 1))
        else:
            for unit in g.gs_units:
                if len(unit) > 1:
                    acts.append(("group", gid[tuple(unit)], 0))
                else:
                    i = unit[0]
                    acts += [("set", i, 0), ("step", i, 0), ("get", i, 1)]
            if has_inputs:
                acts.append(("inputs", -1, 1))
            for _ in range(g.exchange_passes):
                for i in g.exchange_order:
                    # a decimated instance reads its inputs only when it steps
                    if g.has_feedthrough(i) and insts[i].decimation == 1:
                        acts += [("set", i, 1), ("get", i, 1)]
        ex = self.execution
        acts = [
            a
            for a in acts
            if not (a[0] == "set" and not ex.in_n[a[1]])
            and not (a[0] == "get" and not ex.out_n[a[1]])
        ]
        return self._with_derivatives(acts, algorithm)

    def _with_derivatives(self, acts: list[Action], algorithm: str) -> list[Action]:
        """Add the derivative exchange (cosim.engine.derivatives): ``("getder", i, 1)`` after a
        source's first read of its outputs, ``("setder", i, phase)`` after a target's last
        setting of its inputs before it steps (Jacobi) or just before its step (Gauss-Seidel)."""
        dx = self.derivatives
        if not dx:
            return acts
        out: list[Action] = []
        read: set[int] = set()
        last_set = {a[1]: n for n, a in enumerate(acts) if a[0] == "set" and a[2] == 1}
        for n, (kind, i, phase) in enumerate(acts):
            if algorithm != "jacobi" and kind == "step" and i in dx.targets:
                out.append(("setder", i, 0))
            out.append((kind, i, phase))
            if kind == "get" and phase == 1 and i in dx.sources and i not in read:
                read.add(i)
                out.append(("getder", i, 1))
            if algorithm == "jacobi" and kind == "set" and i in dx.targets and last_set[i] == n:
                out.append(("setder", i, 1))
        return out

    def _step_size(self, d: int, a: int, env: dict[str, Any]) -> tuple[list[str], str]:
        """Code for the step size of an instance with decimation d (``hk`` is the macro step's)."""
        if d == 1:
            return [], "hk"
        env[f"H{a}"] = d * self.h
        if self.exact:  # as (N - k) * h: the same numbers as a plain multiple
            return [f"hd = H{a} if k + {d} <= N else (N - k) * h"], "hd"
        return [f"hd = H{a} if k + {d} < N else T_STOP - t"], "hd"

    def _around(self, i: int, call: str, at_end: bool, env: dict[str, Any]) -> tuple[list, list]:
        """Lines before and after an FMI call of instance i: note its site in the progress
        record; put the floating-point environment back."""
        before, after = [], []
        if self.progress is not None:
            from cosim.engine.progress import site

            before.append(f"PR[0] = {site(i, call, at_end)}")
        fenv = self.execution._fenv
        if fenv.saved:
            env["FE"], env["FENV"] = fenv._lib.rk_fenv_keep, fenv.buffer
            after.append("FE(FENV)")
        return before, after

    def _call(self, i: int, fname: str, fallback: Any, name: str, env: dict[str, Any]) -> str:
        """Bind the FMI function ``fname`` of instance i as ``name`` in env; return the call's
        first argument(s): the C handle when the function is called directly, else ""."""
        direct = self.execution.components[i].c_function(fname)
        if direct is None:
            env[name] = fallback
            return ""
        env[name], env[f"C{i}"] = direct
        return f"C{i}, "

    def _get_lines(
        self, i: int, table: str, a: str, env: dict[str, Any], at_end: bool = True
    ) -> list[str]:
        ex = self.execution
        comp = ex.components[i]
        body: list[str] = []
        when = "(T0 + (k + 1) * h if k + 1 < N else T_STOP)" if at_end else "t"
        for K in KINDS:
            sl = getattr(ex, table)[K][i]
            if not sl.n:
                continue
            tag = f"{a}{TAG[K]}"
            c = self._call(i, f"fmi2Get{K}", comp.getter(K), f"get{tag}", env)
            env[f"vr{tag}"], env[f"val{tag}"] = sl.vr, sl.view
            what = call_name(f"fmi2Get{K}", sl.ports, table == "samp")
            before, after = self._around(i, what, at_end, env)
            body += [
                *before,
                f"st = get{tag}({c}vr{tag}, {sl.n}, val{tag})",
                *after,
                f"if st: fail(st, {i}, {what!r}, t)",
            ]
            if K == "Real" and not self.allow_non_finite:
                env["finite"] = ex.check_finite
                env[f"sl{tag}"] = sl
                total = f"val{tag}[0]" if sl.n == 1 else f"sum(val{tag})"
                body += [  # x - x is 0.0 for a finite x, NaN for NaN and infinities
                    f"v = {total}",
                    f"if v - v: finite({i}, sl{tag}, {what!r}, {when})",
                ]
            if K == "String":
                body += [f"B_String[{sl.lo + j}] = val{tag}[{j}] or b''" for j in range(sl.n)]
        return body

    def _record_lines(self, env: dict[str, Any]) -> list[str]:
        """Copy the recorded slots into the recorder's rows (row ``r``)."""
        ex, rec = self.execution, self.recorder
        body: list[str] = []
        for i in range(len(self.system.instances)):
            body += self._get_lines(i, "samp", f"rec{i}_", env)
        for K in NUMERIC_KINDS:
            slots = rec.slots[K]
            nc = len(slots)
            if not nc:
                continue
            rb = rec.rowbuf[K]
            size = SIZE[K]
            env[f"R_{K}"] = np.ctypeslib.as_ctypes(rb.reshape(-1))
            body.append(f"b = r * {nc}")
            j = 0
            while j < nc:
                e = j
                while e + 1 < nc and slots[e + 1] == slots[e] + 1:
                    e += 1
                if e - j + 1 >= 8:  # a long run: one memmove
                    env[f"RA_{K}{j}"] = rb.ctypes.data + size * j
                    env[f"SA_{K}{j}"] = ex.buf[K].ctypes.data + size * slots[j]
                    body.append(
                        f"memmove(RA_{K}{j} + {size * nc} * r, SA_{K}{j}, {size * (e - j + 1)})"
                    )
                else:
                    body += [f"R_{K}[b + {c}] = B_{K}[{slots[c]}]" for c in range(j, e + 1)]
                j = e + 1
        if rec.slots["String"]:
            env["STRINGS"] = rec.strings
            env["STR_SLOTS"] = rec.slots["String"]
            body.append("STRINGS.append([B_String[x] for x in STR_SLOTS])")
        others = [o for o in self.observers if o is not rec and _samples(o)]
        if others:
            env["OTHERS"] = others
            body.append("t1 = T0 + (k + 1) * h if k + 1 < N else T_STOP")
            body.append("for o in OTHERS: o.sampled(k + 1, t1)")
        return body

    def compile(self, actions: list[Action]):
        """Turn the actions into one Python function ``loop(k0, k1, hk)`` that runs macro
        steps ``k0..k1-1`` of size ``hk`` (then records), with every value reference, array
        and C function bound as a local constant: no per-step lookups. An exception leaving
        it carries the failing macro step in ``macro_step``.

        The generated source is kept in :attr:`source`.

        Parameters
        ----------
        actions : list of (str, int, int)
            The schedule (:meth:`schedule`).

        Returns
        -------
        loop : callable
            ``loop(k0, k1, hk)``: runs macro steps ``k0 <= k < k1`` with step ``hk`` [s] for
            the non-decimated instances (decimated ones compute their own).
        """
        ex, N, h = self.execution, self.N, self.h
        sim = self.system.config.simulation
        every = self.system.output_every
        env: dict[str, Any] = {
            "fail": ex.fail,
            "memmove": ctypes.memmove,
            "N": N,
            "h": h,
            "T0": sim.start,
            "T_STOP": sim.stop,
            "SIGNAL": STOP,
            "convert": convert,
        }
        for kind in KINDS:
            buf = ex.buf[kind]
            if kind == "String":
                env["B_String"] = buf
            elif len(buf):
                env[f"B_{kind}"] = np.ctypeslib.as_ctypes(buf)
        lines: list[str] = []
        for a, (kind, i, phase) in enumerate(actions):
            body: list[str] = []
            if kind == "group":
                env[f"group{a}"] = self._group_op(self.groups[i])
                lines.append(f"group{a}(k, t)")
                continue
            if kind == "inputs":
                env["inputs"] = self._inputs_op()
                lines.append("inputs(k + 1)")
                continue
            comp = ex.components[i]
            d = self.system.instances[i].decimation
            if kind in ("getder", "setder"):
                body = self._derivative_lines(kind, i, a, env)
                cond = f"(k + 1) % {d} == 0" if phase else f"k % {d} == 0"
                if kind == "getder" or d == 1:
                    lines += body
                else:
                    lines.append(f"if {cond}:")
                    lines += ["    " + b for b in body]
                continue
            if kind == "step":
                c = self._call(i, "fmi2DoStep", comp.do_step, f"step{a}", env)
                pre, hx = self._step_size(d, a, env)
                before, after = self._around(i, "fmi2DoStep", False, env)
                body += pre + [
                    *before,
                    f"st = step{a}({c}t, {hx}, 1)",
                    *after,
                    f"if st: fail(st, {i}, 'fmi2DoStep', t, {hx})",
                ]
                cond = f"k % {d} == 0"
            elif kind == "get":
                body += self._get_lines(i, "out", str(a), env, at_end=bool(phase))
                cond = f"(k + 1) % {d} == 0 or k + 1 == N" if phase else f"k % {d} == 0"
            else:
                for K in KINDS:
                    sl = ex.inp[K][i]
                    if not sl.n:
                        continue
                    tag = f"{a}{TAG[K]}"
                    c = self._call(i, f"fmi2Set{K}", comp.setter(K), f"set{tag}", env)
                    env[f"vr{tag}"], env[f"val{tag}"] = sl.vr, sl.view
                    shift = self.derivatives.shifts(i, sl.vr) if K == "Real" and not phase else {}
                    body += self._copy_lines(K, sl, tag, env, shift)
                    before, after = self._around(i, f"fmi2Set{K}", False, env)
                    body += [
                        *before,
                        f"st = set{tag}({c}vr{tag}, {sl.n}, val{tag})",
                        *after,
                        f"if st: fail(st, {i}, {call_name(f'fmi2Set{K}', sl.ports)!r}, t)",
                    ]
                cond = f"(k + 1) % {d} == 0" if phase else f"k % {d} == 0"
            if d > 1:
                lines.append(f"if {cond}:")
                lines += ["    " + b for b in body]
            else:
                lines += body
        record = self._record_lines(env)
        if every == 1:
            lines += ["r = k + 1", *record]
        else:
            last_row = N // every + 1
            lines.append(f"if (k + 1) % {every} == 0 or k + 1 == N:")
            lines.append(f"    r = (k + 1) // {every} if (k + 1) % {every} == 0 else {last_row}")
            lines += ["    " + b for b in record]
        head = [
            "def loop(k0, k1, hk):",
            "    k = k0",
            "    try:",
            "        for k in range(k0, k1):",
            "            t = T0 + k * h",
            "            if SIGNAL.signum:  # SIGINT/SIGTERM: stop between macro steps",
            "                SIGNAL.check(k, t)",
        ]
        if self.progress is not None:
            env["PR"] = self.progress.cells
            head.append("            PR[1] = k")
        tail = [
            "    except BaseException as e:",
            "        e.macro_step = k",
            "        raise",
        ]
        self.source = "\n".join(head + ["            " + x for x in lines] + tail)
        exec(compile(self.source, "<cosim macro step>", "exec"), env)
        return env["loop"]

    def _derivative_lines(self, kind: str, i: int, a: int, env: dict[str, Any]) -> list[str]:
        """Code of one derivative action of instance i (cosim.engine.derivatives): read its output
        derivatives, or set its inputs' (the slopes; a shifted value was written by the
        setting of its inputs, :meth:`cosim.engine.derivatives.DerivativeExchange.shifts`)."""
        dx = self.derivatives
        if kind == "getder":
            src = dx.sources[i]
            self._direct(i, "fmi2GetRealOutputDerivatives", f"gder{a}", env)
            env[f"vrD{a}"], env[f"ordD{a}"], env[f"valD{a}"] = src.vr, src.order, src.view
            before, after = self._around(i, "fmi2GetRealOutputDerivatives", True, env)
            return [
                *before,
                f"st = gder{a}(C{i}, vrD{a}, {len(src.vr)}, ordD{a}, valD{a})",
                *after,
                f"if st: fail(st, {i}, 'fmi2GetRealOutputDerivatives', t)",
            ]
        tg = dx.targets[i]
        m = len(tg.vr)
        env["D_der"] = np.ctypeslib.as_ctypes(dx.der)
        env[f"vrS{a}"], env[f"ordS{a}"], env[f"slS{a}"] = tg.vr, tg.order, tg.slopes
        body = [f"slS{a}[{j}] = D_der[{ds}]" for j, (_vs, ds, _f) in enumerate(tg.elements)]
        self._direct(i, "fmi2SetRealInputDerivatives", f"sder{a}", env)
        before, after = self._around(i, "fmi2SetRealInputDerivatives", False, env)
        return body + [
            *before,
            f"st = sder{a}(C{i}, vrS{a}, {m}, ordS{a}, slS{a})",
            *after,
            f"if st: fail(st, {i}, 'fmi2SetRealInputDerivatives', t)",
        ]

    def _direct(self, i: int, fname: str, name: str, env: dict[str, Any]) -> None:
        """Bind the C function ``fname`` of instance i as ``name`` (and its handle as ``Ci``)."""
        direct = self.execution.components[i].c_function(fname)
        if direct is None:
            raise SimulationError(
                f"instance '{self.system.names[i]}': {fname} is not available, but the FMU "
                "declares derivatives (maxOutputDerivativeOrder / canInterpolateInputs)"
            )
        env[name], env[f"C{i}"] = direct

    def exchange_initial_derivatives(self, t: float, algorithm: str) -> None:
        """After initialisation: read every source's output derivatives at ``t`` and, in
        Jacobi, set every target's (Gauss-Seidel sets them before each target's step).

        Parameters
        ----------
        t : float
            The start time [s].
        algorithm : str
            ``"jacobi"`` or ``"gauss-seidel"``.

        Raises
        ------
        SimulationError
            When an FMI call fails.
        """
        dx, ex = self.derivatives, self.execution
        for i, src in dx.sources.items():
            fn, c = self._function(i, "fmi2GetRealOutputDerivatives")
            st = fn(c, src.vr, len(src.vr), src.order, src.view)
            ex.keep_fenv()
            if st:
                ex.fail(st, i, "fmi2GetRealOutputDerivatives", t)
        if algorithm != "jacobi":
            return
        for i, tg in dx.targets.items():
            dx.gather(i, ex.buf["Real"], 0.0)
            fn, c = self._function(i, "fmi2SetRealInputDerivatives")
            st = fn(c, tg.vr, len(tg.vr), tg.order, tg.slopes)
            ex.keep_fenv()
            if st:
                ex.fail(st, i, "fmi2SetRealInputDerivatives", t)

    def _function(self, i: int, fname: str) -> tuple[Any, Any]:
        env: dict[str, Any] = {}
        self._direct(i, fname, "f", env)
        return env["f"], env[f"C{i}"]

    def _copy_lines(self, kind: str, sl, tag: str, env: dict[str, Any],
                    shift: dict[int, int] | None = None) -> list[str]:  # fmt: skip
        """Copy one kind of instance inputs from the buffers: runs of consecutive same-kind
        sources by one memmove, others (conversions, strings, values shifted back along
        their slope: ``shift``, position -> slope slot, cosim.derivatives) by index."""
        ex = self.execution
        src = sl.src
        shift = shift or {}
        if shift:
            env["D_der"] = np.ctypeslib.as_ctypes(self.derivatives.der)
            env.setdefault("B_Real", np.ctypeslib.as_ctypes(ex.buf["Real"]))
        lines, j = [], 0
        while j < len(src):
            sk, slot, conv = src[j]
            if j in shift:
                lines.append(f"val{tag}[{j}] = B_Real[{slot}] - hk * D_der[{shift[j]}]")
                j += 1
                continue
            r = j
            if kind != "String" and sk == kind and conv is None:
                while (
                    r + 1 < len(src)
                    and r + 1 not in shift
                    and src[r + 1][0] == kind
                    and src[r + 1][2] is None
                    and src[r + 1][1] == src[r][1] + 1
                ):
                    r += 1
            n = r - j + 1
            if n > 1:
                size = SIZE[kind]
                env[f"dst{tag}_{j}"] = ex.inbuf[kind].ctypes.data + size * (sl.lo + j)
                env[f"src{tag}_{j}"] = ex.buf[kind].ctypes.data + size * slot
                lines.append(f"memmove(dst{tag}_{j}, src{tag}_{j}, {size * n})  # {n} values")
            elif conv is not None:
                lines.append(f"val{tag}[{j}] = convert(B_{sk}[{slot}], {conv!r})")
            else:
                lines.append(f"val{tag}[{j}] = B_{sk}[{slot}]")
            j = r + 1
        return lines

    def _inputs_op(self):
        """Write the input-file values at communication point k into their buffer slots."""
        ex = self.execution
        src = self.system.inputs
        tables = src.tables  # kind -> (N + 1) x columns of that kind, in slot order
        lo, hi = ex.source_lo, ex.source_hi
        parts = [(ex.buf[K], lo[K], hi[K], tables[K]) for K in KINDS if hi[K] > lo[K]]

        def op(k: int) -> None:
            for buf, a, b, table in parts:
                buf[a:b] = table[k]

        return op

    def _group_op(self, members: list[int]):
        """One macro step of an algebraic-loop group: save states, then repeat {restore, set
        inputs, step, read outputs} until the loop's outputs settle."""
        ex, sim, sys = self.execution, self.system.config.simulation, self.system
        comps = [ex.components[i] for i in members]
        d = sys.instances[members[0]].decimation
        N, h, exact, stop = self.N, self.h, self.exact, sim.stop
        h_last = self.h_last
        loops = [lp for lp in sys.graph.loops if set(lp.instances) <= set(members)]
        desc = "; ".join(lp.describe(sys.names) for lp in loops)
        watched: dict[str, list[int]] = {}
        for lp in loops:
            for i, y in lp.cycle:
                if (i, y) in ex.pos:
                    kind, slot = ex.pos[(i, y)]
                    if kind != "String" and slot not in watched.setdefault(kind, []):
                        watched[kind].append(slot)
        idx = [(ex.buf[k], np.array(sorted(v), dtype=np.intp)) for k, v in watched.items()]
        tol, maxit = sim.loop_tolerance, sim.loop_max_iterations
        counts = self.loop_iterations

        def values() -> np.ndarray:
            return (
                np.concatenate([np.take(b, ix).astype(float) for b, ix in idx])
                if idx
                else np.zeros(0)
            )

        def op(k: int, t: float) -> None:
            if k % d:
                return
            if d == 1:
                hk = h if k + 1 < N else h_last
            elif exact:
                hk = d * h if k + d <= N else (N - k) * h
            else:
                hk = d * h if k + d < N else stop - t
            states = [c.get_state() for c in comps]
            try:
                change = float("inf")
                prev = None
                for it in range(maxit):
                    if it:
                        for c, s in zip(comps, states, strict=True):
                            c.set_state(s)
                        for i in members:
                            counts[i] += 1
                    for i in members:
                        ex.set_inputs(i, t)
                        st = ex.components[i].do_step(t, hk, 0)
                        if st:
                            ex.fail(st, i, "fmi2DoStep (loop iteration)", t, hk)
                        ex.get_outputs(i, t)
                    cur = values()
                    if it:
                        rel = np.abs(cur - prev) / (1.0 + np.abs(cur))
                        change = float(np.max(rel, initial=0.0))
                        if change <= tol:
                            return
                    prev = cur
                raise SimulationError(
                    f"algebraic loop {desc}: no convergence in {maxit} iterations at "
                    f"t = {t:.12g} s (last relative change {change:.3g}, tolerance {tol:g})"
                )
            finally:
                for c, s in zip(comps, states, strict=True):
                    c.free_state(s)

        return op

    # ---- running -----------------------------------------------------------------------------
    def run(self) -> RunResult:
        """Initialise, step to the stop time, finish. Never raises for a failed run: the
        error (any exception, wrapped in SimulationError) is in ``RunResult.error`` and the
        samples recorded before it are kept. An instance asking to terminate ends the run
        normally at its last successful time (``RunResult.terminated``).

        Blocks of macro steps run in C (:mod:`cosim.engine.kernel`) when the system allows it, else
        in the compiled Python loop; :attr:`stepping` says which ran. A stop requested by a
        signal (:mod:`cosim.engine.signals`) ends the run at the next macro-step boundary as a
        failure (``RunInterruptedError``).

        Returns
        -------
        result : RunResult
            The recorded samples, the summary, and the error if the run failed.
        """
        sim = self.system.config.simulation
        start, stop, h, N = sim.start, sim.stop, self.h, self.N
        ex, obs = self.execution, self.observers
        samplers = [o for o in obs if _samples(o)]
        progress_every = max(1, N // 200)
        error: SimulationError | None = None
        terminated: dict[str, Any] | None = None
        k, t = 0, start
        compiled = False  # the first row is recorded: the loops' rows count from it
        progress = self.progress
        self.summary.loop_iterations = self.loop_iterations
        self.summary.warnings = ex.warnings
        try:
            for o in obs:
                o.started(self.system, ex)
            if ex.source_pos:
                self._inputs_op()(0)
            if progress is not None:
                progress.enter("initialising")
            ex.start()
            if self.derivatives:
                self.exchange_initial_derivatives(start, sim.algorithm)
            actions = self.schedule(sim.algorithm)
            loop = self.compile(actions)
            plan = kernel.plan_for(self, actions)
            self.stepping = "python" if plan is None else "kernel"
            for o in samplers:
                o.sampled(0, start)
            compiled = True
            if progress is not None:
                progress.enter("stepping")
            if plan is not None:  # blocks of macro steps in C (cosim.engine.kernel), same results
                try:
                    plan.run(samplers, obs, progress_every, between=STOP.check)
                finally:
                    k = plan.k
            else:
                last = N - 1
                for k0 in range(0, last, progress_every):
                    k1 = min(k0 + progress_every, last)
                    loop(k0, k1, h)
                    if k1 % progress_every == 0:
                        for o in obs:
                            o.progressed(k1, start + k1 * h)
                loop(last, N, self.h_last)
            ex.keep_fenv()
            if progress is not None:
                progress.step(N)
            for o in obs:
                o.progressed(N, stop)
            k, t = N, stop
        except Terminated as e:
            k = getattr(e, "macro_step", k)
            terminated = {"instance": e.name, "time": e.end, "macro_step": k}
            log.info("%s", e)
            t = e.end
        except SimulationError as e:
            k = getattr(e, "macro_step", k)
            t = start + k * h
            error = e
            log.info("run failed: %s", e)
        except Exception as e:  # a bug or a broken FMU wrapper: still keep the results
            k = getattr(e, "macro_step", k)
            t = start + k * h
            log.debug("unexpected error", exc_info=True)
            error = SimulationError(
                f"unexpected {type(e).__name__} in macro step {k} (t = {t:.12g} s): {e}"
            )
            error.__cause__ = e
        finally:
            ex.keep_fenv()
            if progress is not None:
                progress.enter("finishing")
            if compiled:
                self._set_rows(k)
            if terminated is not None and self.recorder.last_time() < t:
                try:  # the point where it ended: sampled now
                    for o in samplers:
                        o.sampled(k, t)
                except SimulationError as e2:
                    error = e2
            ex.stop()
            self.summary.terminated = terminated
            for o in obs:
                try:
                    o.finished(k, t, error)
                except Exception as e:  # an observer must not hide the run's result
                    log.warning("observer %s failed: %s", type(o).__name__, e)
        rec = self.recorder
        return RunResult(
            rec.names,
            rec.units,
            rec.times,
            rec.data,
            self.summary.info,
            error,
            [str(w) for w in self.system.warnings],
            rec.types,
            rec.text,
            terminated,
        )

    def _set_rows(self, k: int) -> None:
        """After ``k`` completed macro steps: the rows the compiled loop wrote, and their times
        (row j at macro step j * every; the last step's row, if not a multiple, at stop)."""
        times = row_times(k, self.system)
        self.recorder.set_rows(len(times), times)


def _samples(o: Observer) -> bool:
    return type(o).sampled is not Observer.sampled


def run(
    system: System,
    components: dict[str, FmiInstance] | None = None,
    observers: list[Observer] | None = None,
) -> RunResult:
    """Run ``system`` once (see :class:`Master`).

    Parameters
    ----------
    system : System
        The validated system.
    components : dict of str to cosim.fmi.components.FmiInstance, optional
        Components by instance name used instead of their FMUs (mocks).
    observers : list of Observer, optional
        Further observers of the run.

    Returns
    -------
    result : RunResult
        What the run produced (it never raises for a failed run).
    """
    return Master(system, components, observers).run()
