"""SSP 1.0 import and export: ``.ssd`` system structures and ``.ssp`` archives <-> our Config.

Import reads one ``ssd:System``: ``Elements/Component`` (FMU ``source`` relative to the .ssd, or
to the archive root for .ssp), ``Connections/Connection`` between components,
``ParameterBindings`` (inline ``ssv:ParameterSet`` or an external ``.ssv`` file named by
``source``, with Real/Integer/Boolean/String values; a binding ``prefix`` is prepended), and
``DefaultExperiment`` start/stop. What SSP 1.0 cannot say (step,
algorithm, decimation, recorded variables) travels in an annotation of type
``org.robocosim.settings`` (JSON text); a foreign SSD without it needs ``--step``, else the step
is an error. Not supported (reported by name): nested systems, system-level connectors,
connection transformations, parameter mappings.

Export writes the validated system with scalar connections (vectors expanded), the connectors of
every component (kind, type; Real with its unit, defined in ``ssd:Units`` from the FMU's
UnitDefinitions; Enumeration with its type, defined in ``ssd:Enumerations``), parameters as an
inline ParameterSet, and the annotation (its JSON as the text of an ``rcs:Settings`` element,
as the schema wants elements there). The SSD is valid against the SSP 1.0 schema.

Examples
--------
A round trip of a validated mock system through an ``.ssd`` in a temporary folder: the vector
connection comes back as its scalar elements, the parameter and the settings SSP cannot say
(step, algorithm) come back from the parameter set and the annotation.

>>> import tempfile
>>> from pathlib import Path
>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.config.ssp import export_ssd, load_ssp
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
import zipfile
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
FMU_TYPE = "application/x-fmu-sharedlibrary"
for _p, _u in NS.items():
    ET.register_namespace(_p, _u)
ET.register_namespace("rcs", SETTINGS_NS)


def _q(tag: str) -> str:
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
    if root.tag != _q("ssd:SystemStructureDescription"):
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
    _read_experiment(root, settings, cfg, p, step, stop_time)
    return cfg, p


def _empty(path: Path) -> Config:
    return Config(path, {}, [], SimulationConfig())


def _read_settings(root: ET.Element, p: Problems) -> dict[str, Any]:
    for ann in root.iter(_q("ssc:Annotation")):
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


def _read_experiment(root, settings, cfg, p, step, stop_time) -> None:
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
    elif "step" not in raw:
        p.error(ann, "no macro step size in the SSD (use --step)")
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


# ---- export ------------------------------------------------------------------------------


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and not isinstance(v, float) else repr(v)


#: the SSP 1.0 connector type of an FMI type (SSP 1.0 knows the FMI 2.0 types and Binary)
SSP_TYPE = {
    "Enumeration": "Integer",
    "Float64": "Real",
    "Float32": "Real",
    **{t: "Integer" for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64")},
    "UInt64": "Integer",
}


def _typed(parent: ET.Element, ns: str, value: Any) -> None:
    if isinstance(value, bool):
        ET.SubElement(parent, _q(f"{ns}:Boolean"), value="true" if value else "false")
    elif isinstance(value, int):
        ET.SubElement(parent, _q(f"{ns}:Integer"), value=str(value))
    elif isinstance(value, float):
        ET.SubElement(parent, _q(f"{ns}:Real"), value=repr(value))
    else:
        ET.SubElement(parent, _q(f"{ns}:String"), value=str(value))


def system_to_ssd(system: Any, sources: dict[str, str]) -> ET.ElementTree:
    """The SSD XML tree of a validated System; ``sources[instance]`` is each FMU's source.

    Parameters
    ----------
    system : System
        The validated system.
    sources : dict of str to str
        Each instance's FMU ``source`` attribute (a path relative to the .ssd, or inside the
        .ssp).

    Returns
    -------
    tree : xml.etree.ElementTree.ElementTree
        The ``ssd:SystemStructureDescription`` (see the module docstring for what it holds).
    """
    cfg: Config = system.config
    root = ET.Element(
        _q("ssd:SystemStructureDescription"),
        version="1.0",
        name=cfg.path.stem,
        generationTool="robocosim",
    )
    sysel = ET.SubElement(root, _q("ssd:System"), name=cfg.path.stem)
    elements = ET.SubElement(sysel, _q("ssd:Elements"))
    enums: dict[str, list[tuple[str, int]]] = {}
    units: dict[str, dict[str, float]] = {}
    for r in system.instances:
        comp = ET.SubElement(
            elements, _q("ssd:Component"), name=r.name, type=FMU_TYPE, source=sources[r.name]
        )
        conns = ET.SubElement(comp, _q("ssd:Connectors"))
        for port in r.info.variables.values():
            if port.causality not in ("input", "output", "parameter"):
                continue
            c = ET.SubElement(conns, _q("ssd:Connector"), name=port.name, kind=port.causality)
            if port.type == "Enumeration" and port.declared_type in r.info.enumerations:
                enums.setdefault(port.declared_type, r.info.enumerations[port.declared_type])
                ET.SubElement(c, _q("ssc:Enumeration"), name=port.declared_type)
                continue
            tag = SSP_TYPE.get(port.type, port.type)
            attrs = {"unit": port.unit} if (port.unit and tag == "Real") else {}
            if attrs:
                units.setdefault(port.unit, r.info.units.get(port.unit, {}))
            ET.SubElement(c, _q(f"ssc:{tag}"), attrs)
        if r.settings:
            pb = ET.SubElement(
                ET.SubElement(comp, _q("ssd:ParameterBindings")), _q("ssd:ParameterBinding")
            )
            pv = ET.SubElement(pb, _q("ssd:ParameterValues"))
            ps = ET.SubElement(pv, _q("ssv:ParameterSet"), version="1.0", name=r.name)
            params = ET.SubElement(ps, _q("ssv:Parameters"))
            for port, value, _key in r.settings:
                el = ET.SubElement(params, _q("ssv:Parameter"), name=port.name)
                v = float(value) if port.kind == "Real" else value
                _typed(el, "ssv", v)
    connections = ET.SubElement(sysel, _q("ssd:Connections"))
    for lk in system.links:
        ET.SubElement(
            connections,
            _q("ssd:Connection"),
            startElement=system.names[lk.src],
            startConnector=lk.src_port.name,
            endElement=system.names[lk.dst],
            endConnector=lk.dst_port.name,
        )
    if enums:
        el = ET.SubElement(root, _q("ssd:Enumerations"))
        for name, items in enums.items():
            en = ET.SubElement(el, _q("ssc:Enumeration"), name=name)
            for item, value in items:
                ET.SubElement(en, _q("ssc:Item"), name=item, value=str(value))
    if units:
        el = ET.SubElement(root, _q("ssd:Units"))
        for name, base in units.items():
            u = ET.SubElement(el, _q("ssc:Unit"), name=name)
            ET.SubElement(u, _q("ssc:BaseUnit"), {k: _num(v) for k, v in base.items()})
    sim = cfg.simulation
    exp = ET.SubElement(
        root, _q("ssd:DefaultExperiment"), startTime=repr(sim.start), stopTime=repr(sim.stop)
    )
    settings = {
        "simulation": {
            "step": sim.step,
            "algorithm": sim.algorithm,
            "loop_tolerance": sim.loop_tolerance,
            "loop_max_iterations": sim.loop_max_iterations,
            **({"order": sim.order} if sim.order else {}),
            **({"call_timeout": sim.call_timeout} if sim.call_timeout else {}),
            **({"allow_non_finite": True} if sim.allow_non_finite else {}),
        },
        "instances": {
            r.name: {
                "decimation": r.decimation,
                **(
                    {"feedthrough": r.config.feedthrough}
                    if r.config.feedthrough is not None
                    else {}
                ),
            }
            for r in system.instances
        },
        "outputs": {
            "variables": [f"{system.names[i]}.{port.name}" for i, port in system.recorded],
            **({"interval": cfg.outputs.interval} if cfg.outputs.interval else {}),
        },
    }
    anns = ET.SubElement(exp, _q("ssd:Annotations"))
    ann = ET.SubElement(anns, _q("ssc:Annotation"), type=ANNOTATION)
    # the schema allows only elements in an annotation: the JSON is the text of one
    ET.SubElement(ann, SETTINGS_TAG).text = json.dumps(settings)
    ET.indent(root)
    return ET.ElementTree(root)


def export_ssd(system: Any, path: str | Path) -> Path:
    """Write ``path`` (.ssd) referencing the FMUs where they are (relative paths if possible).

    Parameters
    ----------
    system : System
        The validated system.
    path : str or Path
        The ``.ssd`` file to write.

    Returns
    -------
    path : Path
        The file written.
    """
    path = Path(path)
    import os

    sources = {
        r.name: Path(os.path.relpath(r.config.fmu, path.parent.resolve())).as_posix()
        for r in system.instances
    }
    system_to_ssd(system, sources).write(path, encoding="utf-8", xml_declaration=True)
    return path


def export_ssp(system: Any, path: str | Path) -> Path:
    """Write an .ssp archive: SystemStructure.ssd plus the FMUs under resources/.

    Two different FMU files with the same name are stored as ``resources/<instance>_<name>``.

    Parameters
    ----------
    system : System
        The validated system (its FMU files must exist).
    path : str or Path
        The ``.ssp`` file to write.

    Returns
    -------
    path : Path
        The archive written.
    """
    path = Path(path)
    sources: dict[str, str] = {}
    files: dict[str, Path] = {}
    for r in system.instances:
        arc = f"resources/{r.config.fmu.name}"
        if arc in files and files[arc] != r.config.fmu:
            arc = f"resources/{r.name}_{r.config.fmu.name}"
        files[arc] = r.config.fmu
        sources[r.name] = arc
    tree = system_to_ssd(system, sources)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(
            "SystemStructure.ssd",
            ET.tostring(tree.getroot(), encoding="utf-8", xml_declaration=True),
        )
        for arc, src in files.items():
            z.write(src, arc)
    return path
