"""Check a config against each FMU's modelDescription and resolve it into a runnable System.

Every problem is collected before anything runs and reported at once, each naming the config
file and key: unknown instances or variables, wrong direction (connections go output -> input),
type mismatches, an input driven twice, vector length mismatches, bad parameter values, algebraic
loops that cannot be iterated, input files that do not fit; unit mismatches, unconnected inputs,
start values on driven inputs, [simulation] fields taken from an FMU's DefaultExperiment and a
shortened last step are warnings. Connections may join any FMI type to the same type;
different numeric types need ``convert = true`` on the connection.

``validate(config)`` reads the FMUs (``fmpy.read_model_description``); tests pass ``infos`` (for
example from :class:`cosim.engine.mock.MockComponent`) to validate systems that need no FMU file.

Examples
--------
Two mock components (:func:`cosim.engine.mock.mock_system` builds the config and calls
:func:`validate` with their infos): a vector connection expands to its elements, and
1 s at a 0.25 s step recorded every 0.5 s is 4 macro steps, recorded every 2nd.

>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.common.problems import ConfigError
>>> def parts():
...     return {"src": MockComponent("Source", outputs={"y[1]": 0.0, "y[2]": 0.0}),
...             "sink": MockComponent("Sink", inputs={"u[1]": 0.0, "u[2]": 0.0})}
>>> system = mock_system(parts(), ["src.y -> sink.u"], stop=1.0, step=0.25, interval=0.5)
>>> [(lk.src_port.name, lk.dst_port.name) for lk in system.links]
[('y[1]', 'u[1]'), ('y[2]', 'u[2]')]
>>> system.n_steps, system.output_every
(4, 2)

Every mistake is reported at once, with the key it is at:

>>> try:
...     mock_system(parts(), ["src.y -> sink.v", "sink.u[1] -> src.y[1]"], stop=1.0, step=0.25)
... except ConfigError as e:
...     print(e)
3 error(s) in the config:
  mock.toml: connections[0]: 'sink.v': FMU Sink has no variable 'v'
  mock.toml: connections[1]: 'sink.u[1]' is an input, expected an output (connections go ...)
  mock.toml: connections[1]: 'src.y[1]' is an output, expected an input (connections go ...)
  warning: mock.toml: instances.sink: inputs u[1..2] are not connected (...)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.common.problems import Problem, Problems, suggest
from cosim.config.graph import Edge, SystemGraph, build_graph
from cosim.config.schema import Config, InstanceConfig, Value, load_config
from cosim.fmi.archive import fmu_problem
from cosim.fmi.components import (
    INT_RANGE,
    ComponentInfo,
    Port,
    info_from_model_description,
    same_type,
)
from cosim.fmi.names import article, compress_names, no_variable, resolve

SETTABLE = ("parameter", "input")


@dataclass
class ResolvedInstance:
    """One instance of the config with its FMU's static description and checked settings.

    Parameters
    ----------
    name : str
        The instance name.
    config : InstanceConfig
        Its entry in the config.
    info : ComponentInfo
        Its FMU's (or mock's) static description; None when the FMU could not be read (the
        problem is reported).
    settings : list of (cosim.fmi.components.Port, value, str)
        The values to set before initialisation, resolved to scalar ports and checked
        against their types and bounds, each with the config key it came from.
    """

    name: str
    config: InstanceConfig
    info: ComponentInfo
    settings: list[tuple[Port, Any, str]] = field(default_factory=list)  # (port, value, key)

    @property
    def decimation(self) -> int:
        """The instance's decimation k: it steps every k-th macro step with step k*h."""
        return self.config.decimation


@dataclass(frozen=True)
class Link:
    """A scalar connection: ``src``'s output port to ``dst``'s input port.

    Parameters
    ----------
    key : str
        The config key of the connection it came from (``"connections[0]"``); a vector
        connection gives one Link per element, all with the same key.
    src : int
        Index of the source instance.
    src_port : cosim.fmi.components.Port
        The source's output.
    dst : int
        Index of the target instance.
    dst_port : cosim.fmi.components.Port
        The target's input.
    """

    key: str
    src: int
    src_port: Port
    dst: int
    dst_port: Port


