"""The thin FMU shell base class on pythonfmu's ``Fmi2Slave``.

A concrete shell sets ``spec`` (an :class:`fmus.ports.FmuSpec`) and implements:

- ``setup()`` — load the pre-built CasADi functions (called from ``__init__``);
- ``check_parameters() -> list[str]`` — one message per invalid parameter, each naming it;
- ``initialize()`` — compute the internal state and the outputs from the parameters;
- ``step(t, h)`` — advance one communication step, reading ``self.values`` inputs (finite: the
  base checks them first) and writing outputs;
- ``internal_state() -> dict`` / ``set_internal_state(dict)`` — everything that is not a
  registered variable (integrator state, buffers, counters, RNG state);
- optionally ``feedthrough()`` — recompute direct-feedthrough outputs from the current inputs.

Port values live in ``self.values[port_name]`` (numpy arrays, ``list[str]`` for strings); the
FMI getters/setters read and write those arrays in place (``fmi2GetReal`` / ``fmi2SetReal`` by
value reference straight into the arrays: the hot path of a co-simulation).

Tunable parameters (variability ``tunable``) are re-checked at the next ``doStep`` after they
change; ``fixed`` ones cannot change after initialisation (FMI 2.0), so they are not compared.

Status mapping. pythonfmu 0.7's C wrapper turns a Python exception into ``fmi2Fatal`` and
``do_step`` returning ``False`` into ``fmi2Discard``; no path gives ``fmi2Error``. Worse, its
exception path corrupts the host: it releases the class, the instance and the log queue twice
(use after free; measured: 4 of 16 runs of an fmpy host that freed such instances aborted with
"corrupted double-linked list", even with those reference counts compensated; 16 of 16 clean
without the exception). So under the wrapper the shells never raise on purpose, and report
errors by logging them with ``fmi2Error`` status: on Linux the FMU's library is a status layer
over pythonfmu's (``fmus/status_shim.c``), which returns ``fmi2Error`` from
``exitInitializationMode`` and ``doStep`` when such a message was logged during the call (where
it is absent, e.g. the Windows binary, the same cases give ``fmi2OK`` / ``fmi2Discard``):

- invalid parameters: ``exitInitializationMode`` logs one ``logStatusError`` message per
  parameter, naming it and saying what was expected, and returns ``fmi2Error``; the instance is
  marked failed and every ``doStep`` is an error repeating the message. Used in-process (no
  wrapper) it raises :class:`FmuParameterError` instead;
- a NaN/inf input: checked before the step, so nothing has changed; a ``logStatusError``
  message naming the variable and the time, ``doStep`` returns ``fmi2Error`` and the instance
  keeps its state from before the step (it stays usable);
- a model that rejects the step (``ValueError`` / ``ArithmeticError``) or a step that leaves an
  output non-finite: a ``logStatusError`` message naming the output (or the reason) and the
  time, ``doStep`` returns ``fmi2Error``, and the instance refuses further steps (each is an
  error repeating the message) until an FMU state saved earlier is restored
  (``fmi2SetFMUstate``) or it is reset. There is no automatic rollback: capturing the whole
  state before every step (deep copies of the IOIC's learning buffers) cost more than the step
  itself;
- an unexpected exception (a bug) is logged under ``logStatusFatal`` and re-raised (``fmi2Fatal``)
  after taking one extra reference on the three objects the wrapper releases twice
  (:func:`_guarded`), which avoids the immediate crash but not all of the corruption.
  Constructors never raise (a failed ``setup`` is reported like an invalid parameter).

At ``terminate`` a shell drops its model objects and, with the last live instance, the module
caches of CasADi objects (:mod:`fmus.lifetime`): a host that is not Python finalises the
interpreter at process exit, after CasADi's library is gone.

The native FMUs (``fmus/native/``) need neither Python nor the status layer.

Derivatives: pythonfmu's library answers ``fmi2SetRealInputDerivatives`` and
``fmi2GetRealOutputDerivatives`` with "not supported", so the status layer implements them on
``fmi2SetReal`` / ``fmi2GetReal`` of the value references plus :data:`DERIVATIVE_VR` (order 1
only): a shell whose class sets ``interpolates_inputs`` keeps the derivatives of its Real
inputs (reset to 0 when ``fmi2SetReal`` sets the input, part of the FMU state) and its block
integrates with them; one with ``max_output_derivative_order`` 1 answers from its block's
``output_derivatives()`` (:mod:`plant.blocks`). The build writes both flags into
``modelDescription.xml``.

Time: each ``doStep`` is checked against the instance's clock and the model is stepped by
:func:`fmus.host_time.model_step` of the host's time (the native FMUs do the same): a host
that counts steps, one that accumulates ``t += h`` and OMSimulator's running sum give the same
numbers, a communication point off by more than the host's rounding is an error naming both
times, and a rounding-residue step moves the clock only.

Examples
--------
What ``doStep`` answers a host whose time is a whole step off the instance's clock (logged as
an error, ``fmi2Error``, nothing done):

>>> from fmus.host_time import HostClock
>>> clock = HostClock(0.0)
>>> clock.advance(0.0, 0.01, stepped=True)
>>> clock.check(0.02, 0.01)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
ValueError: currentCommunicationPoint = 0.02 s, but the instance is at t = 0.01 s ...
"""

