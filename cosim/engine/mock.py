"""Mock components built from lambdas (like libcosim's mock slaves), for testing the master.

A mock holds named values in a dict ``v`` (Real unless ``types`` names another FMI type:
Integer, Boolean, String or Enumeration). ``step(t, h, v)`` advances it over one
communication step (returning an FMI status or None for ok); ``compute(v)``, if given, makes the
outputs direct functions of the inputs (evaluated whenever inputs are set: direct feedthrough).
States can be saved and restored (a deep copy of ``v``), so algebraic loops can be iterated.

Examples
--------
An adder whose output changes only in doStep (no direct feedthrough):

>>> from cosim.engine.mock import MockComponent
>>> add = MockComponent("Adder", inputs={"u": 0.0}, outputs={"y": 0.0},
...                     step=lambda t, h, v: v.update(y=v["u"] + 1.0))
>>> add.info.dependencies
{'y': []}
>>> add.v["u"] = 2.0
>>> add.do_step(0.0, 0.1), add.v["y"]
(0, 3.0)
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

from cosim.fmi.components import ComponentInfo, FmiInstance, Port


class MockComponent(FmiInstance):
    """A component whose behaviour is given by Python callables (see the module docstring).

    Variables get value references in the order parameters, inputs, outputs, locals. Every
    call the master makes is recorded in ``calls``; ``step_times`` records the step start times
    when ``record_times`` is set.

    Parameters
    ----------
    model_name : str
        Model and instance name.
    inputs, outputs, parameters, locals_ : dict of str to float, optional
        Variable name -> start value, per causality; default none.
    step : callable, optional
        ``step(t, h, v)`` advances the values dict ``v`` over one communication step and
        returns an FMI status (None for ok); default: nothing changes.
    compute : callable, optional
        ``compute(v)`` sets outputs from inputs whenever inputs are set (direct feedthrough:
        the outputs' dependencies are then undeclared, i.e. every input).
    units : dict of str to str, optional
        Variable name -> unit.
    can_get_set_state : bool, optional
        Whether the master may save and restore states (default True).
    types : dict of str to str, optional
        Variable name -> FMI type when not Real (Integer, Boolean, String, Enumeration).
    terminate_at : float, optional
        Time [s] beyond which ``do_step`` returns fmi2Discard with the terminated flag set.
    """

    def __init__(
        self,
        model_name: str,
        *,
        inputs: dict[str, float] | None = None,
        outputs: dict[str, float] | None = None,
        parameters: dict[str, float] | None = None,
        locals_: dict[str, float] | None = None,
        step: Callable[[float, float, dict], int | None] | None = None,
        compute: Callable[[dict], None] | None = None,
        units: dict[str, str] | None = None,
        can_get_set_state: bool = True,
        types: dict[str, str] | None = None,
        terminate_at: float | None = None,
    ):
        self.name = model_name
        self.log_lines = []
        self.v: dict[str, Any] = {}
        names: list[str] = []
        ports: dict[str, Port] = {}
        units = units or {}
        types = types or {}
        self._terminate_at = terminate_at
        self._terminated = False
        for causality, table in (
            ("parameter", parameters),
            ("input", inputs),
            ("output", outputs),
            ("local", locals_),
        ):
            for n, start in (table or {}).items():
                var = "fixed" if causality == "parameter" else "continuous"
                typ = types.get(n, "Real")
                ports[n] = Port(n, len(names), typ, causality, var, units.get(n), start)
                names.append(n)
                self.v[n] = _convert(typ, start)
        deps = {o: (None if compute else []) for o in (outputs or {})}
        self.info = ComponentInfo(model_name, ports, deps, can_get_set_state, "", model_name)
        self._names = names
        self._step = step
        self._compute = compute
        self.calls: list[str] = []
        self.step_times: list[float] = []
        self.record_times = False
        self._types = {n: p.type for n, p in ports.items()}
        self.do_step = self._do_step
        self.get_real = self.get_integer = self.get_boolean = self._get_real
        self.set_real = self.set_integer = self.set_boolean = self._set_real
        self.get_string = self._get_string
        self.set_string = self._set_string

    def terminated(self) -> bool:
        return self._terminated

    def _do_step(self, t: float, h: float, no_set_prior: int = 1) -> int:
        if self.record_times:
            self.step_times.append(t)
        if self._terminate_at is not None and t + h > self._terminate_at + 1e-12:
            self._terminated = True
            return 2  # fmi2Discard with fmi2Terminated = true
        if self._step is None:
            return 0
        st = self._step(t, h, self.v)
        if self._compute is not None:
            self._compute(self.v)
        return int(st or 0)

    def _get_real(self, vrs: Any, n: int, values: Any) -> int:
        v, names = self.v, self._names
        for i in range(n):
            values[i] = v[names[vrs[i]]]
        return 0

    def _set_real(self, vrs: Any, n: int, values: Any) -> int:
        v, names = self.v, self._names
        for i in range(n):
            v[names[vrs[i]]] = values[i]
        if self._compute is not None:
            self._compute(self.v)
        return 0

    def _get_string(self, vrs: Any, n: int, values: Any) -> int:
        v, names = self.v, self._names
        for i in range(n):
            values[i] = str(v[names[vrs[i]]]).encode("utf-8")
        return 0

    def _set_string(self, vrs: Any, n: int, values: Any) -> int:
        v, names = self.v, self._names
        for i in range(n):
            v[names[vrs[i]]] = (values[i] or b"").decode("utf-8")
        if self._compute is not None:
            self._compute(self.v)
        return 0

    def instantiate(self) -> int:
        self.calls.append("instantiate")
        return 0

    def setup_experiment(self, start: float, stop: float) -> int:
        self.calls.append("setupExperiment")
        return 0

    def enter_initialization_mode(self) -> int:
        self.calls.append("enterInitializationMode")
        if self._compute is not None:
            self._compute(self.v)
        return 0

    def exit_initialization_mode(self) -> int:
        self.calls.append("exitInitializationMode")
        return 0

    def terminate(self) -> int:
        self.calls.append("terminate")
        return 0

    def free(self) -> None:
        self.calls.append("freeInstance")

    def set_value(self, port: Port, value: Any) -> int:
        self.calls.append(f"set {port.name}")
        self.v[port.name] = _convert(port.type, value)
        return 0

    def get_state(self) -> Any:
        return copy.deepcopy(self.v)

    def set_state(self, state: Any) -> int:
        self.v = copy.deepcopy(state)
        return 0

    def free_state(self, state: Any) -> None:
        return None


def _convert(typ: str, value: Any) -> Any:
    if typ == "Real":
        return float(value)
    if typ == "String":
        return str(value)
    return int(value)


def mock_system(
    components: dict[str, MockComponent],
    connections: list[str],
    *,
    stop: float,
    step: float,
    start: float = 0.0,
    algorithm: str = "jacobi",
    outputs: list[str] | None = None,
    interval: float | None = None,
    decimation: dict[str, int] | None = None,
    parameters: dict[str, dict[str, Any]] | None = None,
    **simulation: Any,
):
    """A validated system of mock components (no FMU files), for tests and examples.

    Parameters
    ----------
    components : dict of str to MockComponent
        Instance name -> component.
    connections : list of str
        Connections in the config syntax (``"a.y -> b.u"``).
    stop : float
        Stop time [s].
    step : float
        Communication step [s].
    start : float, optional
        Start time [s] (default 0).
    algorithm : str, optional
        ``"jacobi"`` (default) or ``"gauss-seidel"``.
    outputs : list of str, optional
        Variables to record (default: the config's default).
    interval : float, optional
        Output interval [s].
    decimation : dict of str to int, optional
        Instance name -> steps per communication (multirate).
    parameters : dict, optional
        Instance name -> {parameter: value}.
    **simulation
        Further :class:`cosim.config.SimulationConfig` fields (``order``, ``tolerance``, ...).

    Returns
    -------
    system : cosim.config.validate.System
        The validated system, ready for :func:`cosim.engine.master.run`.

    Raises
    ------
    cosim.common.problems.ConfigError
        When the system does not validate (unknown variable, bad connection, ...).
    """
    from pathlib import Path

    from cosim.config.schema import (
        Config,
        ConnectionConfig,
        InstanceConfig,
        OutputConfig,
        SimulationConfig,
    )
    from cosim.config.validate import validate

    instances = {
        name: InstanceConfig(
            name,
            Path(f"<mock {name}>"),
            dict((parameters or {}).get(name, {})),
            (decimation or {}).get(name, 1),
            None,
            f"instances.{name}",
        )
        for name in components
    }
    conns = []
    for k, c in enumerate(connections):
        src, dst = (s.strip() for s in c.split("->"))
        conns.append(ConnectionConfig(src, dst, f"connections[{k}]"))
    sim = SimulationConfig(start=start, stop=stop, step=step, algorithm=algorithm, **simulation)
    cfg = Config(Path("mock.toml"), instances, conns, sim, OutputConfig(outputs, interval))
    return validate(cfg, infos={n: c.info for n, c in components.items()})