@dataclass
class System:
    """A validated, resolved co-simulation, ready for :mod:`cosim.engine.master`.

    Parameters
    ----------
    config : Config
        The config it came from (with fields filled from the FMUs' DefaultExperiment).
    instances : list of ResolvedInstance
        The instances in declaration order (their index is how links and the graph refer to
        them).
    links : list of Link
        The scalar connections.
    recorded : list of (int, cosim.fmi.components.Port)
        The recorded variables ``(instance index, port)``, in recording (column) order.
    graph : SystemGraph
        Feedthrough, loops, exchange and Gauss-Seidel orders.
    n_steps : int
        Number of macro steps from start to stop (the last one shortened to end at stop
        when the step does not divide the span).
    output_every : int
        A sample is recorded every ``output_every`` macro steps (and at stop).
    warnings : list of Problem
        The warnings found (loading and validation).
    inputs : InputSignals, optional
        The ``[[inputs]]`` signals (:class:`cosim.config.inputs.InputSignals`); None without them.
    """

    config: Config
    instances: list[ResolvedInstance]
    links: list[Link]
    recorded: list[tuple[int, Port]]
    graph: SystemGraph
    n_steps: int
    output_every: int
    warnings: list[Problem]
    inputs: Any = None  # cosim.config.inputs.InputSignals, from [[inputs]]

    @property
    def names(self) -> list[str]:
        """The instance names, by index."""
        return [r.name for r in self.instances]


def _read_info(inst: InstanceConfig, p: Problems, cache: dict[Path, ComponentInfo]) -> Any:
    path = inst.fmu
    if path in cache:
        return cache[path]
    key = f"{inst.key}.fmu"
    if not path.is_file():
        p.error(key, f"FMU file not found: {path}")
        return None
    if (why := fmu_problem(path)) is not None:  # archive limits, FMI version
        p.error(key, why)
        return None
    try:
        import fmpy

        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as e:  # any unreadable zip / XML
        p.error(key, f"cannot read the FMU's modelDescription ({path.name}): {e}")
        return None
    if md.fmiVersion == "3.0":
        from cosim.fmi.fmi3 import info_from_fmi3, unsupported

        if (why := unsupported(md)) is not None:
            p.error(key, f"{path.name} (FMI 3.0) cannot run: {why}")
            return None
        info = info_from_fmi3(md)
        cache[path] = info
        return info
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        p.error(
            key,
            f"{path.name} is not an FMI 2.0 or 3.0 co-simulation FMU (fmiVersion {md.fmiVersion})",
        )
        return None
    info = info_from_model_description(md)
    cache[path] = info
    return info


def _check_value(port: Port, value: Any) -> str | None:
    if port.type in ("Real", "Float64", "Float32"):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif port.type in INT_RANGE:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif port.type == "Boolean":
        ok = isinstance(value, bool)
    else:
        ok = isinstance(value, str)
    if not ok:
        return f"expected {article(port.type)} value, got {value!r:.60}"
    if port.type == "Binary":
        try:
            bytes.fromhex(value)
        except ValueError:
            return f'expected a Binary value as hex text ("00ff"), got {value!r:.60}'
    if port.type in INT_RANGE:
        return _check_int_range(port, value)
    return None


INT32 = (-(2**31), 2**31 - 1)  # an FMI 2.0 Integer (and Enumeration) is a C int


def _check_int_range(port: Port, value: int) -> str | None:
    """Integers reach the FMU in their C type (larger ones would wrap): check that and
    min/max. An FMI 3.0 Enumeration travels as a 32-bit integer too."""
    lo, hi = INT_RANGE[port.type]
    if not lo <= value <= hi:
        if port.type in ("Integer", "Enumeration") and port.ref is None:
            return f"{value} does not fit an FMI 2.0 {port.type} (32-bit: {lo} .. {hi})"
        bits = "32-bit" if port.type == "Enumeration" else port.type
        return f"{value} does not fit an FMI 3.0 {port.type} ({bits}: {lo} .. {hi})"
    if port.min is not None and value < port.min:
        return f"{value} is below the declared min {port.min:g}"
    if port.max is not None and value > port.max:
        return f"{value} is above the declared max {port.max:g}"
    return None


def _flat(value: list) -> list:
    """A nested list (a 2-D array's rows) flattened row-major."""
    return [x for v in value for x in (_flat(v) if isinstance(v, list) else [v])]