from __future__ import annotations

import copy
import ctypes
import functools
import json
import math
from typing import Any, ClassVar

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from fmus import lifetime
from fmus.host_time import HostClock
from fmus.ports import FmuSpec, Port

LOG_CATEGORIES: dict[str, str] = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status.",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logAll": "Log all messages.",
    "logParameters": "Parameter values and how the pre-built functions were loaded.",
    "logEvents": "Controller events: learning finished, gain blend started/ended.",
}

#: Offset of the derivative channel: the status layer (fmus/status_shim.c) sets the input
#: derivative of value reference ``vr`` as ``fmi2SetReal(vr + DERIVATIVE_VR)`` and reads an
#: output derivative as ``fmi2GetReal(vr + DERIVATIVE_VR)`` (order 1). No variable has it.
DERIVATIVE_VR = 1 << 30

_VAR_CLASS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_DTYPE = {"Real": np.float64, "Integer": np.int64, "Boolean": np.bool_}


class FmuParameterError(ValueError):
    """Invalid parameter values found at initialisation (message names each parameter).

    Raised by :meth:`Shell.exit_initialization_mode` only in-process (no C wrapper); under the
    wrapper the same messages are logged instead (module docstring).
    """


def _encode(obj: Any) -> Any:
    """JSON-able form of a state object; numpy arrays keep dtype and shape, floats are exact."""
    if isinstance(obj, np.ndarray):
        return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, dict):
        return {str(k): _encode(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_encode(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            arr = np.array(obj["__ndarray__"], dtype=obj["dtype"])
            return arr.reshape(obj["shape"])
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


def _wrapper_incref(*objects: Any) -> None:
    """Add one reference to each object (compensates pythonfmu 0.7's double release)."""
    incref = ctypes.pythonapi.Py_IncRef
    incref.argtypes = [ctypes.py_object]
    incref.restype = None
    for obj in objects:
        incref(obj)


def _guarded(method):
    """Wrap a method the FMI wrapper calls: log an exception, compensate, re-raise."""

    @functools.wraps(method)
    def guarded(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except Exception as exc:
            self._guard_failure(method.__name__, exc)
            raise

    return guarded


class Shell(Fmi2Slave):
    """Base of the robocosim FMU shells: ports from the spec table, status and state handling.

    The constructor registers one FMI variable per scalar of ``spec`` (value references in
    :meth:`fmus.ports.FmuSpec.scalar_names` order) and calls :meth:`setup`; it never raises (a
    failed ``setup`` is logged and reported at initialisation like an invalid parameter).

    Parameters
    ----------
    **kwargs
        pythonfmu's ``Fmi2Slave`` arguments: ``instance_name`` (required), ``resources`` (the
        FMU's resources folder, ``None`` in-process: pre-built functions are then built or
        taken from the user cache), ``visible``; the C wrapper adds ``logger``, which tells the
        shell it runs under the wrapper.
    """

    spec: ClassVar[FmuSpec]
    log_categories = LOG_CATEGORIES
    #: canInterpolateInputs: the model integrates with the derivatives of its Real inputs.
    interpolates_inputs: ClassVar[bool] = False
    #: maxOutputDerivativeOrder (0 or 1): :meth:`output_derivatives` gives some outputs'.
    max_output_derivative_order: ClassVar[int] = 0

    def __init__(self, **kwargs: Any) -> None:
        lifetime.forget_stale_modules()  # an earlier FMU's deleted folder (fmus.lifetime)
        super().__init__(**kwargs)
        self.modelName = self.spec.name
        self.description = self.spec.description
        self.author = "robocosim"
        self.version = "0.1.0"
        self.values: dict[str, Any] = {}
        self._mode = "instantiated"  # -> "initialization" -> "step" (or "failed")
        self._step_index = 0
        self._clock = HostClock()
        self._dirty = True
        # pythonfmu's C wrapper passes a "logger" argument; direct (in-process) use does not.
        self._under_wrapper = "logger" in kwargs
        self._setup_error: str | None = None
        #: Real value reference -> (array, index): outputs and inputs, and settable ones.
        self._real_get: dict[int, tuple[Any, int]] = {}
        self._real_set: dict[int, tuple[Any, int]] = {}
        self._has_feedthrough = any(p.depends_on for p in self.spec.by_causality("output"))
        self._tunable = [p for p in self.spec.ports if p.variability == "tunable"]
        # Real inputs and Real outputs each live in one flat array (the port arrays are views):
        # one sum checks them all for NaN/inf, and fmi2Get/SetReal of a list of value
        # references is one numpy gather/scatter (index arrays cached per list).
        self._flat: dict[str, np.ndarray] = {}
        self._offset: dict[str, int] = {}
        for causality in ("input", "output"):
            ports = [p for p in self.spec.by_causality(causality) if p.type == "Real"]
            self._flat[causality] = np.zeros(sum(p.length for p in ports))
            k = 0
            for p in ports:
                self._offset[p.name] = k
                k += p.length
        self._flat_vr: dict[str, dict[int, int]] = {"input": {}, "output": {}}
        #: The derivatives of the Real inputs [unit/s] (flat, as the inputs; 0: held).
        self._din = np.zeros_like(self._flat["input"])
        #: Real output value reference -> (port name, index), for the output derivatives.
        self._output_port: dict[int, tuple[str, int]] = {}
        self._index_cache: dict[str, dict[tuple, np.ndarray | None]] = {"input": {}, "output": {}}
        for port in self.spec.ports:
            self._register_port(port)
        self._real_inputs = [
            (p, self.values[p.name]) for p in self.spec.by_causality("input") if p.type == "Real"
        ]
        self._real_outputs = [
            (p, self.values[p.name]) for p in self.spec.by_causality("output") if p.type == "Real"
        ]
        #: Attributes of the shell itself; the model's (set from setup() on) are released at
        #: terminate (fmus.lifetime).
        self._shell_attributes = frozenset(vars(self)) | {"_shell_attributes"}
        lifetime.register(self)
        try:
            self.setup()
        except Exception as exc:  # never raise from a constructor (see module docstring)
            self._setup_error = f"loading the model failed: {exc!r}"
            self.log_error(self._setup_error)

    # ----------------------------------------------------------------- port registration
    def _register_port(self, port: Port) -> None:
        if port.type == "String":
            store: Any = [("" if v is None else str(v)) for v in port.start_values()]
        else:
            starts = [0 if v is None else v for v in port.start_values()]
            store = np.array(starts, dtype=_DTYPE[port.type])
            if port.name in self._offset:  # a view of the flat input or output array
                k = self._offset[port.name]
                flat = self._flat[port.causality][k : k + store.size]
                flat[:] = store
                store = flat
        self.values[port.name] = store
        is_output = port.causality == "output"
        for i, name in enumerate(port.scalar_names()):
            kwargs: dict[str, Any] = {
                "causality": Fmi2Causality[port.causality],
                "variability": Fmi2Variability[port.variability],
                "description": port.description,
                "getter": self._make_getter(port, store, i, is_output),
                "setter": None if is_output else self._make_setter(store, i),
            }
            if port.initial is not None:
                kwargs["initial"] = Fmi2Initial[port.initial]
            var = _VAR_CLASS[port.type](name, **kwargs)
            self.register_variable(var, nested=False)
            if port.type == "Real":
                self._real_get[var.value_reference] = (store, i)
                if not is_output and port.variability != "constant":
                    self._real_set[var.value_reference] = (store, i)
                if port.name in self._offset:
                    self._flat_vr[port.causality][var.value_reference] = self._offset[port.name] + i
                if is_output:
                    self._output_port[var.value_reference] = (port.name, i)

    def _make_getter(self, port: Port, store: Any, i: int, is_output: bool):
        if not is_output:
            return lambda: store[i]
        feedthrough = bool(port.depends_on)

        def get():
            if self._dirty and (self._mode != "step" or feedthrough):
                self._refresh()
            return store[i]

        return get

    def _make_setter(self, store: Any, i: int):
        def set_(value):
            store[i] = value
            self._dirty = True

        return set_

    def _refresh(self) -> None:
        """Bring outputs in line with parameters (init mode) or inputs (feedthrough)."""
        self._dirty = False
        if self._mode in ("instantiated", "initialization"):
            if not self.check_parameters():
                self.initialize()
        elif self._mode == "step" and self._inputs_finite():
            self.feedthrough()

    # ----------------------------------------------------------------- hooks to override
    def setup(self) -> None:
        """Load pre-built functions (from ``self.resources``)."""

    def check_parameters(self) -> list[str]:
        """Check the parameters in ``self.values`` (default: all valid).

        Returns
        -------
        list of str
            One message per invalid parameter, each naming it and what is expected; empty
            when all are valid.
        """
        return []

    def initialize(self) -> None:
        """Set the internal state and outputs from the parameters."""

    def step(self, t: float, h: float) -> None:  # pragma: no cover - abstract
        """Advance one communication step: read the inputs, write the outputs at ``t + h``.

        Parameters
        ----------
        t : float
            Time the step starts from [s] (:func:`fmus.host_time.model_step` of the host's
            time).
        h : float
            Communication step [s].

        Raises
        ------
        ValueError
            When the model rejects the step (:meth:`do_step` then logs it and refuses further
            steps until a state is restored); ``ArithmeticError`` likewise.
        """
        raise NotImplementedError

    def feedthrough(self) -> None:
        """Recompute direct-feedthrough outputs from the inputs (default: none)."""

    def internal_state(self) -> dict[str, Any]:
        """State that is not a registered variable.

        Returns
        -------
        dict
            Integrator state, buffers, counters, RNG state (deep-copied by the caller); empty
            by default.
        """
        return {}

    def set_internal_state(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`internal_state` returned.

        Parameters
        ----------
        state : dict
            A (copy of a) value returned by :meth:`internal_state`.
        """

    # ----------------------------------------------------------------- logging helpers
    def log(
        self,
        msg: str,
        status: Fmi2Status = Fmi2Status.ok,
        category: str | None = None,
        debug: Any = None,
    ) -> None:
        """Queue a message for the FMI logger.

        FMI loggers treat the message as a printf format (fmpy's proxy calls ``vsnprintf`` on
        it), so a literal ``%`` is escaped as ``%%``.

        Parameters
        ----------
        msg : str
            The message.
        status : pythonfmu.enums.Fmi2Status, optional
            Its FMI status (default ``ok``).
        category : str or None, optional
            A log category of :data:`LOG_CATEGORIES` (default ``None``: derived from the
            status by pythonfmu).
        debug : object, optional
            Accepted for the base's signature and not passed on (pythonfmu deprecates it).
        """
        super().log(msg.replace("%", "%%"), status, category)

    def _guard_failure(self, name: str, exc: Exception) -> None:
        """What :func:`_guarded` does with an exception before re-raising it: log it (fatal),
        compensate the wrapper's double release."""
        if not isinstance(exc, FmuParameterError):
            self.log(
                f"{self.instance_name}: {name} failed: {exc!r}", Fmi2Status.fatal, "logStatusFatal"
            )
        if self._under_wrapper:
            _wrapper_incref(type(self), self, self.log_queue)

    def log_error(self, msg: str) -> None:
        """Log ``msg`` under ``logStatusError`` with the instance name (fmi2Error).

        Parameters
        ----------
        msg : str
            The message (prefixed ``<instance name>:``).
        """
        self.log(f"{self.instance_name}: {msg}", Fmi2Status.error, "logStatusError")

    def log_warning(self, msg: str) -> None:
        """Log ``msg`` under ``logStatusWarning`` with the instance name (fmi2Warning).

        Parameters
        ----------
        msg : str
            The message (prefixed ``<instance name>:``).
        """
        self.log(f"{self.instance_name}: {msg}", Fmi2Status.warning, "logStatusWarning")

    def log_info(self, msg: str, category: str = "logAll") -> None:
        """Log an informational message under ``category`` (fmi2OK).

        Parameters
        ----------
        msg : str
            The message (prefixed ``<instance name>:``).
        category : str, optional
            A log category of :data:`LOG_CATEGORIES` (default ``"logAll"``).
        """
        self.log(f"{self.instance_name}: {msg}", Fmi2Status.ok, category)

    # ----------------------------------------------------------------- FMI life cycle
    @_guarded
    def setup_experiment(self, start_time: float, *args: Any) -> None:
        """``fmi2SetupExperiment``: start the instance's clock (:mod:`fmus.host_time`).

        Parameters
        ----------
        start_time : float
            The experiment's start time [s].
        *args
            ``stop_time`` and ``tolerance`` (unused).
        """
        self._clock = HostClock(float(start_time))

    @_guarded
    def enter_initialization_mode(self) -> None:
        """``fmi2EnterInitializationMode``: outputs read from now on follow the parameters."""
        self._mode = "initialization"
        self._dirty = True

    @_guarded
    def exit_initialization_mode(self) -> None:
        """``fmi2ExitInitializationMode``: check the parameters, initialise, enter step mode.

        Invalid parameters are logged (``logStatusError``, one message each) and the instance
        is marked failed; under the C wrapper nothing is raised (module docstring).

        Raises
        ------
        FmuParameterError
            In-process (no wrapper) when a parameter is invalid; the message names each.
        """
        problems = [self._setup_error] if self._setup_error else self.check_parameters()
        if problems:
            for p in problems:
                self.log_error(f"invalid parameter: {p}")
            self._mode = "failed"
            self._setup_error = "invalid parameters: " + "; ".join(problems)
            if not self._under_wrapper:
                raise FmuParameterError("; ".join(problems))
            return  # under the C wrapper: no exception (module docstring); doStep discards
        self.initialize()
        params = {
            p.name: (self.values[p.name].tolist() if p.type != "String" else self.values[p.name])
            for p in self.spec.by_causality("parameter")
        }
        self.log_info(f"initialized with {params}", "logParameters")
        self._mode = "step"
        self._dirty = False
        self._tunable_snapshot = self._tunables_copy()

    def _parameters_copy(self) -> list:
        return [copy.copy(self.values[p.name]) for p in self.spec.by_causality("parameter")]

    def _tunables_copy(self) -> list:
        return [copy.copy(self.values[p.name]) for p in self._tunable]

    def _inputs_finite(self, t: float | None = None) -> bool:
        if math.isfinite(self._flat["input"].sum()):  # NaN and inf propagate into the sum
            return True
        ok = True
        for port, arr in self._real_inputs:
            if not np.all(np.isfinite(arr)):
                bad = [
                    n for n, v in zip(port.scalar_names(), arr, strict=True) if not math.isfinite(v)
                ]
                when = "" if t is None else f" at t = {t:.9g} s"
                self.log_error(f"input {', '.join(bad)} is not finite{when}; expected a number")
                ok = False
        return ok

    def _tunables_ok(self, t: float) -> bool:
        """Re-check tunable parameters that changed since the last step (restore them if bad)."""
        changed = self._tunables_copy()
        if all(np.array_equal(a, b) for a, b in zip(changed, self._tunable_snapshot, strict=True)):
            return True
        problems = self.check_parameters()
        if problems:
            for p in problems:
                self.log_error(f"invalid tunable parameter at t = {t:.9g} s: {p}")
            for port, old in zip(self._tunable, self._tunable_snapshot, strict=True):
                self.values[port.name][:] = old
            return False
        self._tunable_snapshot = changed
        return True

    def _reject(self, msg: str) -> bool:
        """Log ``msg``, refuse further steps until a state is restored or the FMU is reset."""
        self.log_error(msg)
        self._setup_error = msg
        self._mode = "failed"
        return False

    @_guarded
    def do_step(self, current_time: float, step_size: float) -> bool:
        """``fmi2DoStep``: check inputs and changed tunables, call :meth:`step`, check outputs.

        Parameters
        ----------
        current_time : float
            The host's communication point [s].
        step_size : float
            The communication step [s].

        Returns
        -------
        bool
            True when the step was taken; False (logged, ``fmi2Error`` through the status
            layer) when the instance is not initialised or failed, an input is not finite
            (state unchanged), a changed tunable parameter is invalid (restored), the model
            rejected the step or an output became non-finite (the instance then refuses
            steps until a state is restored).
        """
        if self._mode != "step":
            why = f": {self._setup_error}" if self._setup_error else ""
            self.log_error(
                f"doStep at t = {current_time:.9g} s rejected, the instance is not initialised"
                f" or a step failed{why}"
            )
            return False
        try:
            model_t, model_h = self._clock.check(current_time, step_size)
        except ValueError as exc:  # the instance stays usable: nothing was done
            self.log_error(f"doStep: {exc}")
            return False
        if model_h == 0.0:  # a rounding residue of the host's time (fmus.host_time)
            self._clock.advance(current_time, step_size, stepped=False)
            return True
        if not self._inputs_finite(current_time):
            return False
        if self._tunable and not self._tunables_ok(current_time):
            return False
        try:
            self.step(model_t, model_h)
        except (ValueError, ArithmeticError) as exc:  # the model rejected the step
            return self._reject(
                f"step from t = {current_time:.9g} s (h = {step_size:.9g} s) rejected: {exc}; "
                "restore an earlier FMU state or reset the instance"
            )
        self._clock.advance(current_time, step_size, stepped=True)
        if math.isfinite(self._flat["output"].sum()):
            self._step_index += 1
            self._dirty = False
            return True
        for port, arr in self._real_outputs:
            if not np.all(np.isfinite(arr)):
                return self._reject(
                    f"output {port.name} became non-finite in the step from t = "
                    f"{current_time:.9g} s (h = {step_size:.9g} s); restore an earlier FMU "
                    "state or reset the instance"
                )
        self._step_index += 1
        self._dirty = False
        return True

    # ----------------------------------------------------------------- guarded FMI accessors
    @_guarded
    def terminate(self) -> None:
        """Terminate: outputs stay readable; the model objects (CasADi functions, the
        component) are dropped, and with the last live instance the module caches too, so that
        nothing CasADi outlives the call (:mod:`fmus.lifetime`)."""
        self._mode = "terminated"
        for name in list(vars(self)):
            if name not in self._shell_attributes:
                setattr(self, name, None)
        lifetime.retire(self)

    def _flat_index(self, vrs: list[int], causality: str) -> np.ndarray | None:
        """Indices of ``vrs`` in the flat ``causality`` array, or None if one is not there."""
        cache = self._index_cache[causality]
        key = tuple(vrs)
        try:
            return cache[key]
        except KeyError:
            pass
        where = self._flat_vr[causality]
        idx = (
            np.array([where[vr] for vr in vrs], dtype=np.intp)
            if all(vr in where for vr in vrs)
            else None
        )
        if len(cache) < 256:
            cache[key] = idx
        return idx

    def get_real(self, vrs: list[int]) -> list[float]:  # guarded inline (the hot path)
        """``fmi2GetReal``: the values of the variables ``vrs``.

        Outputs are brought up to date first when needed (initialisation mode, or direct
        feedthrough after an input changed); a list of outputs is one numpy gather.

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of float
            Their values, in the order of ``vrs``.
        """
        try:
            if vrs and vrs[0] >= DERIVATIVE_VR:
                return self._output_derivatives_of(vrs)
            if not (self._dirty and (self._mode != "step" or self._has_feedthrough)):
                idx = self._flat_index(vrs, "output")
                if idx is not None:
                    return self._flat["output"].take(idx).tolist()
                loc = self._real_get
                if all(vr in loc for vr in vrs):
                    return [store.item(i) for store, i in map(loc.__getitem__, vrs)]
            # the registered getters refresh first; raises the TypeError naming a variable
            return super().get_real(vrs)
        except Exception as exc:
            self._guard_failure("get_real", exc)
            raise

    @_guarded
    def get_integer(self, vrs: list[int]) -> list[int]:
        """``fmi2GetInteger``: the values of the variables ``vrs``.

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of int
            Their values, in the order of ``vrs``.
        """
        return super().get_integer(vrs)

    @_guarded
    def get_boolean(self, vrs: list[int]) -> list[bool]:
        """``fmi2GetBoolean``: the values of the variables ``vrs``.

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of bool
            Their values, in the order of ``vrs``.
        """
        return super().get_boolean(vrs)

    @_guarded
    def get_string(self, vrs: list[int]) -> list[str]:
        """``fmi2GetString``: the values of the variables ``vrs``.

        Parameters
        ----------
        vrs : list of int
            Value references.

        Returns
        -------
        list of str
            Their values, in the order of ``vrs``.
        """
        return super().get_string(vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:  # guarded inline
        """``fmi2SetReal``: set the variables ``vrs`` (a list of inputs is one numpy scatter).

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of float
            Their new values, in the order of ``vrs``.
        """
        try:
            if vrs and vrs[0] >= DERIVATIVE_VR:
                self._set_input_derivatives(vrs, values)
                return
            idx = self._flat_index(vrs, "input")
            if idx is not None and len(values) == idx.size:
                self._flat["input"][idx] = values
                self._din[idx] = 0.0  # a value without a derivative is held
            else:
                loc = self._real_set
                if all(vr in loc for vr in vrs) and len(values) == len(vrs):
                    for vr, value in zip(vrs, values, strict=True):
                        store, i = loc[vr]
                        store[i] = value
                        if vr in self._flat_vr["input"]:
                            self._din[self._flat_vr["input"][vr]] = 0.0
                else:
                    super().set_real(vrs, values)  # raises the TypeError naming the variable
            self._dirty = True
        except Exception as exc:
            self._guard_failure("set_real", exc)
            raise

    @_guarded
    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        """``fmi2SetInteger``: set the variables ``vrs``.

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of int
            Their new values, in the order of ``vrs``.
        """
        super().set_integer(vrs, values)

    @_guarded
    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        """``fmi2SetBoolean``: set the variables ``vrs``.

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of bool
            Their new values, in the order of ``vrs``.
        """
        super().set_boolean(vrs, values)

    @_guarded
    def set_string(self, vrs: list[int], values: list[str]) -> None:
        """``fmi2SetString``: set the variables ``vrs``.

        Parameters
        ----------
        vrs : list of int
            Value references.
        values : list of str
            Their new values, in the order of ``vrs``.
        """
        super().set_string(vrs, values)

    # ----------------------------------------------------------------- derivatives
    def _set_input_derivatives(self, vrs: list[int], values: list[float]) -> None:
        """``fmi2SetRealInputDerivatives`` (order 1) through the status layer: ``vrs`` are the
        inputs' value references plus :data:`DERIVATIVE_VR`. An error is logged (``fmi2Error``)
        and nothing set when the FMU cannot interpolate inputs, a reference is not a Real input
        or a value is not finite."""
        where = self._flat_vr["input"]
        names = self._vr_names()
        for vr, value in zip(vrs, values, strict=True):
            ref = vr - DERIVATIVE_VR
            name = names.get(ref, f"value reference {ref}")
            if not self.interpolates_inputs:
                self.log_error(
                    f"fmi2SetRealInputDerivatives: {name}: canInterpolateInputs is false"
                )
                return
            if ref not in where or not math.isfinite(value):
                self.log_error(
                    f"fmi2SetRealInputDerivatives: {name}, value {value!r}: expected a Real "
                    "input and a finite value"
                )
                return
        for vr, value in zip(vrs, values, strict=True):
            self._din[where[vr - DERIVATIVE_VR]] = value

    def _output_derivatives_of(self, vrs: list[int]) -> list[float]:
        """``fmi2GetRealOutputDerivatives`` (order 1) through the status layer: the derivatives
        of the outputs ``vr - DERIVATIVE_VR`` (:meth:`output_derivatives`); an error is logged
        (``fmi2Error``) and zeros returned when one has none or the instance is not stepping."""
        names = self._vr_names()
        derivatives = self.output_derivatives() if self._mode == "step" else {}
        out = []
        for vr in vrs:
            port, i = self._output_port.get(vr - DERIVATIVE_VR, (None, 0))
            if port not in derivatives:
                name = names.get(vr - DERIVATIVE_VR, f"value reference {vr - DERIVATIVE_VR}")
                self.log_error(
                    f"fmi2GetRealOutputDerivatives: {name}, order 1: this output has no "
                    f"derivative of that order (in {self._mode} mode)"
                )
                return [0.0] * len(vrs)
            out.append(float(derivatives[port][i]))
        return out

    def _vr_names(self) -> dict[int, str]:
        return {v.value_reference: v.name for v in self.vars.values()}

    def output_derivatives(self) -> dict[str, np.ndarray]:
        """The first time derivatives of outputs at the instance's time (none here).

        Returns
        -------
        dict of str to numpy.ndarray
            Output port -> its derivative [unit/s] for the outputs that have one.
        """
        return {}

    # ----------------------------------------------------------------- FMU state
    @_guarded
    def _get_fmu_state(self) -> dict[str, Any]:
        """All registered values plus the shell's internal state (deep copies)."""
        return {
            "values": {k: copy.copy(v) for k, v in self.values.items()},
            "internal": copy.deepcopy(self.internal_state()),
            "mode": self._mode,
            "step_index": self._step_index,
            "clock": self._clock.get_state(),
            "input_derivatives": self._din.copy(),
            "tunable_snapshot": copy.deepcopy(getattr(self, "_tunable_snapshot", [])),
            "setup_error": self._setup_error,
        }

    @_guarded
    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if "invalid" in state:
            # Not raised: the wrapper's exception path is fragile (module docstring). The instance
            # is marked failed, so the next doStep returns fmi2Discard with this message.
            self._setup_error = f"cannot restore FMU state: {state['invalid']}"
            self.log_error(self._setup_error)
            self._mode = "failed"
            return
        self._restore(state)

    def _restore(self, state: dict[str, Any]) -> None:
        for name, value in state["values"].items():
            store = self.values[name]
            store[:] = value  # in place: the registered getters hold the arrays
        self.set_internal_state(copy.deepcopy(state["internal"]))
        self._mode = state["mode"]
        self._step_index = state["step_index"]
        if "clock" in state:
            self._clock.set_state(state["clock"])
        self._din[:] = state.get("input_derivatives", 0.0)
        self._tunable_snapshot = copy.deepcopy(state.get("tunable_snapshot", []))
        self._setup_error = state.get("setup_error")
        self._dirty = False

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(_encode(state), allow_nan=True).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        # Called on the class (no instance to compensate): never raise, mark the state invalid.
        try:
            decoded = _decode(json.loads(state.decode("utf-8")))
            if not isinstance(decoded, dict) or "values" not in decoded:
                return {"invalid": "serialized state is not a robocosim FMU state"}
            return decoded
        except Exception as exc:
            return {"invalid": f"serialized state unreadable: {exc!r}"}
