"""What the master needs to know about, and do with, one co-simulation component.

:class:`ComponentInfo` is the static description (from an FMU's modelDescription.xml, or from a
mock); :class:`FmiInstance` is a live instance with the FMI 2.0 co-simulation calls the master
makes (:class:`FmuComponent` an FMU through fmpy, :class:`cosim.engine.mock.MockComponent` Python
callables). Status codes are FMI's: 0 ok, 1 warning, 2 discard, 3 error, 4 fatal, 5 pending.

The hot-path calls take ctypes arrays: ``get_real(vrs, n, values)`` / ``set_real(vrs, n, values)``
(and the same for ``integer`` (also Enumeration), ``boolean`` (fmi2Boolean, a C int) and
``string`` (``char*`` arrays)) and ``do_step(t, h, no_set_prior)``; each returns the status.
:class:`FmuComponent` binds them straight to the FMU's C functions (no per-call conversion), so
the master's own cost stays small.

Examples
--------
>>> from cosim.fmi.components import Port, status_name
>>> status_name(2), status_name(9)
('fmi2Discard', 'illegal status 9')
>>> Port("q[1]", vr=0, type="Enumeration").kind
'Integer'
"""

from __future__ import annotations

import ctypes
import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

log = logging.getLogger("cosim")

STATUS = ("fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error", "fmi2Fatal", "fmi2Pending")
#: FMI 2.0 types, then the FMI 3.0 types (:mod:`cosim.fmi.fmi3`)
TYPES = (
    "Real", "Integer", "Boolean", "String", "Enumeration",
    "Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
    "UInt64", "Binary",
)  # fmt: skip
#: The value buffer an FMI type travels in: the kind that holds each of its values exactly
#: (Enumeration values are fmi2Integer; an FMI 3.0 Binary travels as hex text).
KIND = {
    "Real": "Real",
    "Integer": "Integer",
    "Enumeration": "Integer",
    "Boolean": "Boolean",
    "String": "String",
    "Float64": "Real",
    "Float32": "Real",
    "Int8": "Integer",
    "UInt8": "Integer",
    "Int16": "Integer",
    "UInt16": "Integer",
    "Int32": "Integer",
    "UInt32": "Int64",
    "Int64": "Int64",
    "UInt64": "UInt64",
    "Binary": "String",
}
KINDS = ("Real", "Integer", "Boolean", "String", "Int64", "UInt64")
#: the kinds of numbers (every kind but String)
NUMERIC_KINDS = ("Real", "Integer", "Boolean", "Int64", "UInt64")
#: the range of each FMI integer type (a converted value is wrapped into it, as a C cast)
INT_RANGE = {
    "Integer": (-(2**31), 2**31 - 1),
    "Enumeration": (-(2**31), 2**31 - 1),
    "Int8": (-(2**7), 2**7 - 1),
    "UInt8": (0, 2**8 - 1),
    "Int16": (-(2**15), 2**15 - 1),
    "UInt16": (0, 2**16 - 1),
    "Int32": (-(2**31), 2**31 - 1),
    "UInt32": (0, 2**32 - 1),
    "Int64": (-(2**63), 2**63 - 1),
    "UInt64": (0, 2**64 - 1),
}
#: FMI 3.0 types that are the FMI 2.0 type of the same C values (connected without conversion)
SAME_AS = {"Float64": "Real", "Int32": "Integer"}


def same_type(a: str, b: str) -> bool:
    """Whether FMI types ``a`` and ``b`` are the same values (``Real`` is ``Float64``).

    Parameters
    ----------
    a, b : str
        FMI type names (:data:`TYPES`).

    Returns
    -------
    same : bool
        True for equal names and for an FMI 3.0 type and its FMI 2.0 twin.

    Examples
    --------
    >>> same_type("Real", "Float64"), same_type("Float32", "Float64")
    (True, False)
    """
    return SAME_AS.get(a, a) == SAME_AS.get(b, b)


FMI2_TERMINATED = 3  # fmi2StatusKind fmi2Terminated
FMI2_LAST_SUCCESSFUL_TIME = 2  # fmi2StatusKind fmi2LastSuccessfulTime