def _resolve_settings(r: ResolvedInstance, p: Problems) -> None:
    for name, value in r.config.parameters.items():
        key = r.config.parameter_keys.get(name, f"{r.config.key}.parameters.{name}")
        ports = resolve(r.info, name)
        if ports is None:
            p.error(key, no_variable(r.info, name))
            continue
        values: list[Value] = _flat(value) if isinstance(value, list) else [value]
        if len(ports) != len(values):
            p.error(key, f"'{name}' has {len(ports)} element(s), the value has {len(values)}")
            continue
        for port, v in zip(ports, values, strict=True):
            if port.causality == "structuralParameter":
                p.error(
                    key,
                    f"'{port.name}' is a structural parameter (it sets array sizes); "
                    "robocosim keeps its start value",
                )
                continue
            settable = port.causality in SETTABLE or (
                port.start is not None
                and port.variability not in ("constant",)
                and port.causality not in ("independent", "calculatedParameter")
            )
            if not settable:
                p.error(
                    key,
                    f"'{port.name}' ({port.causality}, {port.variability}) cannot be set; "
                    f"expected a parameter, an input or a variable with a start value",
                )
                continue
            if (err := _check_value(port, v)) is not None:
                p.error(key, f"'{port.name}': {err}")
                continue
            r.settings.append((port, v, key))


def _resolve_ref(
    ref: str, key: str, by_name: dict[str, int], insts: list[ResolvedInstance], p: Problems
) -> tuple[int, list[Port]] | None:
    inst, _, var = ref.partition(".")
    if inst not in by_name:
        p.error(key, f"'{ref}': no instance '{inst}'{suggest(inst, by_name)}")
        return None
    i = by_name[inst]
    if insts[i].info is None:
        return None  # its FMU already failed to load
    ports = resolve(insts[i].info, var)
    if ports is None:
        p.error(key, f"'{ref}': {no_variable(insts[i].info, var)}")
        return None
    return i, ports


def _warn_unconnected(
    insts: list[ResolvedInstance], links: list[Link], inputs: Any, p: Problems
) -> None:
    """Warn about each instance's inputs that neither a connection nor an input file drives
    (they keep their start values); an input the config sets in its parameters is held at
    that value on purpose."""
    driven = {(lk.dst, lk.dst_port.name) for lk in links}
    if inputs is not None:
        driven |= {(c.instance, c.port.name) for c in inputs.columns}
    for k, r in enumerate(insts):
        if r.info is None:
            continue
        driven |= {(k, port.name) for port, _, _ in r.settings}
        free = [q for q in r.info.ports("input") if (k, q.name) not in driven]
        if len(free) == 1:
            p.warning(
                r.config.key,
                f"input '{free[0].name}' is not connected "
                f"(it keeps its start value {free[0].start})",
            )
        elif free:
            p.warning(
                r.config.key,
                f"inputs {compress_names([q.name for q in free])} are not "
                "connected (they keep their start values)",
            )


def _resolve_links(cfg: Config, insts: list[ResolvedInstance], p: Problems) -> list[Link]:
    by_name = {r.name: k for k, r in enumerate(insts)}
    links: list[Link] = []
    driven: dict[tuple[int, str], str] = {}
    for c in cfg.connections:
        src = _resolve_ref(c.source, c.key, by_name, insts, p)
        dst = _resolve_ref(c.target, c.key, by_name, insts, p)
        if src is None or dst is None:
            continue
        (si, sports), (di, dports) = src, dst
        if len(sports) != len(dports):
            p.error(
                c.key,
                f"'{c.source}' has {len(sports)} element(s) but '{c.target}' has {len(dports)}",
            )
            continue
        for sp, dp in zip(sports, dports, strict=True):
            sref, dref = f"{insts[si].name}.{sp.name}", f"{insts[di].name}.{dp.name}"
            bad = False
            if sp.causality != "output":
                p.error(
                    c.key,
                    f"'{sref}' is {article(sp.causality)}, expected an output "
                    "(connections go output -> input)",
                )
                bad = True
            if dp.causality != "input":
                p.error(
                    c.key,
                    f"'{dref}' is {article(dp.causality)}, expected an input "
                    "(connections go output -> input)",
                )
                bad = True
            if not same_type(sp.type, dp.type):
                numeric = not {"String", "Binary"} & {sp.type, dp.type}
                if not (c.convert and numeric):
                    how = "" if numeric else " (String values cannot be converted)"
                    p.error(
                        c.key,
                        f"type mismatch: '{sref}' is {sp.type}, '{dref}' is {dp.type}{how}",
                    )
                    bad = True
            if sp.unit and dp.unit and sp.unit != dp.unit:
                p.warning(c.key, f"unit mismatch: '{sref}' is in {sp.unit}, '{dref}' in {dp.unit}")
            target = (di, dp.name)
            if target in driven and not bad:
                p.error(c.key, f"input '{dref}' is driven twice (also by {driven[target]})")
                bad = True
            if bad:
                continue
            driven[target] = c.key
            links.append(Link(c.key, si, sp, di, dp))
    return links


