"""FMI 3.0 co-simulation FMUs in the master: their variables as scalar ports, and live instances.

The master moves values through typed buffers of a few kinds (:data:`cosim.fmi.components.KINDS`);
an FMI 3.0 variable travels in the kind that holds every value of its type exactly:

=============================================  ================================================
FMI 3.0 type                                   buffer kind
=============================================  ================================================
Float64, Float32                               Real (float64; a Float32 is widened exactly and
                                               rounded to nearest when it is set)
Int8, UInt8, Int16, UInt16, Int32,             Integer (int32; Enumeration values must fit
Enumeration                                    32 bits)
UInt32, Int64                                  Int64 (int64)
UInt64                                         UInt64 (uint64)
Boolean                                        Boolean (0 / 1)
String                                         String
Binary                                         String, as lower-case hex text (``"00ff"``)
=============================================  ================================================

**Arrays.** An array variable ``y`` of n elements becomes the ports ``y[1]`` .. ``y[n]``
(1-based, the names FMI 2.0 vectors use); a 2-D array ``A`` becomes ``A[i,j]``, row-major.
Dimensions given by a structural parameter take its start value. Each element port gets its own
*element number* as ``Port.vr`` (its index in the instance's element table) and the FMU's value
reference, element index and element count in ``Port.ref``; an instance reads and writes whole
array variables and scatters or gathers the elements (an array input driven in part keeps its
other elements: they are read before it is set).

**Semantics.** Co-simulation without event mode (``eventModeUsed = false``) and without early
return (``earlyReturnAllowed = false``: an FMU that returns early anyway fails the step with a
message). ``terminateSimulation`` from ``fmi3DoStep`` ends the run normally at the FMU's
``lastSuccessfulTime``, as fmi2Discard with fmi2Terminated does for FMI 2.0. FMUs with clocks
(Clock variables or clocked variables) are refused by :func:`unsupported`. There is no
``fmi2SetupExperiment`` in FMI 3.0: start and stop go to ``fmi3EnterInitializationMode``.

Not supported: clocks, event mode, early return, Scheduled Execution and Model Exchange FMUs,
intermediate updates, changing a structural parameter (configuration mode), arrays of String
or Binary in connections to FMI 2.0 vectors of another type.

**The kernel.** The compiled stepping kernel (:mod:`cosim.engine.kernel`) calls ``fmi3DoStep`` and
the getters and setters itself where the FMU's C values are the buffer's: Float64, Int32, Int64
and UInt64 variables read or set whole (:meth:`Fmu3Component.kernel_access`). Other types
(which need a conversion), array variables read or set in part, and String or Binary values
step in Python (the same results).

Examples
--------
Element names of an array of shape (2, 3), row-major:

>>> from cosim.fmi.fmi3 import element_names
>>> element_names("A", (2, 3))
['A[1,1]', 'A[1,2]', 'A[1,3]', 'A[2,1]', 'A[2,2]', 'A[2,3]']
>>> element_names("y", (2,)), element_names("k", ())
(['y[1]', 'y[2]'], ['k'])
"""

from __future__ import annotations

import ctypes
import itertools
import logging
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cosim.fmi.components import (
    ComponentInfo,
    FmiInstance,
    Port,
    _bound,
    model_description_tables,
    status_name,
)

log = logging.getLogger("cosim")

#: the FMI 3.0 variable types the master moves, and the ctypes type of their C values
C_TYPES: dict[str, Any] = {
    "Float32": ctypes.c_float,
    "Float64": ctypes.c_double,
    "Int8": ctypes.c_int8,
    "UInt8": ctypes.c_uint8,
    "Int16": ctypes.c_int16,
    "UInt16": ctypes.c_uint16,
    "Int32": ctypes.c_int32,
    "UInt32": ctypes.c_uint32,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
    "Boolean": ctypes.c_bool,
    "Enumeration": ctypes.c_int64,
    "String": ctypes.c_char_p,
}
#: the fmi3Get/Set function suffix of each type (an Enumeration is read as Int64)
ACCESSOR = {t: ("Int64" if t == "Enumeration" else t) for t in C_TYPES} | {"Binary": "Binary"}
FMI3_TYPES = tuple(ACCESSOR)