def status_name(status: int) -> str:
    """The FMI name of a status code.

    Parameters
    ----------
    status : int
        An ``fmi2Status`` value (0 .. 5).

    Returns
    -------
    name : str
        ``"fmi2OK"`` .. ``"fmi2Pending"``, or ``"illegal status <n>"`` outside that range.
    """
    return STATUS[status] if 0 <= status < len(STATUS) else f"illegal status {status}"


@dataclass(frozen=True)
class Port:
    """One scalar variable of a component, as its model description declares it.

    Parameters
    ----------
    name : str
        FMI variable name (structured: ``q[1]``).
    vr : int
        Value reference.
    type : str, optional
        One of :data:`TYPES` (default ``"Real"``).
    causality : str, optional
        FMI causality (default ``"local"``).
    variability : str, optional
        FMI variability (default ``"continuous"``).
    unit : str or None, optional
        Unit name (the declared type's when the variable has none); None if not given.
    start : object, optional
        Start value as given (None if not given).
    declared_type : str or None, optional
        Name of its ``<TypeDefinitions>`` SimpleType, if any.
    min, max : float or None, optional
        Declared bounds (Real, Integer, Enumeration); None if not given.
    ref : tuple of (int, int, int) or None, optional
        FMI 3.0 only: the FMU's value reference of the variable, the element's index in it
        (row-major) and the variable's number of elements; ``vr`` is then the element's
        number in the instance (:mod:`cosim.fmi.fmi3`). None for FMI 2.0.
    """

    name: str
    vr: int
    type: str = "Real"
    causality: str = "local"
    variability: str = "continuous"
    unit: str | None = None
    start: Any = None
    declared_type: str | None = None  # name of the <TypeDefinitions> SimpleType, if any

    @property
    def kind(self) -> str:
        """The value buffer this variable travels in (see :data:`KIND`)."""
        return KIND[self.type]

    min: float | None = None  # declared bounds (Real, Integer, Enumeration), None if not given
    max: float | None = None
    ref: tuple[int, int, int] | None = None  # FMI 3.0: (value reference, element, elements)


@dataclass
class ComponentInfo:
    """Static description of a component.

    Parameters
    ----------
    model_name : str
        FMI model name.
    variables : dict of str to Port
        Every variable by name.
    dependencies : dict, optional
        ``dependencies[output] = [inputs]``: the inputs an output depends on directly (direct
        feedthrough); ``None`` means "not declared", which FMI 2.0 says means every input.
    can_get_set_state : bool, optional
        ``canGetAndSetFMUstate`` (default False).
    guid : str, optional
        The model's GUID.
    model_identifier : str, optional
        Co-simulation ``modelIdentifier`` (the binary's name).
    variable_step : bool, optional
        ``canHandleVariableCommunicationStepSize`` (default True).
    only_one_per_process : bool, optional
        ``canBeInstantiatedOnlyOncePerProcess`` (default False).
    default_experiment : dict of str to float, optional
        DefaultExperiment: ``startTime``, ``stopTime``, ``stepSize``, ``tolerance`` (those given).
    enumerations : dict, optional
        Enumeration types of ``<TypeDefinitions>``: name -> ``[(item name, value)]``.
    units : dict, optional
        ``<UnitDefinitions>``: unit name -> BaseUnit exponents and factor/offset (those given).
    max_output_derivative_order : int, optional
        ``maxOutputDerivativeOrder``: the highest output derivative the FMU computes (default
        0, none).
    can_interpolate_inputs : bool, optional
        ``canInterpolateInputs``: the FMU takes input derivatives (default False).
    fmi_version : str, optional
        ``"2.0"`` (default) or ``"3.0"``.
    arrays : dict, optional
        FMI 3.0 array variables: name -> its element port names, row-major.
    """

    model_name: str
    variables: dict[str, Port]
    dependencies: dict[str, list[str] | None] = field(default_factory=dict)
    can_get_set_state: bool = False
    guid: str = ""
    model_identifier: str = ""
    variable_step: bool = True  # canHandleVariableCommunicationStepSize
    only_one_per_process: bool = False  # canBeInstantiatedOnlyOncePerProcess
    #: DefaultExperiment: startTime, stopTime, stepSize, tolerance (only those given)
    default_experiment: dict[str, float] = field(default_factory=dict)
    #: Enumeration types of <TypeDefinitions>: name -> [(item name, value)]
    enumerations: dict[str, list[tuple[str, int]]] = field(default_factory=dict)
    #: <UnitDefinitions>: unit name -> BaseUnit exponents and factor/offset (those given)
    units: dict[str, dict[str, float]] = field(default_factory=dict)
    max_output_derivative_order: int = 0  # maxOutputDerivativeOrder
    can_interpolate_inputs: bool = False  # canInterpolateInputs
    fmi_version: str = "2.0"
    #: FMI 3.0 array variables: name -> element port names (row-major)
    arrays: dict[str, list[str]] = field(default_factory=dict)

    def ports(self, causality: str) -> list[Port]:
        """The variables of one causality, in declaration order.

        Parameters
        ----------
        causality : str
            FMI causality (``"input"``, ``"output"``, ``"parameter"``, ...).

        Returns
        -------
        ports : list of Port
            The matching variables.
        """
        return [v for v in self.variables.values() if v.causality == causality]