def _resolve_recorded(cfg: Config, insts: list[ResolvedInstance], p: Problems) -> list:
    by_name = {r.name: k for k, r in enumerate(insts)}
    rec: list[tuple[int, Port]] = []
    seen: set[tuple[int, str]] = set()

    def add(i: int, ports: list[Port], key: str, plot: bool = False) -> None:
        for port in ports:
            if plot and port.type == "String":
                p.error(key, f"'{insts[i].name}.{port.name}' is a String; it cannot be plotted")
                continue
            if (i, port.name) not in seen:
                seen.add((i, port.name))
                rec.append((i, port))

    if cfg.outputs.variables is None:
        for k, r in enumerate(insts):
            if r.info is not None:
                add(k, r.info.ports("output"), "outputs")
    else:
        for j, ref in enumerate(cfg.outputs.variables):
            key = f"outputs.variables[{j}]"
            res = _resolve_ref(ref, key, by_name, insts, p)
            if res is not None:
                add(res[0], res[1], key)
    for plot in cfg.plots:
        for j, ref in enumerate(plot.y):
            key = f"{plot.key}.y[{j}]"
            res = _resolve_ref(ref, key, by_name, insts, p)
            if res is not None:
                add(res[0], res[1], key, plot=True)
    for c in cfg.checks:  # a checked signal is recorded
        res = _resolve_ref(c.signal, f"{c.key}.signal", by_name, insts, p)
        if res is not None:
            add(res[0], res[1], f"{c.key}.signal")
    if not rec and insts and all(r.info is not None for r in insts):
        p.warning("outputs", "nothing to record: no instance has outputs")
    return rec


def _warn_set_connected(
    insts: list[ResolvedInstance], links: list[Link], inputs: Any, p: Problems
) -> None:
    """A start value set on an input that a connection (or input file) drives is overwritten."""
    driven = {(lk.dst, lk.dst_port.name): lk.key for lk in links}
    for col in inputs.columns if inputs is not None else []:
        driven[(col.instance, col.port.name)] = col.key
    for i, r in enumerate(insts):
        for port, value, key in r.settings:
            if (i, port.name) in driven:
                p.warning(
                    key,
                    f"start value {value!r} of input '{r.name}.{port.name}' is overwritten by "
                    f"{driven[(i, port.name)]}, which drives it",
                )


MAX_STEPS = 10**10
MAX_RECORDED_VALUES = 2.5e8  # 2 GB of float64


def _defaults_from_fmus(cfg: Config, insts: list[ResolvedInstance], p: Problems) -> None:
    """Fill the [simulation] fields the config left out from the first FMU (in declaration
    order) whose DefaultExperiment gives them; say which one was used."""
    sim = cfg.simulation
    fields = (("start", "startTime"), ("stop", "stopTime"), ("step", "stepSize"))
    for name, attr in fields:
        if name not in sim.from_fmu:
            continue
        src = next(
            (r for r in insts if r.info is not None and attr in r.info.default_experiment), None
        )
        if src is None:
            if name != "start":
                p.error(
                    f"simulation.{name}",
                    f"missing (a number of seconds), and no FMU's DefaultExperiment gives {attr}",
                )
            continue
        value = src.info.default_experiment[attr]
        setattr(sim, name, value)
        p.warning(
            f"simulation.{name}",
            f"not set: {value:g} s from the DefaultExperiment ({attr}) of instance "
            f"'{src.name}' ({src.config.fmu.name})",
        )
    if not sim.from_fmu:
        return
    sim.from_fmu = set()
    if sim.step <= 0 or not math.isfinite(sim.step):
        p.error("simulation.step", f"expected a positive number of seconds, got {sim.step!r}")
    if not sim.stop > sim.start:
        p.error("simulation.stop", f"stop {sim.stop} s must be after start {sim.start} s")


