"""SSP 1.0 import: ``.ssd`` system structures and ``.ssp`` archives -> our Config.

Import reads one ``ssd:System``: ``Elements/Component`` (FMU ``source`` relative to the .ssd, or
to the archive root for .ssp), ``Connections/Connection`` between components,
``ParameterBindings`` (inline ``ssv:ParameterSet`` or an external ``.ssv`` file named by
``source``, with Real/Integer/Boolean/String values; a binding ``prefix`` is prepended), and
``DefaultExperiment`` start/stop. What SSP 1.0 cannot say (step, algorithm, decimation,
recorded variables) travels in an annotation of type ``org.robocosim.settings`` (JSON text);
without it the step is OMSimulator's (``org.openmodelica`` annotation, ``oms:FixedStepMaster
stepSize``), else ``--step`` must give it. Not supported (reported by name): nested systems,
system-level connectors, connection transformations, parameter mappings.

Export is :mod:`cosim.config.ssp_export`.

Examples
--------
A round trip of a validated mock system through an ``.ssd`` in a temporary folder: the vector
connection comes back as its scalar elements, the parameter and the settings SSP cannot say
(step, algorithm) come back from the parameter set and the annotation.

>>> import tempfile
>>> from pathlib import Path
>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.config.ssp import load_ssp
>>> from cosim.config.ssp_export import export_ssd
>>> parts = {"src": MockComponent("Source", outputs={"y[1]": 0.0, "y[2]": 0.0},
...                               parameters={"k": 1.0}),
...          "sink": MockComponent("Sink", inputs={"u[1]": 0.0, "u[2]": 0.0})}
>>> system = mock_system(parts, ["src.y -> sink.u"], stop=2.0, step=0.01,
...                      algorithm="gauss-seidel", parameters={"src": {"k": 3.0}})
>>> with tempfile.TemporaryDirectory() as tmp:
...     cfg, problems = load_ssp(export_ssd(system, Path(tmp, "chain.ssd")))
>>> problems.items, list(cfg.instances), cfg.instances["src"].parameters
([], ['src', 'sink'], {'k': 3.0})
>>> [(c.source, c.target) for c in cfg.connections]
[('src.y[1]', 'sink.u[1]'), ('src.y[2]', 'sink.u[2]')]
>>> cfg.simulation.stop, cfg.simulation.step, cfg.simulation.algorithm
(2.0, 0.01, 'gauss-seidel')
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from cosim.common.problems import Problems
from cosim.config.schema import (
    Config,
    ConnectionConfig,
    InstanceConfig,
    OutputConfig,
    SimulationConfig,
    _parse_outputs,
    _parse_simulation,
)

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
ANNOTATION = "org.robocosim.settings"
SETTINGS_NS = "urn:org.robocosim:settings"
SETTINGS_TAG = f"{{{SETTINGS_NS}}}Settings"
#: OMSimulator's vendor annotation type and the namespace its ``oms:`` elements use
OMS_ANNOTATION = "org.openmodelica"
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)
ET.register_namespace("rcs", SETTINGS_NS)
ET.register_namespace("oms", OMS_NS)


def qname(tag: str) -> str:
    """A prefixed SSP name as ElementTree writes it.

    Parameters
    ----------
    tag : str
        ``"prefix:Name"`` with a prefix of :data:`NS` (``"ssd:System"``).

    Returns
    -------
    name : str
        ``"{namespace}Name"``.
    """
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def load_ssp(
    path: str | Path, step: float | None = None, stop_time: float | None = None
) -> tuple[Config, Problems]:
    """Read an ``.ssp`` archive or ``.ssd`` file into a Config (with the problems found).

    ``step`` / ``stop_time`` (s) stand in for what the SSD does not say (command-line values).

    An ``.ssp`` is checked against the archive limits (:mod:`cosim.fmi.archive`) and extracted
    into a temporary folder removed at exit.

    Parameters
    ----------
    path : str or Path
        The ``.ssp`` archive or ``.ssd`` file.
    step : float, optional
        Macro step [s] (``--step``), needed for an SSD without the robocosim annotation.
    stop_time : float, optional
        Stop time [s] (``--stop-time``), overriding the DefaultExperiment's.

    Returns
    -------
    config : Config
        The system as a Config (empty when the file cannot be read).
    problems : Problems
        Every problem found, unsupported SSP features named; the caller decides when to
        raise.
    """
    path = Path(path)
    p = Problems(path.name)
    root_dir = path.parent
    ssd = path
    if path.suffix.lower() == ".ssp":
        from cosim.fmi.archive import ArchiveError, extract, temp_folder

        try:
            tmp = extract(path, temp_folder("ssp"))
        except ArchiveError as e:
            p.error("", f"cannot open the SSP archive: {e}")
            return _empty(path), p
        root_dir = Path(tmp)
        ssd = root_dir / "SystemStructure.ssd"
        if not ssd.is_file():
            p.error("", "the archive has no SystemStructure.ssd at its root")
            return _empty(path), p
    try:
        tree = ET.parse(ssd)
    except (OSError, ET.ParseError) as e:
        p.error("", f"cannot read the SSD XML: {e}")
        return _empty(path), p
    root = tree.getroot()
    if root.tag != qname("ssd:SystemStructureDescription"):
        p.error("", f"expected an ssd:SystemStructureDescription root element, got {root.tag}")
        return _empty(path), p
    system = root.find("ssd:System", NS)
    if system is None:
        p.error("System", "missing ssd:System")
        return _empty(path), p
    settings = _read_settings(root, p)
    cfg = Config(path, {}, [], SimulationConfig(), OutputConfig())
    _read_components(system, root_dir, settings, cfg, p)
    _read_connections(system, cfg, p)
    _read_moved_connections(settings, cfg, p)
    _read_experiment(root, settings, cfg, p, step, stop_time, _oms_step(system, p))
    return cfg, p


def _empty(path: Path) -> Config:
    return Config(path, {}, [], SimulationConfig())


def _read_settings(root: ET.Element, p: Problems) -> dict[str, Any]:
    for ann in root.iter(qname("ssc:Annotation")):
        if ann.get("type") == ANNOTATION:
            child = ann.find(SETTINGS_TAG)
            text = child.text if child is not None else ann.text
            try:
                data = json.loads((text or "").strip() or "{}")
            except json.JSONDecodeError as e:
                p.error(f"Annotation[{ANNOTATION}]", f"not valid JSON: {e}")
                return {}
            if not isinstance(data, dict):
                p.error(f"Annotation[{ANNOTATION}]", "expected a JSON object")
                return {}
            return data
    return {}


def _value(el: ET.Element) -> Any:
    kind = el.tag.split("}")[-1]
    v = el.get("value")
    if v is None:
        raise ValueError(f"ssv:{kind} has no value attribute")
    if kind == "Real":
        x = float(v)
        if not math.isfinite(x):
            raise ValueError(f"ssv:Real value {v!r} is not a finite number")
        return x
    if kind in ("Integer", "Enumeration"):
        return int(v)
    if kind == "Boolean":
        if v not in ("true", "false", "1", "0"):
            raise ValueError(f"bad Boolean {v!r}")
        return v in ("true", "1")
    return v


def _read_components(system, root_dir, settings, cfg, p) -> None:
    if system.find("ssd:Elements/ssd:System", NS) is not None:
        p.error("System/Elements/System", "nested systems are not supported")
    per = settings.get("instances", {}) if isinstance(settings.get("instances"), dict) else {}
    for k, comp in enumerate(system.findall("ssd:Elements/ssd:Component", NS)):
        name = comp.get("name")
        key = f"Elements/Component[{k}]" + (f" '{name}'" if name else "")
        if not name or not name.isidentifier():
            p.error(key, f"component name {name!r} must be an identifier")
            continue
        ctype = comp.get("type", FMU_TYPE)
        if ctype != FMU_TYPE:
            p.error(key, f"component type {ctype!r} is not supported (expected {FMU_TYPE})")
            continue
        source = comp.get("source")
        if not source:
            p.error(key, "missing source attribute (the FMU path)")
            continue
        if name in cfg.instances:
            p.error(key, f"duplicate component name '{name}' (also {cfg.instances[name].key})")
            continue
        inst = InstanceConfig(name, (root_dir / source).resolve(), key=key)
        _read_instance_settings(inst, per.get(name, {}), p)
        for b, binding in enumerate(comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)):
            bkey = f"{key}/ParameterBindings[{b}]"
            if binding.find("ssd:ParameterMapping", NS) is not None:
                p.error(bkey, "parameter mappings are not supported")
            prefix = binding.get("prefix", "")
            if binding.get("source"):  # an external .ssv file
                try:
                    ssv = ET.parse(root_dir / binding.get("source")).getroot()
                except (OSError, ET.ParseError) as e:
                    p.error(bkey, f"cannot read parameter file {binding.get('source')!r}: {e}")
                    continue
                params = ssv.findall("ssv:Parameters/ssv:Parameter", NS)
            else:
                params = binding.findall(
                    "ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS
                )
            for par in params:
                pname = par.get("name")
                if not pname or len(par) == 0:
                    p.error(bkey, f"parameter {pname!r} has no value")
                    continue
                try:
                    inst.parameters[prefix + pname] = _value(par[0])
                except ValueError as e:
                    p.error(f"{bkey}: '{pname}'", str(e))
        _read_moved_parameters(inst, per.get(name, {}), p)
        cfg.instances[name] = inst


def _read_connections(system, cfg, p) -> None:
    for k, c in enumerate(system.findall("ssd:Connections/ssd:Connection", NS)):
        key = f"Connections/Connection[{k}]"
        se, sc = c.get("startElement"), c.get("startConnector")
        ee, ec = c.get("endElement"), c.get("endConnector")
        if not se or not ee:
            p.error(
                key,
                "connections to system-level connectors are not supported "
                "(startElement and endElement are required)",
            )
            continue
        if not sc or not ec:
            p.error(key, "missing startConnector or endConnector")
            continue
        if len(c):
            kinds = ", ".join(ch.tag.split("}")[-1] for ch in c)
            p.error(key, f"connection transformations are not supported ({kinds})")
            continue
        cfg.connections.append(ConnectionConfig(f"{se}.{sc}", f"{ee}.{ec}", key))


def _insert(items: list, at: Any, item: Any) -> None:
    """Put ``item`` at its place ``at`` of the exported order (after those before it)."""
    items.insert(at if isinstance(at, int) and not isinstance(at, bool) else len(items), item)


def _read_moved_parameters(inst: InstanceConfig, extra: Any, p: Problems) -> None:
    """The instance's settings an SSV cannot hold (String, Binary, integers beyond 32 bits),
    from the annotation, put back at their place among the ParameterSet's."""
    moved = extra.get("parameters", []) if isinstance(extra, dict) else []
    key = f"Annotation[{ANNOTATION}] instances.{inst.name}.parameters"
    if not isinstance(moved, list):
        p.error(key, f"expected a list, got {moved!r:.60}")
        return
    items = list(inst.parameters.items())
    for k, m in enumerate(moved):
        ok = isinstance(m, dict) and isinstance(m.get("name"), str) and "value" in m
        if not ok or not isinstance(m["value"], bool | int | float | str):
            p.error(f"{key}[{k}]", f"expected {{at, name, value}} (a scalar), got {m!r:.60}")
            continue
        _insert(items, m.get("at"), (m["name"], m["value"]))
    inst.parameters = dict(items)