def _bound(v: Any, which: str) -> float | None:
    """A variable's declared min or max (or its declared type's) as a number, else None."""
    text = getattr(v, which, None)
    if text is None and v.declaredType is not None:
        text = getattr(v.declaredType, which, None)
    try:
        return None if text is None else float(text)
    except ValueError:
        return None



def model_description_tables(md: Any) -> tuple[dict, dict, dict]:
    """The enumerations, units and default experiment of a model description (FMI 2.0 or 3.0).

    Parameters
    ----------
    md : fmpy.model_description.ModelDescription
        The model description as fmpy reads it.

    Returns
    -------
    tuple of dict
        ``enumerations`` (type name -> list of (item name, value)), ``units`` (unit name ->
        its SI base-unit exponents, ``factor`` and ``offset`` where not the default) and
        ``default_experiment`` (``startTime``, ``stopTime``, ``stepSize``, ``tolerance`` [s]
        where given).
    """
    enums = {
        t.name: [(it.name, int(it.value)) for it in t.items]
        for t in md.typeDefinitions
        if t.type == "Enumeration"
    }
    units = {}
    for u in md.unitDefinitions:
        base = u.baseUnit
        attrs = {}
        if base is not None:
            for a in ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset"):
                val = getattr(base, a, None)
                if val not in (None, 0) and not (a == "factor" and val == 1):
                    attrs[a] = val
        units[u.name] = attrs
    de = md.defaultExperiment
    experiment = {}
    if de is not None:
        for key in ("startTime", "stopTime", "stepSize", "tolerance"):
            val = getattr(de, key, None)
            if val is not None:
                experiment[key] = float(val)
    return enums, units, experiment

def info_from_model_description(md: Any) -> ComponentInfo:
    """The static description of an FMU from its model description.

    Parameters
    ----------
    md : fmpy.model_description.ModelDescription
        An ``fmpy.read_model_description`` result (FMI 2.0 co-simulation).

    Returns
    -------
    info : ComponentInfo
        Variables, direct dependencies, capabilities, default experiment, enumerations, units.
    """
    variables: dict[str, Port] = {}
    for v in md.modelVariables:
        unit = v.unit
        if unit is None and v.declaredType is not None:
            unit = getattr(v.declaredType, "unit", None)
        variables[v.name] = Port(
            name=v.name,
            vr=int(v.valueReference),
            type=v.type,
            causality=v.causality or "local",
            variability=v.variability or "continuous",
            unit=unit,
            start=v.start,
            declared_type=v.declaredType.name if v.declaredType is not None else None,
            min=_bound(v, "min"),
            max=_bound(v, "max"),
        )
    enums, units, experiment = model_description_tables(md)
    deps: dict[str, list[str] | None] = {}
    for u in md.outputs:
        deps[u.variable.name] = None if u.dependencies is None else [d.name for d in u.dependencies]
    cs = md.coSimulation
    return ComponentInfo(
        model_name=md.modelName,
        variables=variables,
        dependencies=deps,
        can_get_set_state=bool(cs is not None and cs.canGetAndSetFMUstate),
        guid=md.guid,
        model_identifier=cs.modelIdentifier if cs is not None else "",
        variable_step=bool(cs is None or cs.canHandleVariableCommunicationStepSize),
        only_one_per_process=bool(cs is not None and cs.canBeInstantiatedOnlyOncePerProcess),
        default_experiment=experiment,
        enumerations=enums,
        units=units,
        max_output_derivative_order=int(getattr(cs, "maxOutputDerivativeOrder", 0) or 0),
        can_interpolate_inputs=bool(cs is not None and cs.canInterpolateInputs),
    )