def element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """The port names of an array variable's elements, row-major, 1-based.

    Parameters
    ----------
    name : str
        The variable's name.
    shape : tuple of int
        Its dimensions; ``()`` for a scalar.

    Returns
    -------
    names : list of str
        ``[name]`` for a scalar, ``name[i]`` for 1-D, ``name[i,j,...]`` otherwise.
    """
    if not shape:
        return [name]
    return [
        f"{name}[{','.join(str(i + 1) for i in idx)}]"
        for idx in itertools.product(*[range(n) for n in shape])
    ]


def _starts(v: Any, count: int) -> list[Any]:
    """A variable's start value(s) as Python values, one per element (None if not given)."""
    if v.start is None:
        return [None] * count
    text = str(v.start)
    if v.type == "String":
        return [text] * count
    if v.type == "Binary":
        return [text.lower()] * count
    parts = text.split()
    if v.type == "Boolean":
        vals: list[Any] = [p in ("true", "1") for p in parts]
    elif v.type.startswith("Float"):
        vals = [float(p) for p in parts]
    else:
        vals = [int(p) for p in parts]
    if len(vals) == 1 and count > 1:
        vals = vals * count
    return vals if len(vals) == count else [None] * count


def unsupported(md: Any) -> str | None:
    """Why an FMI 3.0 model description cannot run in the master, or None.

    Parameters
    ----------
    md : fmpy.model_description.ModelDescription
        An ``fmpy.read_model_description`` result with ``fmiVersion`` 3.0.

    Returns
    -------
    reason : str or None
        The reason (no co-simulation interface, clocks), naming the variables; None when it
        can run.
    """
    if md.coSimulation is None:
        kinds = [k for k in ("modelExchange", "scheduledExecution") if getattr(md, k, None)]
        return (
            "it has no CoSimulation interface "
            f"({' and '.join(kinds) or 'none'} only); robocosim runs co-simulation FMUs"
        )
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    clocked = [v.name for v in md.modelVariables if v.clocks]
    if clocks or clocked:
        names = ", ".join((clocks + clocked)[:5])
        return (
            f"it uses clocks ({names}); robocosim runs FMI 3.0 co-simulation without clocks "
            "and event mode"
        )
    return None


def info_from_fmi3(md: Any) -> ComponentInfo:
    """The static description of an FMI 3.0 co-simulation FMU, arrays as element ports.

    Parameters
    ----------
    md : fmpy.model_description.ModelDescription
        An ``fmpy.read_model_description`` result (FMI 3.0, co-simulation, no clocks:
        :func:`unsupported` is None).

    Returns
    -------
    info : ComponentInfo
        ``fmi_version`` "3.0"; one Port per scalar and per array element (module docstring);
        ``arrays`` maps each array variable to its element names; dependencies per element
        port (an output element depends on every element of the inputs its variable depends
        on).
    """
    variables: dict[str, Port] = {}
    arrays: dict[str, list[str]] = {}
    of_variable: dict[str, list[str]] = {}
    number = 0
    for v in md.modelVariables:
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        shape = tuple(int(n) for n in (v.shape or ()))
        names = element_names(v.name, shape)
        starts = _starts(v, len(names))
        for k, (name, start) in enumerate(zip(names, starts, strict=True)):
            variables[name] = Port(
                name=name,
                vr=number,
                type=v.type,
                causality=v.causality or "local",
                variability=v.variability or "continuous",
                unit=unit,
                start=start,
                declared_type=v.declaredType.name if v.declaredType is not None else None,
                min=_bound(v, "min"),
                max=_bound(v, "max"),
                ref=(int(v.valueReference), k, len(names)),
            )
            number += 1
        of_variable[v.name] = names
        if shape:
            arrays[v.name] = names
    enums, units, experiment = model_description_tables(md)
    deps: dict[str, list[str] | None] = {}
    for u in md.outputs:
        inputs = None
        if u.dependencies is not None:
            inputs = [n for d in u.dependencies for n in of_variable.get(d.name, [d.name])]
        for name in of_variable[u.variable.name]:
            deps[name] = inputs
    cs = md.coSimulation
    return ComponentInfo(
        model_name=md.modelName,
        variables=variables,
        dependencies=deps,
        can_get_set_state=bool(cs.canGetAndSetFMUstate),
        guid=md.instantiationToken or "",
        model_identifier=cs.modelIdentifier,
        variable_step=bool(cs.canHandleVariableCommunicationStepSize),
        only_one_per_process=bool(cs.canBeInstantiatedOnlyOncePerProcess),
        default_experiment=experiment,
        enumerations=enums,
        units=units,
        fmi_version="3.0",
        arrays=arrays,
    )


