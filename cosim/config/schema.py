"""The co-simulation config: a TOML file read into dataclasses (SSP imports map to them too).

Schema (all times in seconds; see docs/config.md for the long version)::

    [simulation]                # optional: missing fields come from the FMUs' DefaultExperiment
    start = 0.0                 # s, default 0
    stop = 10.0                 # s
    step = 0.001                # s, macro (communication) step; a last partial step ends at stop
    algorithm = "gauss-seidel"  # "jacobi" (default) or "gauss-seidel"
    order = ["human", "plant"]  # optional Gauss-Seidel order (default: from the graph)
    loop_tolerance = 1e-10      # algebraic loops: |change| <= tol * (1 + |value|)
    loop_max_iterations = 100
    input_derivatives = "auto"  # "off" (default): values held; "auto": pass output
                                # derivatives where the FMUs can (cosim/engine/derivatives.py)
    call_timeout = 10.0         # s of wall time one FMI call may take (default: no limit)
    allow_non_finite = false    # true lets NaN / infinite outputs through (default: run fails)

    [instances.plant]           # instance name: a Python identifier
    fmu = "../build/fmus/RobotPlant.fmu"   # relative to this file
    decimation = 1              # steps every k-th macro step with step k*h (multi-rate)
    feedthrough = false         # optional: override the FMU's declared output dependencies
    [instances.plant.parameters]          # set before initialisation: parameters and start values
    q0 = [0.0, -1.57, 1.57, 0.0, 0.0, 0.0] # a list sets the structured names q0[1]..q0[n]
    robot = "kr5"               # a catalog name, or a robot file relative to this file

    connections = [             # source output -> target input; must come before any [table]
        "plant.q -> ntsm.q",    # vector shorthand: q[1]..q[n] -> q[1]..q[n]
        "plant.x[1] -> human.x[1]",
    ]
    # or, anywhere in the file:  [[connection]]  from = "plant.q"  to = "ntsm.q"

    [outputs]
    variables = ["plant.q", "human.f[1]"]   # default: every output of every instance
    interval = 0.01             # s, a multiple of the step (default: every step)
    file = "results.csv"        # relative to the output directory; a .npz is written beside it

    [[plots]]
    file = "q.png"
    y = ["plant.q"]
    title = "Joint angles"
    ylabel = "rad"

    [[inputs]]                  # input signals from a CSV: time + inst.var [unit] columns
    file = "u.csv"
    interpolation = "hold"      # or "linear" (Real inputs only)

    [[checks]]                  # evaluated after `robocosim run` (see cosim.results.checks)
    signal = "plant.q[1]"
    max_abs = 3.2               # or final = ..., rms = ..., reference = "ref.csv"

:func:`load_config` checks keys and value types and reports every problem at once
(:class:`cosim.common.problems.ConfigError`); checks against the FMUs are in
:mod:`cosim.config.validate`.

Examples
--------
Parsing checks only the file itself (no FMU is opened); every mistake is listed:

>>> import tomllib
>>> from pathlib import Path
>>> from cosim.config import config_from_dict
>>> text = '''
... connections = ["plant.q -> ntsm.q"]
... [simulation]
... stop = 2.0
... step = 0.01
... algoritm = "gauss-seidel"
... [instances.plant]
... fmu = "RobotPlant.fmu"
... decimation = 0
... '''
>>> cfg, problems = config_from_dict(tomllib.loads(text), Path("/cfg/hri.toml"))
>>> cfg.simulation.stop, cfg.simulation.step, cfg.simulation.algorithm
(2.0, 0.01, 'jacobi')
>>> cfg.instances["plant"].fmu.as_posix(), cfg.connections[0].source
('/cfg/RobotPlant.fmu', 'plant.q')
>>> for problem in problems.errors:
...     print(problem)
hri.toml: simulation.algoritm: unknown key (did you mean 'algorithm'?); expected one of (...)
hri.toml: instances.plant.decimation: expected an integer >= 1, got 0
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

from cosim.common.problems import Problems, suggest

Value = float | int | bool | str | list

ALGORITHMS = ("jacobi", "gauss-seidel")
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
REF_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\.(\S+)$")
TOP_KEYS = (
    "simulation",
    "instances",
    "connections",
    "connection",
    "outputs",
    "plots",
    "inputs",
    "checks",
)
SIM_KEYS = (
    "start",
    "stop",
    "step",
    "algorithm",
    "order",
    "loop_tolerance",
    "loop_max_iterations",
    "input_derivatives",
    "call_timeout",
    "allow_non_finite",
)
#: values of ``[simulation] input_derivatives`` (cosim.engine.derivatives)
INPUT_DERIVATIVES = ("auto", "off")
INSTANCE_KEYS = ("fmu", "decimation", "feedthrough", "parameters")
OUTPUT_KEYS = ("variables", "interval", "file")
PLOT_KEYS = ("file", "y", "title", "ylabel")


@dataclass
class InstanceConfig:
    """One FMU instance (``[instances.NAME]``).

    Parameters
    ----------
    name : str
        The instance name, a Python identifier (``"plant"``).
    fmu : Path
        The FMU file, absolute (resolved against the config's folder).
    parameters : dict of str to Value
        Values set before initialisation (parameters and start values), by variable name; a
        list sets the structured names ``name[1]..name[n]``. Default: none.
    decimation : int, default 1
        The instance steps every ``decimation``-th macro step with a step of
        ``decimation * h`` (multi-rate).
    feedthrough : bool, optional
        Overrides the FMU's declared output dependencies: True makes every output depend on
        every input, False on none; None (default) keeps what the FMU declares.
    key : str, default ""
        Where the instance is in the config (``"instances.plant"``), for messages.
    parameter_keys : dict of str to str
        For values that did not come from the file (``--set``), where they came from, so
        messages name the option rather than a key.
    """

    name: str
    fmu: Path
    parameters: dict[str, Value] = field(default_factory=dict)
    decimation: int = 1
    feedthrough: bool | None = None
    key: str = ""
    parameter_keys: dict[str, str] = field(default_factory=dict)  # where a value came from


@dataclass
class ConnectionConfig:
    """``source -> target`` as written (``inst.var``; vectors expanded by validation).

    Parameters
    ----------
    source : str
        The output, ``"instance.variable"`` (a vector's base name or a range allowed).
    target : str
        The input, ``"instance.variable"``.
    key : str, default ""
        Where it is in the config (``"connections[3]"`` or ``"connection[0]"``).
    convert : bool, default False
        Allows a connection between different FMI types (see docs/config.md).
    """

    source: str
    target: str
    key: str = ""
    convert: bool = False


@dataclass
class InputFileConfig:
    """``[[inputs]]``: a CSV of input signals (time + ``inst.var [unit]`` columns).

    Parameters
    ----------
    file : Path
        The CSV file, resolved against the config's folder.
    interpolation : str, default "hold"
        ``"hold"`` (sample-and-hold: the last row at or before t) or ``"linear"`` (Real
        inputs only).
    key : str, default ""
        Where it is in the config (``"inputs[0]"``).
    """

    file: Path
    interpolation: str = "hold"
    key: str = ""


@dataclass
class CheckConfig:
    """``[[checks]]``: one signal checked after a run, against a reference file or bounds.

    At least one of ``reference``, ``max_abs``, ``final`` and ``rms`` is given; every one given
    must hold (see :mod:`cosim.results.checks`). Bounds are in the signal's own unit.

    Parameters
    ----------
    signal : str
        The recorded signal, ``"instance.variable"``.
    reference : Path, optional
        A results file to compare with (as ``robocosim compare``), resolved against the
        config's folder; None for none.
    rtol : float, default 1e-6
        Relative tolerance of the reference comparison.
    atol : float, default 1e-12
        Absolute tolerance of the reference comparison.
    max_abs : float, optional
        Bound on ``max |y|`` over the run.
    final : float, optional
        Expected value at the end time.
    rms : float, optional
        Bound on ``sqrt(mean(y^2))`` over the recorded samples.
    tolerance : float, default 1e-9
        For ``final``: ``|y(t_end) - final| <= tolerance``.
    key : str, default ""
        Where it is in the config (``"checks[0]"``).
    """

    signal: str
    reference: Path | None = None
    rtol: float = 1e-6
    atol: float = 1e-12
    max_abs: float | None = None
    final: float | None = None
    rms: float | None = None
    tolerance: float = 1e-9  # for ``final``: |value - final| <= tolerance
    key: str = ""


@dataclass
class SimulationConfig:
    """``[simulation]``: the time grid and the master algorithm.

    Parameters
    ----------
    start : float, default 0.0
        Start time [s].
    stop : float, default 1.0
        Stop time [s], after ``start``.
    step : float, default 1e-3
        Macro (communication) step h [s]; a last partial step ends at ``stop``.
    algorithm : str, default "jacobi"
        ``"jacobi"`` or ``"gauss-seidel"``.
    order : list of str, optional
        The Gauss-Seidel order of the instances; None (default) takes it from the graph.
    loop_tolerance : float, default 1e-10
        Algebraic loops converge when every ``|change| <= tol * (1 + |value|)``.
    loop_max_iterations : int, default 100
        Iterations allowed per algebraic loop and macro step.
    input_derivatives : str, default "off"
        ``"auto"``: a connection passes the first derivative of its source output to the
        target where the source provides it and the target interpolates its inputs
        (:mod:`cosim.engine.derivatives`); ``"off"``: values only (zero-order hold), so that turning
        it on is a choice (it changes the numbers of every such connection).
    call_timeout : float, optional
        Wall time [s] one FMI call may take before ``robocosim run`` ends the run as failed;
        None (default) sets no limit.
    allow_non_finite : bool, default False
        Let NaN and infinite Real outputs through; by default such a value fails the run.
    from_fmu : set of str
        The fields the config left out, to be taken from the FMUs' DefaultExperiment during
        validation (of ``"start"``, ``"stop"``, ``"step"``).
    """
    start: float = 0.0
    stop: float = 1.0
    step: float = 1e-3
    algorithm: str = "jacobi"
    order: list[str] | None = None
    loop_tolerance: float = 1e-10
    loop_max_iterations: int = 100
    input_derivatives: str = "off"
    call_timeout: float | None = None
    allow_non_finite: bool = False
    #: fields the config left out, to be taken from the FMUs' DefaultExperiment (validation)
    from_fmu: set[str] = field(default_factory=set)


@dataclass
class OutputConfig:
    """``[outputs]``: what is recorded, how often, and where.

    Parameters
    ----------
    variables : list of str, optional
        The recorded signals, ``"instance.variable"`` (any type; vector names expand); None
        (default) records every output of every instance. Plotted and checked signals are
        recorded as well.
    interval : float, optional
        Recording interval [s], a multiple of the step; None (default) records every step.
    file : str, default "results.csv"
        The CSV file, relative to the output directory (a ``.npz`` is written beside it).
    """
    variables: list[str] | None = None
    interval: float | None = None
    file: str = "results.csv"


@dataclass
class PlotConfig:
    """``[[plots]]``: one PNG of recorded signals against time.

    Parameters
    ----------
    file : str
        The PNG file, relative to the output directory.
    y : list of str
        The signals plotted, ``"instance.variable"`` (vector base names allowed).
    title : str, default ""
        The plot's title.
    ylabel : str, default ""
        The y axis label (the unit, e.g. ``"rad"``).
    key : str, default ""
        Where it is in the config (``"plots[0]"``).
    """
    file: str
    y: list[str]
    title: str = ""
    ylabel: str = ""
    key: str = ""


@dataclass
class Config:
    """A whole co-simulation, as read from one file.

    Parameters
    ----------
    path : Path
        The file it came from (named in every message).
    instances : dict of str to InstanceConfig
        The FMU instances by name, in file order.
    connections : list of ConnectionConfig
        The connections as written (``connections`` list first, then ``[[connection]]``).
    simulation : SimulationConfig
        Time grid and algorithm.
    outputs : OutputConfig
        What is recorded (default: every output of every instance, every step).
    plots : list of PlotConfig
        The ``[[plots]]`` (default none).
    inputs : list of InputFileConfig
        The ``[[inputs]]`` CSV files (default none).
    checks : list of CheckConfig
        The ``[[checks]]`` (default none).
    """

    path: Path
    instances: dict[str, InstanceConfig]
    connections: list[ConnectionConfig]
    simulation: SimulationConfig
    outputs: OutputConfig = field(default_factory=OutputConfig)
    plots: list[PlotConfig] = field(default_factory=list)
    inputs: list[InputFileConfig] = field(default_factory=list)
    checks: list[CheckConfig] = field(default_factory=list)

    @property
    def label(self) -> str:
        """The config file's name (``"hri.toml"``), as messages name it."""
        return self.path.name


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _finite(v: Any) -> bool:
    return _is_number(v) and math.isfinite(v)


def _check_keys(p: Problems, key: str, table: dict, allowed: tuple[str, ...]) -> None:
    for k in table:
        if k not in allowed:
            where = f"{key}.{k}" if key else str(k)
            hint = ""
            if key and k in TOP_KEYS:
                hint = (
                    f"; '{k}' belongs at the top level: in TOML, top-level keys must come "
                    "before the first [table]"
                )
            p.error(
                where, f"unknown key{suggest(str(k), allowed)}; expected one of {allowed}" + hint
            )


def _table(p: Problems, key: str, v: Any) -> dict:
    if not isinstance(v, dict):
        p.error(key, f"expected a table, got {type(v).__name__} {v!r:.60}")
        return {}
    return v


def _number(p: Problems, key: str, v: Any, *, positive: bool = False) -> float | None:
    if not _finite(v):
        p.error(key, f"expected a finite number, got {v!r:.60}")
        return None
    if positive and v <= 0:
        p.error(key, f"expected a positive number, got {v!r}")
        return None
    return float(v)


def _string_list(p: Problems, key: str, v: Any) -> list[str] | None:
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        p.error(key, f"expected a list of strings, got {v!r:.60}")
        return None
    return list(v)


def _parse_simulation(p: Problems, raw: Any) -> SimulationConfig:
    sim = SimulationConfig(from_fmu={"start", "stop", "step"})
    if raw is None:
        return sim  # every field from the FMUs' DefaultExperiment (cosim.config.validate)
    t = _table(p, "simulation", raw)
    _check_keys(p, "simulation", t, SIM_KEYS)
    sim.from_fmu -= set(t)
    if "start" in t and (v := _number(p, "simulation.start", t["start"])) is not None:
        sim.start = v
    if "stop" in t and (v := _number(p, "simulation.stop", t["stop"])) is not None:
        sim.stop = v
    if "step" in t and (v := _number(p, "simulation.step", t["step"], positive=True)) is not None:
        sim.step = v
    if "algorithm" in t:
        a = t["algorithm"]
        if a not in ALGORITHMS:
            hint = suggest(a, ALGORITHMS) if isinstance(a, str) else ""
            p.error("simulation.algorithm", f"expected one of {ALGORITHMS}, got {a!r:.60}{hint}")
        else:
            sim.algorithm = a
    if "order" in t:
        sim.order = _string_list(p, "simulation.order", t["order"])
    if "loop_tolerance" in t:
        v = _number(p, "simulation.loop_tolerance", t["loop_tolerance"], positive=True)
        if v is not None:
            sim.loop_tolerance = v
    if "loop_max_iterations" in t:
        v = t["loop_max_iterations"]
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            p.error("simulation.loop_max_iterations", f"expected an integer >= 1, got {v!r:.60}")
        else:
            sim.loop_max_iterations = v
    if "input_derivatives" in t:
        v = t["input_derivatives"]
        if v not in INPUT_DERIVATIVES:
            p.error("simulation.input_derivatives", f"expected one of {INPUT_DERIVATIVES}, got "
                    f"{v!r:.60}")
        else:
            sim.input_derivatives = v
    if "call_timeout" in t:
        v = _number(p, "simulation.call_timeout", t["call_timeout"], positive=True)
        if v is not None:
            sim.call_timeout = v
    if "allow_non_finite" in t:
        v = t["allow_non_finite"]
        if not isinstance(v, bool):
            p.error("simulation.allow_non_finite", f"expected true or false, got {v!r:.60}")
        else:
            sim.allow_non_finite = v
    stop_ok = "stop" in t and _finite(t["stop"])
    start_ok = "start" not in t or _finite(t["start"])
    if stop_ok and start_ok and sim.stop <= sim.start:
        p.error("simulation.stop", f"stop {sim.stop} s must be after start {sim.start} s")
    return sim


def _valid_value(v: Any) -> bool:
    if isinstance(v, bool | str | int):
        return True
    if isinstance(v, float):
        return math.isfinite(v)
    if isinstance(v, list):  # a vector, or the rows of an FMI 3.0 2-D array (equal lengths)
        if v and all(isinstance(x, list) for x in v):
            return len({len(x) for x in v}) == 1 and all(_valid_value(x) for x in v)
        return (
            len(v) > 0
            and all(isinstance(x, bool | str | int | float) for x in v)
            and all(_valid_value(x) for x in v)
        )
    return False


#: A String parameter whose value ends in one of these names a file (a robot file,
#: ``robot = "robots/my_kr5.toml"``): a relative one is taken relative to the config file.
FILE_SUFFIXES = (".toml",)


def _config_relative(value: Any, base: Path) -> Any:
    """``value``, or the absolute path of the file it names relative to ``base``."""
    if isinstance(value, str) and value.lower().endswith(FILE_SUFFIXES):
        path = Path(value).expanduser()
        if not path.is_absolute():
            return str((base / path).resolve())
    return value


def _parse_instances(p: Problems, raw: Any, base: Path) -> dict[str, InstanceConfig]:
    out: dict[str, InstanceConfig] = {}
    if raw is None:
        p.error("instances", "missing: at least one [instances.NAME] table with an fmu path")
        return out
    t = _table(p, "instances", raw)
    for name, body in t.items():
        key = f"instances.{name}"
        if not NAME_RE.match(str(name)):
            p.error(key, "instance names must be identifiers (letters, digits, _)")
            continue
        b = _table(p, key, body)
        if not isinstance(body, dict):
            continue
        _check_keys(p, key, b, INSTANCE_KEYS)
        fmu = b.get("fmu")
        if not isinstance(fmu, str) or not fmu:
            p.error(f"{key}.fmu", f"expected a path to an .fmu file, got {fmu!r:.60}")
            fmu_path = Path("<missing>")
        else:
            fmu_path = (base / fmu).resolve()
        inst = InstanceConfig(name=name, fmu=fmu_path, key=key)
        if "decimation" in b:
            d = b["decimation"]
            if not isinstance(d, int) or isinstance(d, bool) or d < 1:
                p.error(f"{key}.decimation", f"expected an integer >= 1, got {d!r:.60}")
            else:
                inst.decimation = d
        if "feedthrough" in b:
            f = b["feedthrough"]
            if not isinstance(f, bool):
                p.error(f"{key}.feedthrough", f"expected true or false, got {f!r:.60}")
            else:
                inst.feedthrough = f
        params = _table(p, f"{key}.parameters", b.get("parameters", {}))
        for pname, value in params.items():
            if not _valid_value(value):
                p.error(
                    f"{key}.parameters.{pname}",
                    f"expected a number, boolean, string or non-empty list of them, "
                    f"got {value!r:.60}",
                )
            else:
                inst.parameters[str(pname)] = _config_relative(value, base)
        out[name] = inst
    if not out and isinstance(raw, dict) and not p.errors:
        p.error("instances", "no instances defined")
    return out


def _parse_ref(p: Problems, key: str, ref: Any) -> str | None:
    if not isinstance(ref, str) or not REF_RE.match(ref.strip()):
        p.error(key, f"expected 'instance.variable', got {ref!r:.60}")
        return None
    return ref.strip()


def _parse_connections(p: Problems, data: dict) -> list[ConnectionConfig]:
    conns: list[ConnectionConfig] = []
    raw = data.get("connections", [])
    if not isinstance(raw, list):
        p.error("connections", f"expected a list of 'a.y -> b.u' strings, got {raw!r:.60}")
        raw = []
    for i, c in enumerate(raw):
        key = f"connections[{i}]"
        conv = False
        if isinstance(c, str):
            parts = c.split("->")
            if len(parts) != 2:
                p.error(key, f"expected 'source.output -> target.input', got {c!r:.80}")
                continue
            src, dst = (_parse_ref(p, key, s) for s in parts)
        elif isinstance(c, dict):
            _check_keys(p, key, c, ("from", "to", "convert"))
            src, dst = _parse_ref(p, key, c.get("from")), _parse_ref(p, key, c.get("to"))
            conv = c.get("convert", False) is True
        else:
            p.error(key, f"expected 'source.output -> target.input', got {c!r:.60}")
            continue
        if src and dst:
            conns.append(ConnectionConfig(src, dst, key, conv))
    raw2 = data.get("connection", [])
    if not isinstance(raw2, list):
        p.error("connection", "expected [[connection]] tables with from and to")
        raw2 = []
    for i, c in enumerate(raw2):
        key = f"connection[{i}]"
        c = _table(p, key, c)
        _check_keys(p, key, c, ("from", "to", "convert"))
        src, dst = _parse_ref(p, key, c.get("from")), _parse_ref(p, key, c.get("to"))
        conv = c.get("convert", False)
        if not isinstance(conv, bool):
            p.error(f"{key}.convert", f"expected true or false, got {conv!r:.60}")
            conv = False
        if src and dst:
            conns.append(ConnectionConfig(src, dst, key, conv))
    return conns


def _parse_inputs(p: Problems, raw: Any, base: Path) -> list[InputFileConfig]:
    out: list[InputFileConfig] = []
    if raw is None:
        return out
    if not isinstance(raw, list):
        p.error("inputs", "expected [[inputs]] tables with a file")
        return out
    for i, body in enumerate(raw):
        key = f"inputs[{i}]"
        b = _table(p, key, body)
        _check_keys(p, key, b, ("file", "interpolation"))
        f = b.get("file")
        if not isinstance(f, str) or not f.endswith(".csv"):
            p.error(f"{key}.file", f"expected a CSV file name, got {f!r:.60}")
            continue
        mode = b.get("interpolation", "hold")
        if mode not in ("hold", "linear"):
            p.error(f"{key}.interpolation", f"expected 'hold' or 'linear', got {mode!r:.60}")
            continue
        out.append(InputFileConfig((base / f).resolve(), mode, key))
    return out


CHECK_KEYS = ("signal", "reference", "rtol", "atol", "max_abs", "final", "rms", "tolerance")


def _parse_checks(p: Problems, raw: Any, base: Path) -> list[CheckConfig]:
    out: list[CheckConfig] = []
    if raw is None:
        return out
    if not isinstance(raw, list):
        p.error("checks", "expected [[checks]] tables with a signal")
        return out
    for i, body in enumerate(raw):
        key = f"checks[{i}]"
        b = _table(p, key, body)
        _check_keys(p, key, b, CHECK_KEYS)
        sig = b.get("signal")
        if not isinstance(sig, str) or not REF_RE.match(sig):
            p.error(f"{key}.signal", f"expected 'instance.variable', got {sig!r:.60}")
            continue
        c = CheckConfig(sig, key=key)
        ref = b.get("reference")
        if ref is not None:
            if not isinstance(ref, str):
                p.error(f"{key}.reference", f"expected a results file path, got {ref!r:.60}")
            else:
                c.reference = (base / ref).resolve()
        for name in ("rtol", "atol", "max_abs", "rms", "tolerance"):
            if name in b and (v := _number(p, f"{key}.{name}", b[name])) is not None:
                if v < 0:
                    p.error(f"{key}.{name}", f"expected a number >= 0, got {v!r}")
                else:
                    setattr(c, name, v)
        if "final" in b and (v := _number(p, f"{key}.final", b["final"])) is not None:
            c.final = v
        if c.reference is None and c.max_abs is None and c.final is None and c.rms is None:
            p.error(key, "expected a reference file or a bound (max_abs, final or rms)")
            continue
        out.append(c)
    return out


def _escapes(name: str) -> str | None:
    """Why an output file name would be written outside the output folder (None if it stays)."""
    pure = PurePosixPath(name.replace("\\", "/"))
    if pure.is_absolute() or re.match(r"^[A-Za-z]:", name):
        return f"{name!r} is an absolute path; expected a path inside the output folder"
    if ".." in pure.parts:
        return f"{name!r} contains '..'; expected a path inside the output folder"
    return None


def _parse_outputs(p: Problems, raw: Any, sim: SimulationConfig) -> OutputConfig:
    out = OutputConfig()
    if raw is None:
        return out
    t = _table(p, "outputs", raw)
    _check_keys(p, "outputs", t, OUTPUT_KEYS)
    if "variables" in t:
        out.variables = _string_list(p, "outputs.variables", t["variables"])
        for i, v in enumerate(out.variables or []):
            if not REF_RE.match(v):
                p.error(f"outputs.variables[{i}]", f"expected 'instance.variable', got {v!r:.60}")
    if "interval" in t:
        out.interval = _number(p, "outputs.interval", t["interval"], positive=True)
    if "file" in t:
        f = t["file"]
        if not isinstance(f, str) or not f.endswith(".csv"):
            p.error("outputs.file", f"expected a file name ending in .csv, got {f!r:.60}")
        elif (why := _escapes(f)) is not None:
            p.error("outputs.file", why)
        else:
            out.file = f
    return out


def _parse_plots(p: Problems, raw: Any) -> list[PlotConfig]:
    plots: list[PlotConfig] = []
    if raw is None:
        return plots
    if not isinstance(raw, list):
        p.error("plots", "expected [[plots]] tables")
        return plots
    for i, body in enumerate(raw):
        key = f"plots[{i}]"
        b = _table(p, key, body)
        if not isinstance(body, dict):
            continue
        _check_keys(p, key, b, PLOT_KEYS)
        f = b.get("file")
        if not isinstance(f, str) or not f.endswith(".png"):
            p.error(f"{key}.file", f"expected a file name ending in .png, got {f!r:.60}")
            continue
        if (why := _escapes(f)) is not None:
            p.error(f"{key}.file", why)
            continue
        y = _string_list(p, f"{key}.y", b.get("y"))
        if not y:
            if y is not None:
                p.error(f"{key}.y", "expected at least one variable")
            continue
        title, ylabel = b.get("title", ""), b.get("ylabel", "")
        for k, v in (("title", title), ("ylabel", ylabel)):
            if not isinstance(v, str):
                p.error(f"{key}.{k}", f"expected a string, got {v!r:.60}")
        plots.append(PlotConfig(f, y, str(title), str(ylabel), key))
    return plots


def config_from_dict(data: Any, path: Path) -> tuple[Config, Problems]:
    """Build a Config from parsed TOML data; returns it with every problem found.

    Parameters
    ----------
    data : dict
        The parsed TOML document (``tomllib.loads``) or an equivalent dict (SSP import).
    path : Path
        The file the data came from: relative paths (FMUs, inputs, references) are resolved
        against its folder, and messages name it.

    Returns
    -------
    config : Config
        The config, with defaults where a value was missing or wrong.
    problems : Problems
        Every problem found (unknown keys, wrong types, out-of-range values); the caller
        decides when to raise.
    """
    p = Problems(path.name)
    if not isinstance(data, dict):
        p.error("", "expected a TOML document")
        data = {}
    _check_keys(p, "", data, TOP_KEYS)
    sim = _parse_simulation(p, data.get("simulation"))
    instances = _parse_instances(p, data.get("instances"), path.parent)
    conns = _parse_connections(p, data)
    outputs = _parse_outputs(p, data.get("outputs"), sim)
    plots = _parse_plots(p, data.get("plots"))
    inputs = _parse_inputs(p, data.get("inputs"), path.parent)
    checks = _parse_checks(p, data.get("checks"), path.parent)
    cfg = Config(path, instances, conns, sim, outputs, plots, inputs, checks)
    return cfg, p


def load_config(path: str | Path) -> tuple[Config, Problems]:
    """Read a TOML config. Returns (config, problems); the caller decides when to raise.

    Use :func:`cosim.config.validate.load_and_validate` to get a checked, runnable system.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    config : Config
        The config (empty when the file cannot be read or is not TOML).
    problems : Problems
        Every problem found, including "cannot read the file" and "not valid TOML".
    """
    path = Path(path)
    p = Problems(path.name)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        p.error("", f"cannot read the file: {e}")
        return Config(path, {}, [], SimulationConfig()), p
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        p.error("", f"not valid TOML: {e}")
        return Config(path, {}, [], SimulationConfig()), p
    return config_from_dict(data, path)


def parse_value(text: str) -> Value:
    """A ``--set`` value: a TOML literal (number, true/false, [list], "string") or a bare string.

    Parameters
    ----------
    text : str
        The text after ``=`` in ``--set inst.var=value``.

    Returns
    -------
    value : float, int, bool, str or list
        The TOML value, or ``text`` itself when it is not a TOML literal.

    Examples
    --------
    >>> parse_value("[0.0, 1.5]"), parse_value("true"), parse_value("kr5")
    ([0.0, 1.5], True, 'kr5')
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(
    cfg: Config,
    p: Problems,
    *,
    stop_time: float | None = None,
    step: float | None = None,
    sets: list[str] | None = None,
) -> None:
    """Apply command-line overrides (``--stop-time``, ``--step``, ``--set inst.var=value``).

    ``cfg`` is changed in place; a given stop time or step is taken instead of the FMUs'
    DefaultExperiment. Bad values are collected in ``p`` under the option's name.

    Parameters
    ----------
    cfg : Config
        The config to change.
    p : Problems
        The collector for bad overrides.
    stop_time : float, optional
        New stop time [s], after the start time.
    step : float, optional
        New macro step [s], positive.
    sets : list of str, optional
        ``"inst.var=value"`` assignments (value as :func:`parse_value` reads it), added to
        the instance's parameters.
    """
    if stop_time is not None:
        if not _finite(stop_time) or stop_time <= cfg.simulation.start:
            p.error("--stop-time", f"expected a time after start {cfg.simulation.start} s")
        else:
            cfg.simulation.stop = float(stop_time)
            cfg.simulation.from_fmu.discard("stop")
    if step is not None:
        if not _finite(step) or step <= 0:
            p.error("--step", f"expected a positive number of seconds, got {step!r}")
        else:
            cfg.simulation.step = float(step)
            cfg.simulation.from_fmu.discard("step")
    for s in sets or []:
        key = f"--set {s!r}"
        lhs, sep, rhs = s.partition("=")
        m = REF_RE.match(lhs.strip())
        if not sep or not m:
            p.error(key, "expected instance.variable=value")
            continue
        inst, var = m.groups()
        if inst not in cfg.instances:
            p.error(key, f"no instance '{inst}'{suggest(inst, cfg.instances)}")
            continue
        value = parse_value(rhs.strip())
        if not _valid_value(value):
            p.error(key, f"bad value {rhs!r}")
            continue
        cfg.instances[inst].parameters[var] = value
        cfg.instances[inst].parameter_keys[var] = key