class FmiInstance:
    """A live component instance the master drives through the FMI 2.0 co-simulation calls.

    Abstract: subclasses (:class:`FmuComponent`, :class:`cosim.engine.mock.MockComponent`) implement
    the lifecycle calls, each returning an FMI status, and bind the hot-path calls
    ``do_step(t, h, no_set_prior)``, ``get_real(vrs, n, values)`` / ``set_real(...)`` and the same
    for ``integer``, ``boolean`` and ``string`` (ctypes arrays, see the module docstring).
    Attributes: ``name`` (instance name), ``info`` (:class:`ComponentInfo`), ``log_lines`` (the
    instance's last log messages) and ``errors_logged`` (messages of status error or worse).
    """

    name: str
    info: ComponentInfo
    log_lines: list[str] | deque[str]

    # lifecycle: each returns an FMI status
    def instantiate(self) -> int:
        """``fmi2Instantiate``.

        Returns
        -------
        status : int
            FMI status (3, error, when the instance cannot be created).
        """
        raise NotImplementedError

    def setup_experiment(self, start: float, stop: float) -> int:
        """``fmi2SetupExperiment`` with a start and a stop time.

        Parameters
        ----------
        start : float
            Start time [s].
        stop : float
            Stop time [s].

        Returns
        -------
        status : int
            FMI status.
        """
        raise NotImplementedError

    def enter_initialization_mode(self) -> int:
        """``fmi2EnterInitializationMode``.

        Returns
        -------
        status : int
            FMI status.
        """
        raise NotImplementedError

    def exit_initialization_mode(self) -> int:
        """``fmi2ExitInitializationMode``.

        Returns
        -------
        status : int
            FMI status.
        """
        raise NotImplementedError

    def terminate(self) -> int:
        """``fmi2Terminate``.

        Returns
        -------
        status : int
            FMI status.
        """
        raise NotImplementedError

    def free(self) -> None:
        """``fmi2FreeInstance`` (once; later calls do nothing)."""
        raise NotImplementedError

    # typed set of a start value / parameter (not on the hot path)
    def set_value(self, port: Port, value: Any) -> int:
        """Set one variable with the setter of its type (not on the hot path).

        Parameters
        ----------
        port : cosim.fmi.components.Port
            The variable.
        value : object
            The value, converted to the variable's type.

        Returns
        -------
        status : int
            FMI status.
        """
        raise NotImplementedError

    # hot path: bound callables taking ctypes arrays
    do_step: Callable[[float, float, int], int]
    get_real: Callable[[Any, int, Any], int]
    set_real: Callable[[Any, int, Any], int]
    get_integer: Callable[[Any, int, Any], int]
    set_integer: Callable[[Any, int, Any], int]
    get_boolean: Callable[[Any, int, Any], int]
    set_boolean: Callable[[Any, int, Any], int]
    get_string: Callable[[Any, int, Any], int]
    set_string: Callable[[Any, int, Any], int]
    get_int64: Callable[[Any, int, Any], int]  # the FMI 3.0 kinds (cosim.fmi.fmi3)
    set_int64: Callable[[Any, int, Any], int]
    get_uint64: Callable[[Any, int, Any], int]
    set_uint64: Callable[[Any, int, Any], int]

    def c_function(self, fname: str) -> tuple[Callable[..., int], Any] | None:
        """The FMI C function ``fname`` and the instance handle, to call it directly.

        Parameters
        ----------
        fname : str
            FMI function name (e.g. ``"fmi2DoStep"``).

        Returns
        -------
        call : tuple or None
            ``(f, handle)`` to call as ``f(handle, ...)`` (no bound-argument wrapper on the hot
            path), or None when there is no C function (a mock, or not instantiated).
        """
        return None

    def getter(self, kind: str) -> Callable[[Any, int, Any], int]:
        """The bound ``fmi2Get<kind>``.

        Parameters
        ----------
        kind : str
            One of :data:`KINDS`.

        Returns
        -------
        get : callable
            ``get(vrs, n, values) -> status``.
        """
        return getattr(self, f"get_{kind.lower()}")

    def setter(self, kind: str) -> Callable[[Any, int, Any], int]:
        """The bound ``fmi2Set<kind>``.

        Parameters
        ----------
        kind : str
            One of :data:`KINDS`.

        Returns
        -------
        set : callable
            ``set(vrs, n, values) -> status``.
        """
        return getattr(self, f"set_{kind.lower()}")

    errors_logged: int = 0  # log messages of status fmi2Error or worse

    def terminated(self) -> bool:
        """``fmi2GetBooleanStatus(fmi2Terminated)``: whether the instance asks to end.

        Returns
        -------
        terminated : bool
            True when the component asks to end the simulation.
        """
        return False

    def last_successful_time(self) -> float | None:
        """``fmi2GetRealStatus(fmi2LastSuccessfulTime)``.

        Returns
        -------
        time : float or None
            The last time the instance reached [s], None when it does not say.
        """
        return None

    # FMU state (only when info.can_get_set_state)
    def get_state(self) -> Any:
        """``fmi2GetFMUstate`` (only when ``info.can_get_set_state``).

        Returns
        -------
        state : object
            An opaque state handle for :meth:`set_state` and :meth:`free_state`.
        """
        raise NotImplementedError

    def set_state(self, state: Any) -> int:
        """``fmi2SetFMUstate``.

        Parameters
        ----------
        state : object
            A :meth:`get_state` result.

        Returns
        -------
        status : int
            FMI status.
        """
        raise NotImplementedError

    def free_state(self, state: Any) -> None:
        """``fmi2FreeFMUstate``.

        Parameters
        ----------
        state : object
            A :meth:`get_state` result, not used afterwards.
        """
        raise NotImplementedError