def _read_moved_connections(settings: dict[str, Any], cfg: Config, p: Problems) -> None:
    """Connections the SSD does not hold (String or Binary ports, or ports of SSP types that
    differ), and the SSD connections that convert between types, from the annotation."""
    key = f"Annotation[{ANNOTATION}]"
    convert = settings.get("convert", [])
    pairs = {(c.source, c.target): c for c in cfg.connections}
    for k, pair in enumerate(convert if isinstance(convert, list) else [convert]):
        c = pairs.get(tuple(pair)) if isinstance(pair, list) and len(pair) == 2 else None
        if c is None:
            p.error(f"{key} convert[{k}]", f"{pair!r:.60} is not a connection of the SSD")
        else:
            c.convert = True
    moved = settings.get("connections", [])
    if not isinstance(moved, list):
        p.error(f"{key} connections", f"expected a list, got {moved!r:.60}")
        return
    for k, m in enumerate(moved):
        ckey = f"{key} connections[{k}]"
        ends = isinstance(m, dict) and all(isinstance(m.get(e), str) for e in ("from", "to"))
        if not ends or not isinstance(m.get("convert", False), bool):
            p.error(ckey, f"expected {{at, from, to, convert}}, got {m!r:.60}")
            continue
        conn = ConnectionConfig(m["from"], m["to"], ckey, m.get("convert", False))
        _insert(cfg.connections, m.get("at"), conn)