class StepFlags(ctypes.Structure):
    """The out-arguments of ``fmi3DoStep`` (C ``rk_flags`` of ``cosim/common/kernel.c``):
    ``event`` (eventHandlingNeeded), ``terminate`` (terminateSimulation), ``early``
    (earlyReturn) and ``last`` (lastSuccessfulTime [s])."""

    _fields_ = [
        ("event", ctypes.c_bool),
        ("terminate", ctypes.c_bool),
        ("early", ctypes.c_bool),
        ("last", ctypes.c_double),
    ]


class _Access:
    """One fmi3Get/Set call for the elements of one type in a get/set of a buffer kind.

    ``vrs``: the FMU's value references (each array variable once), ``scratch``: the C array
    of all their elements, ``pick``: per element of the master's call its index in
    ``scratch``, ``pos``: its position in the master's values.
    """

    def __init__(self, typ: str, refs: list[tuple[int, int, int]], pos: list[int]):
        self.type = typ
        order: list[int] = []
        first: dict[int, int] = {}
        count = 0
        for vr, _k, n in refs:
            if vr not in first:
                first[vr] = count
                order.append(vr)
                count += n
        self.vrs = (ctypes.c_uint * len(order))(*order)
        self.nvr = len(order)
        self.n = count
        self.pick = np.array([first[vr] + k for vr, k, _n in refs], dtype=np.intp)
        self.pos = np.array(pos, dtype=np.intp)
        #: some array variable is not covered whole: read it before setting it
        self.partial = len(set(self.pick.tolist())) < count
        if typ == "Binary":
            self.sizes = (ctypes.c_size_t * count)()
            self.scratch = (ctypes.POINTER(ctypes.c_uint8) * count)()
            self.array = None
        elif typ == "String":
            self.scratch = (ctypes.c_char_p * count)()
            self.array = None
        else:
            self.scratch = (C_TYPES[typ] * count)()
            self.array = np.ctypeslib.as_array(self.scratch)