def _check_time_grid(cfg: Config, p: Problems, n_recorded: int) -> tuple[int, int]:
    sim = cfg.simulation
    span = sim.stop - sim.start
    if not span > 0 or not sim.step > 0:
        return 1, 1
    ratio = span / sim.step
    if not ratio <= MAX_STEPS:
        p.error(
            "simulation.step",
            f"the step {sim.step} s gives {ratio:.3g} steps from "
            f"{sim.start} s to {sim.stop} s; at most {MAX_STEPS:.0e} are allowed",
        )
        return 1, 1
    n = round(ratio)
    if n < 1 or abs(n - ratio) > 1e-11 * max(1.0, ratio):
        n = math.ceil(ratio)
        last = sim.stop - (sim.start + (n - 1) * sim.step)
        p.warning(
            "simulation.step",
            f"the step {sim.step} s does not divide stop - start = {span} s "
            f"({ratio:.6g} steps): the last of {n} macro steps is shortened to {last:.6g} s "
            "to end at stop",
        )
    every = 1
    if cfg.outputs.interval is not None:
        r = cfg.outputs.interval / sim.step
        every = round(r) if r < 2 * MAX_STEPS else 0
        if every < 1 or abs(every - r) > 1e-11 * max(1.0, r):
            p.error(
                "outputs.interval",
                f"the interval {cfg.outputs.interval} s is not a whole "
                f"multiple of the step {sim.step} s",
            )
            every = 1
    samples = n // every + 2
    if samples * max(1, n_recorded) > MAX_RECORDED_VALUES:
        p.error(
            "outputs.interval",
            f"{samples} samples of {n_recorded} variables would not fit "
            "in memory; record fewer variables or set a longer outputs.interval",
        )
    return n, every


def _check_capabilities(
    insts: list[ResolvedInstance], n_steps: int, p: Problems, shortened: bool = False
) -> None:
    """What the FMUs' CoSimulation flags forbid: a shortened last step, two instances."""
    by_fmu: dict[Path, list[str]] = {}
    for r in insts:
        if r.info is None:
            continue
        d = r.decimation
        if shortened and not r.info.variable_step:
            p.error(
                "simulation.step",
                f"the last macro step is shortened to end at stop, and FMU {r.info.model_name} "
                f"(instance '{r.name}') cannot change its step size "
                "(canHandleVariableCommunicationStepSize=false); choose a step that divides "
                "stop - start",
            )
        elif d > 1 and n_steps % d and not r.info.variable_step:
            p.error(
                f"{r.config.key}.decimation",
                f"{n_steps} steps are not a multiple of "
                f"{d}, and FMU {r.info.model_name} cannot change its step size "
                "(canHandleVariableCommunicationStepSize=false) for the shortened last step",
            )
        if r.info.only_one_per_process:
            by_fmu.setdefault(r.config.fmu, []).append(r.name)
    for fmu, names in by_fmu.items():
        if len(names) > 1:
            p.error(
                "instances",
                f"instances {', '.join(names)} use {fmu.name}, which can be "
                "instantiated only once per process (canBeInstantiatedOnlyOncePerProcess)",
            )