def _oms_step(system: ET.Element, p: Problems) -> float | None:
    """The macro step [s] of OMSimulator's annotation (``oms:FixedStepMaster stepSize``)."""
    for ann in system.findall("ssd:Annotations/ssc:Annotation", NS):
        if ann.get("type") != OMS_ANNOTATION:
            continue
        master = ann.find(f".//{{{OMS_NS}}}FixedStepMaster")
        if master is None or master.get("stepSize") is None:
            return None
        try:
            h = float(master.get("stepSize"))
        except ValueError:
            h = math.nan
        if not (math.isfinite(h) and h > 0):
            key = f"System/Annotations[{OMS_ANNOTATION}] FixedStepMaster stepSize"
            p.error(key, f"expected a number > 0, got {master.get('stepSize')!r:.60}")
            return None
        return h
    return None


def _read_instance_settings(inst: InstanceConfig, extra: Any, p: Problems) -> None:
    """An instance's decimation / feedthrough from the annotation, checked like the TOML."""
    key = f"Annotation[{ANNOTATION}] instances.{inst.name}"
    if not isinstance(extra, dict):
        p.error(key, f"expected a JSON object, got {extra!r:.60}")
        return
    d = extra.get("decimation", 1)
    if not isinstance(d, int) or isinstance(d, bool) or d < 1:
        p.error(f"{key}.decimation", f"expected an integer >= 1, got {d!r:.60}")
    else:
        inst.decimation = d
    f = extra.get("feedthrough")
    if f is not None and not isinstance(f, bool):
        p.error(f"{key}.feedthrough", f"expected true or false, got {f!r:.60}")
    elif f is not None:
        inst.feedthrough = f