class Fmu3Component(FmiInstance):
    """An FMI 3.0 co-simulation FMU instance through fmpy's ``FMU3Slave``.

    It offers the master's calls on buffer kinds (:class:`cosim.fmi.components.FmiInstance`),
    each one or more ``fmi3Get<Type>`` / ``fmi3Set<Type>`` calls of whole variables (see the
    module docstring); ``c_function`` is None, so the master calls these Python methods.
    The FMU's log messages are captured in ``log_lines`` (the last 200; warnings and worse also
    go to the ``cosim`` logger).

    Parameters
    ----------
    name : str
        Instance name.
    info : ComponentInfo
        The FMU's static description (:func:`info_from_fmi3`).
    unzip_dir : str or pathlib.Path
        The extracted FMU (shared between instances).
    fmu_path : pathlib.Path
        The ``.fmu`` file (for messages).
    """

    def __init__(self, name: str, info: ComponentInfo, unzip_dir: str | Path, fmu_path: Path):
        from fmpy.fmi3 import FMU3Slave

        self.name = name
        self.info = info
        self.fmu_path = fmu_path
        self.log_lines = deque(maxlen=200)
        self.errors_logged = 0
        self._slave = FMU3Slave(
            guid=info.guid,
            unzipDirectory=str(unzip_dir),
            modelIdentifier=info.model_identifier,
            instanceName=name,
        )
        self._by_number = {p.vr: p for p in info.variables.values()}
        self._plans: dict[tuple[int, str], list[_Access]] = {}
        self._instantiated = False
        self.instantiate_null = False  # True when fmi3InstantiateCoSimulation returned NULL
        self._start, self._stop = 0.0, 0.0
        self._flags = StepFlags()  # fmi3DoStep's out-arguments (the kernel writes them too)
        base = ctypes.addressof(self._flags)
        self._flag_pointers = tuple(
            ctypes.cast(base + getattr(StepFlags, name).offset, ctypes.POINTER(ctype))
            for name, ctype in StepFlags._fields_
        )
        self._keep: list[Any] = []
        for kind in ("Real", "Integer", "Boolean", "String", "Int64", "UInt64"):
            setattr(self, f"get_{kind.lower()}", self._getter(kind))
            setattr(self, f"set_{kind.lower()}", self._setter(kind))

    # ---- log -----------------------------------------------------------------------------
    def _logger(self, env, status, category, message) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        line = f"[{status_name(status).replace('fmi2', 'fmi3')}] {cat}: {text}"
        self.log_lines.append(line)
        if status >= 3:
            self.errors_logged += 1
        if status >= 1:
            log.warning("%s: %s", self.name, line)

    def _raw(self, fname: str) -> Any:
        return getattr(self._slave.dll, fname)

    # ---- lifecycle -----------------------------------------------------------------------
    def instantiate(self) -> int:
        try:
            self._slave.instantiate(
                loggingOn=True,
                eventModeUsed=False,
                earlyReturnAllowed=False,
                logMessage=self._logger,
            )
        except Exception:
            self.instantiate_null = not self._slave.component
            return 3
        self._instantiated = True
        self._inst = self._slave.component
        self._do_step = self._raw("fmi3DoStep")
        return 0

    def setup_experiment(self, start: float, stop: float) -> int:
        self._start, self._stop = start, stop  # FMI 3.0 takes them at initialization
        return 0

    def enter_initialization_mode(self) -> int:
        return self._raw("fmi3EnterInitializationMode")(
            self._inst, False, 0.0, self._start, True, self._stop
        )

    def exit_initialization_mode(self) -> int:
        return self._raw("fmi3ExitInitializationMode")(self._inst)

    def terminate(self) -> int:
        return self._raw("fmi3Terminate")(self._inst)

    def free(self) -> None:
        if self._instantiated:
            self._instantiated = False
            self._slave.freeInstance()

    def do_step(self, t: float, h: float, no_set_prior: int) -> int:
        """``fmi3DoStep``; a termination request is returned as 2 (fmi2Discard) with
        :meth:`terminated` true, an early return as 3 (error, logged).

        Parameters
        ----------
        t : float
            The communication point [s].
        h : float
            The step size [s].
        no_set_prior : int
            ``noSetFMUStatePriorToCurrentPoint``.

        Returns
        -------
        status : int
            The FMI status (2 for a termination request).
        """
        f = self._flags
        st = self._do_step(self._inst, t, h, bool(no_set_prior), *self._flag_pointers)
        if st <= 2 and f.terminate:
            return 2
        if st <= 1 and f.early:
            return 3
        return st

    def step_failed(self, status: int) -> None:
        """Say in the log why a step returned ``status`` when the FMU did not: an early return
        it was not allowed (called by the master before it reports the failure).

        Parameters
        ----------
        status : int
            The status :meth:`do_step` (or the kernel) reported.
        """
        if status == 3 and self._flags.early:
            self._logger(None, 3, b"robocosim", b"fmi3DoStep returned early (earlyReturn = "
                         b"true) although the instance was created with earlyReturnAllowed = "
                         b"false")  # fmt: skip

    def terminated(self) -> bool:
        return bool(self._flags.terminate)

    def last_successful_time(self) -> float | None:
        return float(self._flags.last) if self._flags.terminate else None

    # ---- the stepping kernel (cosim.engine.kernel) ----------------------------------------------
    def kernel_handle(self) -> tuple[int, dict[str, int]] | None:
        """The instance handle and ``{"fmi2DoStep": address of fmi3DoStep}`` for the kernel.

        Returns
        -------
        functions : tuple of (int, dict of str to int) or None
            None before instantiation.
        """
        if not self._instantiated:
            return None
        address = ctypes.cast(self._do_step, ctypes.c_void_p).value
        return ctypes.cast(self._inst, ctypes.c_void_p).value, {"fmi2DoStep": address}

    def kernel_flags(self) -> int:
        """The address of the :class:`StepFlags` that fmi3DoStep fills (for the kernel).

        Returns
        -------
        address : int
            ``ctypes.addressof`` of this instance's flags.
        """
        return ctypes.addressof(self._flags)

    def kernel_access(self, numbers: list[int], setting: bool) -> tuple[int, Any, int] | None:
        """The one fmi3Get/Set call that moves the element ports ``numbers`` straight between
        the FMU and the master's buffer, or None when the kernel cannot make it.

        It can when every port is of a type whose C values are the buffer's (Float64, Int32,
        Int64, UInt64) and of one type, and the ports are whole variables with their elements
        in order (so no scatter, gather or conversion is needed).

        Parameters
        ----------
        numbers : list of int
            The element numbers (``Port.vr``) in the master's slot order.
        setting : bool
            True for fmi3Set<Type>, False for fmi3Get<Type>.

        Returns
        -------
        access : tuple of (int, ctypes array, int) or None
            The function's address, the FMU's value references and their count.
        """
        ports = [self._by_number[k] for k in numbers]
        types = {p.type for p in ports}
        if len(types) != 1 or (typ := types.pop()) not in ("Float64", "Int32", "Int64", "UInt64"):
            return None
        vrs: list[int] = []
        j = 0
        while j < len(ports):
            vr, k, n = ports[j].ref
            if (
                k != 0
                or vr in vrs
                or [p.ref for p in ports[j : j + n]] != [(vr, e, n) for e in range(n)]
            ):
                return None
            vrs.append(vr)
            j += n
        fn = self._raw(f"fmi3{'Set' if setting else 'Get'}{typ}")
        arr = (ctypes.c_uint * len(vrs))(*vrs)
        self._keep.append(arr)
        return ctypes.cast(fn, ctypes.c_void_p).value, arr, len(vrs)

    # ---- values --------------------------------------------------------------------------
    def _plan(self, vrs: Any, n: int, kind: str) -> list[_Access]:
        key = (ctypes.addressof(vrs), kind)
        plan = self._plans.get(key)
        if plan is None or sum(len(a.pos) for a in plan) != n:
            ports = [self._by_number[vrs[j]] for j in range(n)]
            by_type: dict[str, tuple[list, list]] = {}
            for j, p in enumerate(ports):
                refs, pos = by_type.setdefault(ACCESSOR[p.type], ([], []))
                refs.append(p.ref)
                pos.append(j)
            plan = [_Access(t, refs, pos) for t, (refs, pos) in by_type.items()]
            self._plans[key] = plan
            self._keep.append(vrs)  # the address stays this array's
        return plan

    def _read(self, a: _Access) -> int:
        if a.type == "Binary":
            return self._raw("fmi3GetBinary")(self._inst, a.vrs, a.nvr, a.sizes, a.scratch, a.n)
        return self._raw(f"fmi3Get{a.type}")(self._inst, a.vrs, a.nvr, a.scratch, a.n)

    def _getter(self, kind: str) -> Callable[[Any, int, Any], int]:
        text = kind == "String"

        def get(vrs: Any, n: int, values: Any) -> int:
            worst = 0
            out = None if text else np.ctypeslib.as_array(values, shape=(n,))
            for a in self._plan(vrs, n, kind):
                st = self._read(a)
                if st > 1:
                    return st
                worst = max(worst, st)
                if a.type == "Binary":
                    for p, k in zip(a.pos, a.pick, strict=True):
                        values[p] = ctypes.string_at(a.scratch[k], a.sizes[k]).hex().encode()
                elif text:
                    for p, k in zip(a.pos, a.pick, strict=True):
                        values[p] = a.scratch[k]
                else:
                    out[a.pos] = a.array[a.pick]
            return worst

        return get

    def _setter(self, kind: str) -> Callable[[Any, int, Any], int]:
        text = kind == "String"

        def set_(vrs: Any, n: int, values: Any) -> int:
            worst = 0
            src = None if text else np.ctypeslib.as_array(values, shape=(n,))
            for a in self._plan(vrs, n, kind):
                if a.partial and (st := self._read(a)) > 1:
                    return st
                if a.type == "Binary":
                    keep = []
                    for p, k in zip(a.pos, a.pick, strict=True):
                        blob = bytes.fromhex((values[p] or b"").decode())
                        buf = (ctypes.c_uint8 * max(1, len(blob))).from_buffer_copy(
                            blob.ljust(1, b"\0")
                        )
                        keep.append(buf)
                        a.scratch[k] = ctypes.cast(buf, ctypes.POINTER(ctypes.c_uint8))
                        a.sizes[k] = len(blob)
                    st = self._raw("fmi3SetBinary")(
                        self._inst, a.vrs, a.nvr, a.sizes, a.scratch, a.n
                    )
                else:
                    if text:
                        for p, k in zip(a.pos, a.pick, strict=True):
                            a.scratch[k] = values[p] or b""
                    elif a.type == "Boolean":
                        a.array[a.pick] = src[a.pos] != 0
                    else:
                        a.array[a.pick] = src[a.pos].astype(a.array.dtype, casting="unsafe")
                    st = self._raw(f"fmi3Set{a.type}")(self._inst, a.vrs, a.nvr, a.scratch, a.n)
                if st > 1:
                    return st
                worst = max(worst, st)
            return worst

        return set_

    def set_value(self, port: Port, value: Any) -> int:
        kind = port.kind
        vrs = (ctypes.c_uint * 1)(port.vr)
        if kind == "String":
            text = value if isinstance(value, str) else str(value)
            buf: Any = (ctypes.c_char_p * 1)(text.encode("utf-8"))
        else:
            from cosim.fmi.buffers import CTYPE

            buf = (CTYPE[kind] * 1)(value if kind != "Real" else float(value))
        st = self.setter(kind)(vrs, 1, buf)
        self._plans.pop((ctypes.addressof(vrs), kind), None)
        return st

    # ---- FMU state -----------------------------------------------------------------------
    def get_state(self) -> Any:
        state = ctypes.c_void_p()
        st = self._raw("fmi3GetFMUState")(self._inst, ctypes.byref(state))
        if st > 1:
            raise RuntimeError(f"fmi3GetFMUState returned {status_name(st)}")
        return state

    def set_state(self, state: Any) -> int:
        return self._raw("fmi3SetFMUState")(self._inst, state)

    def free_state(self, state: Any) -> None:
        self._raw("fmi3FreeFMUState")(self._inst, ctypes.byref(state))