def validate(
    cfg: Config,
    problems: Problems | None = None,
    infos: dict[str, ComponentInfo] | None = None,
    probe: bool = False,
) -> System:
    """Check ``cfg`` and resolve it; raises :class:`ConfigError` listing every error found.

    ``problems`` carries what loading already found; ``infos`` maps instance names to
    ComponentInfo and replaces reading the FMU files (for mocks). ``probe`` also loads each
    FMU's binary, instantiates it and sets its parameters, without simulating
    (:mod:`cosim.config.probe`), so that a missing binary or a refused value is found here.

    Parameters
    ----------
    cfg : Config
        The loaded config; [simulation] fields it left out are filled in from the FMUs'
        DefaultExperiment (with a warning).
    problems : Problems, optional
        What loading already found; a new collector when None.
    infos : dict of str to ComponentInfo, optional
        Static descriptions by instance name, used instead of reading those FMU files.
    probe : bool, default False
        Also load, instantiate and initialise every FMU (only when no error was found
        before).

    Returns
    -------
    system : System
        The resolved system, its warnings in ``system.warnings``.

    Raises
    ------
    ConfigError
        When any error was found (loading's included), listing every problem.
    """
    p = problems or Problems(cfg.label)
    cache: dict[Path, ComponentInfo] = {}
    insts: list[ResolvedInstance] = []
    for name, ic in cfg.instances.items():
        if infos is not None and name in infos:
            info = infos[name]
        elif ic.fmu.name == "<missing>":
            info = None
        else:
            info = _read_info(ic, p, cache)
        r = ResolvedInstance(name, ic, info)
        if info is not None:
            _resolve_settings(r, p)
        insts.append(r)
    _defaults_from_fmus(cfg, insts, p)
    links = _resolve_links(cfg, insts, p)
    recorded = _resolve_recorded(cfg, insts, p)
    n_steps, every = _check_time_grid(cfg, p, len(recorded))
    sim = cfg.simulation
    span = sim.stop - sim.start
    shortened = (
        sim.step > 0 and abs(n_steps * sim.step - span) > 1e-11 * max(1.0, n_steps) * sim.step
    )
    inputs = None
    if cfg.inputs:
        from cosim.config.inputs import load_inputs

        inputs = load_inputs(cfg, insts, links, n_steps, p)
    _warn_unconnected(insts, links, inputs, p)
    _warn_set_connected(insts, links, inputs, p)

    names = [r.name for r in insts]
    ok = [r.info is not None for r in insts]
    graph = build_graph(
        names,
        [[q.name for q in r.info.ports("output")] if r.info else [] for r in insts],
        [r.info.dependencies if r.info else {} for r in insts],
        [Edge(lk.src, lk.src_port.name, lk.dst, lk.dst_port.name) for lk in links],
        [r.config.feedthrough for r in insts],
        [
            {c.port.name for c in (inputs.columns if inputs else []) if c.instance == k}
            for k in range(len(insts))
        ],
    )
    for loop in graph.loops:
        desc = loop.describe(names)
        stuck = [names[i] for i in loop.instances if ok[i] and not insts[i].info.can_get_set_state]
        if stuck:
            p.error(
                "connections",
                f"algebraic loop {desc}: instance(s) {', '.join(stuck)} "
                "cannot get/set FMU state (canGetAndSetFMUstate=false), so the loop cannot "
                "be iterated; break it, or set feedthrough = false on an instance whose "
                "outputs only change in doStep",
            )
        decs = {insts[i].decimation for i in loop.instances}
        if len(decs) > 1:
            p.error(
                "connections",
                f"algebraic loop {desc}: its instances must have the same "
                f"decimation (they have {sorted(decs)})",
            )
    _check_capabilities(insts, n_steps, p, shortened)
    if probe and not p.errors:  # the FMUs are tried with a config that is valid so far
        from cosim.config.probe import probe_instances

        probe_instances(cfg, insts, p)
    order = cfg.simulation.order
    if order is not None and (sorted(order) != sorted(names) or len(set(order)) != len(order)):
        p.error("simulation.order", f"expected each instance exactly once, {names}, got {order}")
    p.raise_if_errors()
    if order is not None:
        from cosim.config.graph import order_units

        graph.gs_units = order_units(graph.gs_units, [names.index(x) for x in order])
    return System(cfg, insts, links, recorded, graph, n_steps, every, p.warnings, inputs)


def load_and_validate(path: str | Path, probe: bool = False, **overrides: Any) -> System:
    """Load a TOML (or .ssd/.ssp) config, apply CLI-style overrides, validate it (``probe``:
    see :func:`validate`).

    Parameters
    ----------
    path : str or Path
        The config: ``.toml``, or an SSP system description ``.ssd`` / archive ``.ssp``.
    probe : bool, default False
        Also load and initialise every FMU's binary (``robocosim validate``).
    **overrides
        ``stop_time`` [s], ``step`` [s] and ``sets`` (``["inst.var=value"]``), as
        :func:`cosim.config.apply_overrides` takes them.

    Returns
    -------
    system : System
        The validated system.

    Raises
    ------
    ConfigError
        When the file cannot be read or any error is found, listing every problem.
    """
    from cosim.config.schema import apply_overrides

    path = Path(path)
    if path.suffix.lower() in (".ssd", ".ssp"):
        from cosim.config.ssp import load_ssp

        cfg, p = load_ssp(path, step=overrides.get("step"), stop_time=overrides.get("stop_time"))
    else:
        cfg, p = load_config(path)
    if overrides:
        apply_overrides(cfg, p, **overrides)
    if p.errors and not cfg.instances:
        p.raise_if_errors()
    return validate(cfg, p, probe=probe)