def _time_attr(text: str) -> Any:
    try:
        return float(text)
    except ValueError:
        return text  # reported by the TOML checks as "expected a finite number"


def _read_experiment(root, settings, cfg, p, step, stop_time, oms_step=None) -> None:
    """Start/stop from DefaultExperiment and the rest from the annotation, checked by the same
    rules as a TOML [simulation] and [outputs]; problems are keyed by the SSD element. A value
    given on the command line (``step``, ``stop_time``) replaces the SSD's and is checked by
    :func:`cosim.config.apply_overrides`."""
    exp = root.find("ssd:DefaultExperiment", NS)
    ann = f"Annotation[{ANNOTATION}]"
    raw: dict[str, Any] = {}
    if exp is not None:
        for attr, name in (("startTime", "start"), ("stopTime", "stop")):
            if exp.get(attr) is not None:
                raw[name] = _time_attr(exp.get(attr))
    s = settings.get("simulation", {})
    if not isinstance(s, dict):
        p.error(f"{ann} simulation", f"expected a JSON object, got {s!r:.60}")
        s = {}
    for name in (
        "step",
        "algorithm",
        "order",
        "input_derivatives",
        "loop_tolerance",
        "loop_max_iterations",
        "call_timeout",
        "allow_non_finite",
    ):
        if name in s:
            raw[name] = s[name]
    skip: set[str] = set()  # keys reported here or by apply_overrides
    if stop_time is not None:
        raw["stop"] = stop_time
        skip.add("simulation.stop")
    elif "stop" not in raw:
        p.error("DefaultExperiment", "no stopTime (use --stop-time)")
        skip.add("simulation.stop")
    if step is not None:
        raw["step"] = step
        skip.add("simulation.step")
    elif "step" not in raw and oms_step is not None:
        raw["step"] = oms_step
    elif "step" not in raw:
        p.error(
            ann,
            f"no macro step size in the SSD (nor in an {OMS_ANNOTATION} FixedStepMaster; "
            "use --step)",
        )
        skip.add("simulation.step")
    sub = Problems(p.file)
    cfg.simulation = _parse_simulation(sub, raw)
    out = settings.get("outputs", {})
    if isinstance(out, dict):
        cfg.outputs = _parse_outputs(sub, out, cfg.simulation)
    else:
        p.error(f"{ann} outputs", f"expected a JSON object, got {out!r:.60}")
    where = {
        "simulation.start": "DefaultExperiment startTime",
        "simulation.stop": "DefaultExperiment stopTime",
    }
    for prob in sub.items:
        if prob.key not in skip:
            key = where.get(prob.key, f"{ann} {prob.key}")
            (p.error if prob.severity == "error" else p.warning)(key, prob.message)
