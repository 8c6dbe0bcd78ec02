"""SSP 1.0 export: a validated system as an ``.ssd`` system structure or an ``.ssp`` archive.

It writes the validated system so that the SSP 1.0 schema, ``fmpy.ssp`` and OMSimulator's
SSD import all take it (the rules are in docs/config.md, "SSP"): scalar connections (vectors
and FMI 3.0 arrays expanded), the Real, Integer, Boolean and Enumeration connectors of every
component (Real with its unit, defined in ``ssd:Units``; Enumeration with its type, defined
in ``ssd:Enumerations``), the parameters an ``ssv:ParameterSet`` holds (Real, Boolean,
integers of 32 bits), OMSimulator's system annotation (a weakly coupled system with its fixed
step master, our step and loop tolerance) and ours (its JSON as the text of an
``rcs:Settings`` element, as the schema wants elements there). OMSimulator refuses String
and Binary connectors, ``ssv:String`` values and integers beyond 32 bits, and connections
between connectors of different types or base units: those settings and connections travel in
our annotation, each with its place in the order, so our import gives back the same system.

Examples
--------
The connectors and the connection of a mock system, and OMSimulator's step annotation:

>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.config.ssp import OMS_NS, qname
>>> from cosim.config.ssp_export import system_to_ssd
>>> parts = {"src": MockComponent("Source", outputs={"y": 0.0}),
...          "sink": MockComponent("Sink", inputs={"u": 0.0})}
>>> system = mock_system(parts, ["src.y -> sink.u"], stop=1.0, step=0.01)
>>> root = system_to_ssd(system, {"src": "Source.fmu", "sink": "Sink.fmu"}).getroot()
>>> [c.get("name") for c in root.iter(qname("ssd:Connector"))]
['y', 'u']
>>> root.find(f".//{{{OMS_NS}}}FixedStepMaster").attrib["stepSize"]
'0.01'
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from cosim.config.schema import Config
from cosim.config.ssp import ANNOTATION, FMU_TYPE, OMS_ANNOTATION, OMS_NS, SETTINGS_TAG, qname
from cosim.fmi.components import same_type


def _num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and not isinstance(v, float) else repr(v)


#: the SSP 1.0 connector type of an FMI type (SSP 1.0 knows the FMI 2.0 types and Binary)
SSP_TYPE = {
    "Real": "Real",
    "Float64": "Real",
    "Float32": "Real",
    "Integer": "Integer",
    **{t: "Integer" for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64")},
    "UInt64": "Integer",
    "Enumeration": "Enumeration",
    "Boolean": "Boolean",
    "String": "String",
    "Binary": "Binary",
}
#: the connector types every OMSimulator release imports (String and Binary are refused)
OMS_CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "Enumeration")
#: the values an ``ssv:Integer`` holds (the schema's ``xs:int``; OMSimulator reads an ``int``)
SSV_INT_RANGE = (-(2**31), 2**31 - 1)


def _ssv_value(port: Any, value: Any) -> tuple[str, str] | None:
    """The ``ssv:`` element and value text of a parameter, or None when it goes to our
    annotation (a String or Binary, or an integer beyond 32 bits)."""
    if port.kind == "Real":
        return "Real", repr(float(value))
    if port.kind == "Boolean":
        return "Boolean", "true" if value else "false"
    if port.kind == "String":
        return None
    lo, hi = SSV_INT_RANGE
    return ("Integer", str(int(value))) if lo <= int(value) <= hi else None


#: the base units whose exponents OMSimulator compares on a connection
OMS_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _base_exponents(base: dict[str, float]) -> dict[str, str]:
    """A unit's base-unit exponents as the SSD writes them, "0" for those it leaves out."""
    return {u: _num(base[u]) if u in base else "0" for u in OMS_BASE_UNITS}


def _oms_connection(src: Any, dst: Any, units: dict[str, dict[str, float]]) -> bool:
    """Whether OMSimulator takes a connection between these ports: both connector types it
    imports, equal or Integer with Enumeration, and (both with units) the same base-unit
    exponents in ``units`` (the SSD's unit definitions)."""
    a, b = SSP_TYPE[src.type], SSP_TYPE[dst.type]
    if a not in OMS_CONNECTOR_TYPES or b not in OMS_CONNECTOR_TYPES:
        return False
    if a == b == "Real" and src.unit and dst.unit:
        same = _base_exponents(units.get(src.unit, {})) == _base_exponents(units.get(dst.unit, {}))
        if not same:
            return False
    return a == b or {a, b} == {"Integer", "Enumeration"}


def _connectors(comp: ET.Element, r: Any, enums: dict, units: dict) -> None:
    conns = ET.SubElement(comp, qname("ssd:Connectors"))
    for port in r.info.variables.values():
        if port.causality not in ("input", "output", "parameter"):
            continue
        tag = SSP_TYPE[port.type]
        if tag not in OMS_CONNECTOR_TYPES:
            continue  # its connections and values travel in our annotation
        c = ET.SubElement(conns, qname("ssd:Connector"), name=port.name, kind=port.causality)
        if tag == "Enumeration" and port.declared_type in r.info.enumerations:
            enums.setdefault(port.declared_type, r.info.enumerations[port.declared_type])
            ET.SubElement(c, qname("ssc:Enumeration"), name=port.declared_type)
            continue
        tag = "Integer" if tag == "Enumeration" else tag
        attrs = {"unit": port.unit} if (port.unit and tag == "Real") else {}
        if attrs:
            units.setdefault(port.unit, r.info.units.get(port.unit, {}))
        ET.SubElement(c, qname(f"ssc:{tag}"), attrs)