class FmuComponent(FmiInstance):
    """An FMI 2.0 co-simulation FMU instance through fmpy's ``FMU2Slave``.

    The FMU's log messages are captured per instance in ``log_lines`` (the last 200; warnings
    and worse also go to the ``cosim`` logger).

    Parameters
    ----------
    name : str
        Instance name.
    info : ComponentInfo
        The FMU's static description (:func:`info_from_model_description`).
    unzip_dir : str or pathlib.Path
        The extracted FMU (shared between instances).
    fmu_path : pathlib.Path
        The ``.fmu`` file (for messages).
    """

    def __init__(self, name: str, info: ComponentInfo, unzip_dir: str | Path, fmu_path: Path):
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.name = name
        self.info = info
        self.fmu_path = fmu_path
        self.log_lines = deque(maxlen=200)  # the FMU's last messages
        self.errors_logged = 0  # messages of status fmi2Error or worse
        self._slave = FMU2Slave(
            guid=info.guid,
            unzipDirectory=str(unzip_dir),
            modelIdentifier=info.model_identifier,
            instanceName=name,
        )
        cb = fmi2CallbackFunctions()
        self._log_sink = fmi2CallbackLoggerTYPE(self._logger)
        cb.logger = self._log_sink
        from cosim.common.clib import formatting_logger

        formatting = formatting_logger(self._log_sink)
        if formatting is not None:
            fn, self._log_env = formatting
            cb.logger = ctypes.cast(fn, fmi2CallbackLoggerTYPE)
            cb.componentEnvironment = ctypes.addressof(self._log_env)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb  # keep alive while the FMU lives
        self._instantiated = False
        self.instantiate_null = False  # True when fmi2Instantiate returned NULL

    def _logger(self, env, instance, status, category, message) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        line = f"[{status_name(status)}] {cat}: {text}"
        self.log_lines.append(line)
        if status >= 3:
            self.errors_logged += 1
        if status >= 1:
            log.warning("%s: %s", self.name, line)

    def _raw(self, fname: str) -> Any:
        return getattr(self._slave.dll, fname)

    def c_function(self, fname: str) -> tuple[Callable[..., int], Any] | None:
        return (self._raw(fname), self._slave.component) if self._instantiated else None

    def instantiate(self) -> int:
        s = self._slave
        try:
            s.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception:
            self.instantiate_null = s.component is None  # fmi2Instantiate returned NULL
            return 3
        self._instantiated = True
        c = s.component
        self.do_step = partial(self._raw("fmi2DoStep"), c)
        for kind in ("Real", "Integer", "Boolean", "String"):
            setattr(self, f"get_{kind.lower()}", partial(self._raw(f"fmi2Get{kind}"), c))
            setattr(self, f"set_{kind.lower()}", partial(self._raw(f"fmi2Set{kind}"), c))
        return 0

    def terminated(self) -> bool:
        value = ctypes.c_int(0)
        try:
            st = self._raw("fmi2GetBooleanStatus")(
                self._slave.component, FMI2_TERMINATED, ctypes.byref(value)
            )
        except Exception:  # an FMU without the function (or a broken one): no request
            return False
        return st == 0 and bool(value.value)

    def last_successful_time(self) -> float | None:
        value = ctypes.c_double(0.0)
        try:
            st = self._raw("fmi2GetRealStatus")(
                self._slave.component, FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(value)
            )
        except Exception:
            return None
        return float(value.value) if st == 0 else None

    def setup_experiment(self, start: float, stop: float) -> int:
        return self._raw("fmi2SetupExperiment")(self._slave.component, 0, 0.0, start, 1, stop)

    def enter_initialization_mode(self) -> int:
        return self._raw("fmi2EnterInitializationMode")(self._slave.component)

    def exit_initialization_mode(self) -> int:
        return self._raw("fmi2ExitInitializationMode")(self._slave.component)

    def terminate(self) -> int:
        return self._raw("fmi2Terminate")(self._slave.component)

    def free(self) -> None:
        if self._instantiated:
            self._instantiated = False
            self._slave.freeInstance()

    def set_value(self, port: Port, value: Any) -> int:
        c = self._slave.component
        vr = (ctypes.c_uint * 1)(port.vr)
        if port.type == "Real":
            return self._raw("fmi2SetReal")(c, vr, 1, (ctypes.c_double * 1)(float(value)))
        if port.type in ("Integer", "Enumeration"):
            return self._raw("fmi2SetInteger")(c, vr, 1, (ctypes.c_int * 1)(int(value)))
        if port.type == "Boolean":
            return self._raw("fmi2SetBoolean")(c, vr, 1, (ctypes.c_int * 1)(int(bool(value))))
        buf = (ctypes.c_char_p * 1)(str(value).encode("utf-8"))
        return self._raw("fmi2SetString")(c, vr, 1, buf)

    def get_state(self) -> Any:
        state = ctypes.c_void_p()
        st = self._raw("fmi2GetFMUstate")(self._slave.component, ctypes.byref(state))
        if st > 1:
            raise RuntimeError(f"fmi2GetFMUstate returned {status_name(st)}")
        return state

    def set_state(self, state: Any) -> int:
        return self._raw("fmi2SetFMUstate")(self._slave.component, state)

    def free_state(self, state: Any) -> None:
        self._raw("fmi2FreeFMUstate")(self._slave.component, ctypes.byref(state))


def call_name(call: str, ports: list[Port], recording: bool = False) -> str:
    """An FMI get or set call with the variables it passes, for messages.

    Parameters
    ----------
    call : str
        The FMI function (``"fmi2GetReal"``).
    ports : list of cosim.fmi.components.Port
        The variables (the first four are named).
    recording : bool, default False
        A read for recording at an output point.

    Returns
    -------
    name : str
        For example ``"fmi2GetReal of y, z (recording)"``.

    Examples
    --------
    >>> from cosim.fmi.components import Port
    >>> call_name("fmi2GetReal", [Port("y", 0), Port("z", 1)], recording=True)
    'fmi2GetReal of y, z (recording)'
    """
    names = ", ".join(p.name for p in ports[:4]) + (", ..." if len(ports) > 4 else "")
    return f"{call} of {names}" + (" (recording)" if recording else "") if ports else call