def _parameter_set(comp: ET.Element, r: Any) -> list[dict[str, Any]]:
    """Write the instance's ParameterSet; returns the settings it cannot hold (with their
    place among the instance's settings, so an import sets them in the same order)."""
    params = None
    moved = []
    for k, (port, value, _key) in enumerate(r.settings):
        typed = _ssv_value(port, value)
        if typed is None:
            moved.append({"at": k, "name": port.name, "value": value})
            continue
        if params is None:
            pb = ET.SubElement(
                ET.SubElement(comp, qname("ssd:ParameterBindings")), qname("ssd:ParameterBinding")
            )
            pv = ET.SubElement(pb, qname("ssd:ParameterValues"))
            ps = ET.SubElement(pv, qname("ssv:ParameterSet"), version="1.0", name=r.name)
            params = ET.SubElement(ps, qname("ssv:Parameters"))
        el = ET.SubElement(params, qname("ssv:Parameter"), name=port.name)
        ET.SubElement(el, qname(f"ssv:{typed[0]}"), value=typed[1])
    return moved


def _oms_annotation(sysel: ET.Element, sim: Any) -> None:
    """OMSimulator's system annotation: a weakly coupled system (``oms:FixedStepMaster``,
    its ``oms-ma`` master) with our macro step; our loop tolerance (a change
    ≤ tol·(1 + |value|)) as both its absolute and relative tolerance."""
    ann = ET.SubElement(
        ET.SubElement(sysel, qname("ssd:Annotations")), qname("ssc:Annotation"), type=OMS_ANNOTATION
    )
    info = ET.SubElement(
        ET.SubElement(ann, f"{{{OMS_NS}}}Annotations"), f"{{{OMS_NS}}}SimulationInformation"
    )
    ET.SubElement(
        info,
        f"{{{OMS_NS}}}FixedStepMaster",
        description="oms-ma",
        stepSize=repr(sim.step),
        absoluteTolerance=repr(sim.loop_tolerance),
        relativeTolerance=repr(sim.loop_tolerance),
    )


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
        qname("ssd:SystemStructureDescription"),
        version="1.0",
        name=cfg.path.stem,
        generationTool="robocosim",
    )
    sysel = ET.SubElement(root, qname("ssd:System"), name=cfg.path.stem)
    elements = ET.SubElement(sysel, qname("ssd:Elements"))
    enums: dict[str, list[tuple[str, int]]] = {}
    units: dict[str, dict[str, float]] = {}
    moved_parameters: dict[str, list[dict[str, Any]]] = {}
    for r in system.instances:
        comp = ET.SubElement(
            elements, qname("ssd:Component"), name=r.name, type=FMU_TYPE, source=sources[r.name]
        )
        _connectors(comp, r, enums, units)
        moved_parameters[r.name] = _parameter_set(comp, r)
    connections = ET.SubElement(sysel, qname("ssd:Connections"))
    moved_connections: list[dict[str, Any]] = []
    convert: list[list[str]] = []
    for k, lk in enumerate(system.links):
        src = f"{system.names[lk.src]}.{lk.src_port.name}"
        dst = f"{system.names[lk.dst]}.{lk.dst_port.name}"
        needs_convert = not same_type(lk.src_port.type, lk.dst_port.type)
        if not _oms_connection(lk.src_port, lk.dst_port, units):
            moved_connections.append({"at": k, "from": src, "to": dst, "convert": needs_convert})
            continue
        if needs_convert:
            convert.append([src, dst])
        ET.SubElement(
            connections,
            qname("ssd:Connection"),
            startElement=system.names[lk.src],
            startConnector=lk.src_port.name,
            endElement=system.names[lk.dst],
            endConnector=lk.dst_port.name,
        )
    if not len(connections):
        sysel.remove(connections)  # the schema wants at least one Connection in it
    _oms_annotation(sysel, cfg.simulation)
    if enums:
        el = ET.SubElement(root, qname("ssd:Enumerations"))
        for name, items in enums.items():
            en = ET.SubElement(el, qname("ssc:Enumeration"), name=name)
            for item, value in items:
                ET.SubElement(en, qname("ssc:Item"), name=item, value=str(value))
    if units:
        el = ET.SubElement(root, qname("ssd:Units"))
        for name, base in units.items():
            u = ET.SubElement(el, qname("ssc:Unit"), name=name)
            ET.SubElement(u, qname("ssc:BaseUnit"), {k: _num(v) for k, v in base.items()})
    sim = cfg.simulation
    exp = ET.SubElement(
        root, qname("ssd:DefaultExperiment"), startTime=repr(sim.start), stopTime=repr(sim.stop)
    )
    settings = {
        "simulation": {
            "step": sim.step,
            "algorithm": sim.algorithm,
            "loop_tolerance": sim.loop_tolerance,
            "loop_max_iterations": sim.loop_max_iterations,
            **({"order": sim.order} if sim.order else {}),
            **(
                {"input_derivatives": sim.input_derivatives}
                if sim.input_derivatives != "off"
                else {}
            ),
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
                **({"parameters": moved_parameters[r.name]} if moved_parameters[r.name] else {}),
            }
            for r in system.instances
        },
        **({"connections": moved_connections} if moved_connections else {}),
        **({"convert": convert} if convert else {}),
        "outputs": {
            "variables": [f"{system.names[i]}.{port.name}" for i, port in system.recorded],
            **({"interval": cfg.outputs.interval} if cfg.outputs.interval else {}),
        },
    }
    anns = ET.SubElement(exp, qname("ssd:Annotations"))
    ann = ET.SubElement(anns, qname("ssc:Annotation"), type=ANNOTATION)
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
