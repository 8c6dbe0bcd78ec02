"""SSP export for other tools: valid against the SSP 1.0 schema, read by ``fmpy.ssp``, and
within the rules OMSimulator's SSD import applies (each rule below names the OMSimulator source
file it comes from, https://github.com/OpenModelica/OMSimulator, ``src/OMSimulatorLib/``).
Systems with FMI 3.0 components (the native HRI twins, alone and mixed with FMI 2.0) export,
import and run bit for bit as their TOML configs.

OMSimulator itself is not run here (it cannot be installed on this machine); the rules are
read from its source.
"""

from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path
from xml.dom import minidom

import numpy as np
import pytest

from cosim.common.problems import ConfigError
from cosim.config.ssp_export import export_ssd, export_ssp
from cosim.config.validate import load_and_validate
from cosim.engine.master import Master
from tests.cosim.conftest import write

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
OMS_SOLVERS = ("oms-ma", "oms-mav", "oms-mav2")


# ---- OMSimulator's import rules (pugixml matches names as written, prefix included) --------


def _children(node) -> list:
    if node is None:
        return []
    return [c for c in node.childNodes if c.nodeType == c.ELEMENT_NODE]


def _child(node, name: str):
    return next((c for c in _children(node) if c.tagName == name), None)


def rule_root(doc) -> list[str]:
    """``Model.cpp``, ``Model::importFromSnapshot``: the root is
    ``ssd:SystemStructureDescription`` of version 1.0, with no children but ``ssd:System``,
    ``ssd:Units``, ``ssd:Enumerations`` and ``ssd:DefaultExperiment`` (else "wrong xml schema
    detected")."""
    root = doc.documentElement
    out = []
    if root.tagName != "ssd:SystemStructureDescription" or root.getAttribute("version") != "1.0":
        out.append(f"root {root.tagName} version {root.getAttribute('version')!r}")
    allowed = ("ssd:System", "ssd:Units", "ssd:Enumerations", "ssd:DefaultExperiment")
    out += [f"root child {c.tagName}" for c in _children(root) if c.tagName not in allowed]
    return out


def rule_system_type(doc) -> list[str]:
    """``Model.cpp``, ``Model::getSystemType`` / ``getSystemTypeHelper``: the system's type is
    read only from the *first* ``ssc:Annotation`` of its ``ssd:Annotations``, of type
    ``org.openmodelica``, through ``oms:Annotations/oms:SimulationInformation``; an
    ``oms:FixedStepMaster`` with a non-empty ``description`` makes it a weakly coupled (WC)
    system. Without it the type is none and ``System::NewSystem`` fails ("internal error");
    ``SystemWC.cpp``, ``SystemWC::importFromSSD_SimulationInformation`` / ``setSolverMethod``:
    the description is one of oms-ma, oms-mav, oms-mav2 and ``stepSize`` is the step (read with
    ``as_double``, 0 if it is not a number)."""
    system = _child(doc.documentElement, "ssd:System")
    anns = _child(system, "ssd:Annotations") if system else None
    first = _child(anns, "ssc:Annotation") if anns else None
    if first is None or first.getAttribute("type") != "org.openmodelica":
        return ["no org.openmodelica annotation first in the system's ssd:Annotations"]
    info = _child(_child(first, "oms:Annotations") or first, "oms:SimulationInformation")
    master = _child(info, "oms:FixedStepMaster") if info else None
    if master is None or not master.getAttribute("description"):
        return ["no oms:SimulationInformation/oms:FixedStepMaster with a description"]
    out = []
    if master.getAttribute("description") not in OMS_SOLVERS:
        out.append(f"solver {master.getAttribute('description')!r}")
    try:
        ok = float(master.getAttribute("stepSize")) > 0
    except ValueError:
        ok = False
    return out + ([] if ok else [f"stepSize {master.getAttribute('stepSize')!r}"])


def rule_elements(doc, fmi_versions: dict[str, str]) -> list[str]:
    """``System.cpp``, ``System::importFromSnapshot``: a system holds only
    ``ssd:ElementGeometry``, ``ssd:ParameterBindings``, ``ssd:Connections``,
    ``ssd:Connectors``, ``ssd:Elements`` and ``ssd:Annotations``; a component is
    ``application/x-fmu-sharedlibrary`` (or has no type) and its FMU is FMI 2.0 or 3.0 (in a
    WC system: ``ComponentFMUCS`` / ``ComponentFMU3CS``); ``ComponentFMUCS.cpp`` /
    ``ComponentFMU3CS.cpp``, ``NewComponent(const pugi::xml_node&, ...)``: a component holds
    only ``ssd:Connectors``, ``ssd:ElementGeometry`` and ``ssd:ParameterBindings``."""
    system = _child(doc.documentElement, "ssd:System")
    allowed = ("ssd:ElementGeometry", "ssd:ParameterBindings", "ssd:Connections",
               "ssd:Connectors", "ssd:Elements", "ssd:Annotations")  # fmt: skip
    out = [f"system child {c.tagName}" for c in _children(system) if c.tagName not in allowed]
    for comp in _children(_child(system, "ssd:Elements")):
        name = comp.getAttribute("name")
        if comp.tagName != "ssd:Component":
            out.append(f"element {comp.tagName}")
            continue
        if comp.getAttribute("type") not in ("", "application/x-fmu-sharedlibrary"):
            out.append(f"{name}: type {comp.getAttribute('type')}")
        if fmi_versions[comp.getAttribute("source")] not in ("2.0", "3.0"):
            out.append(f"{name}: FMI {fmi_versions[comp.getAttribute('source')]}")
        for c in _children(comp):
            if c.tagName not in ("ssd:Connectors", "ssd:ElementGeometry", "ssd:ParameterBindings"):
                out.append(f"{name}: child {c.tagName}")
    return out


def _connector_type(connector) -> str:
    kids = _children(connector)
    return kids[0].tagName.removeprefix("ssc:") if kids else ""


def rule_connectors(doc) -> list[str]:
    """``Connector.cpp``, ``Connector::NewConnector`` / ``getTypeString``: a connector's kind is
    input, output, parameter or calculatedParameter and its type element ``ssc:Real``,
    ``ssc:Integer``, ``ssc:Boolean`` or ``ssc:Enumeration`` ("Failed to import connector ...
    with type ..." otherwise: Binary on the current master, String too on the releases
    before it)."""
    out = []
    for c in doc.getElementsByTagName("ssd:Connector"):
        if c.getAttribute("kind") not in ("input", "output", "parameter", "calculatedParameter"):
            out.append(f"{c.getAttribute('name')}: kind {c.getAttribute('kind')!r}")
        if _connector_type(c) not in ("Real", "Integer", "Boolean", "Enumeration"):
            out.append(f"{c.getAttribute('name')}: type {_connector_type(c)!r}")
    return out


def rule_connections(doc) -> list[str]:
    """``System.cpp``, ``System::addConnection``: both ends are connectors of the named
    components as the SSD declares them (they replace the FMU's), of equal types (Integer with
    Enumeration allowed), an output into an input, and no input driven twice."""
    system = _child(doc.documentElement, "ssd:System")
    declared = {}
    for comp in _children(_child(system, "ssd:Elements")):
        for c in _children(_child(comp, "ssd:Connectors")):
            if c.tagName == "ssd:Connector":
                declared[(comp.getAttribute("name"), c.getAttribute("name"))] = c
    out, driven = [], set()
    for conn in _children(_child(system, "ssd:Connections")):
        a = (conn.getAttribute("startElement"), conn.getAttribute("startConnector"))
        b = (conn.getAttribute("endElement"), conn.getAttribute("endConnector"))
        if a not in declared or b not in declared:
            out.append(f"{a} -> {b}: connector not in the system")
            continue
        ta, tb = _connector_type(declared[a]), _connector_type(declared[b])
        if ta != tb and {ta, tb} != {"Integer", "Enumeration"}:
            out.append(f"{a} -> {b}: type mismatch {ta} -> {tb}")
        if (declared[a].getAttribute("kind"), declared[b].getAttribute("kind")) != (
            "output",
            "input",
        ):
            out.append(f"{a} -> {b}: causality")
        if b in driven:
            out.append(f"{b} is already connected")
        driven.add(b)
    return out


def rule_units(doc) -> list[str]:
    """``Connection.cpp``, ``Connection::isValidUnits`` / ``getSIUnits`` (called by
    ``System::addConnection``): when both connectors of a connection have a unit, the
    exponents of kg, m, s, A, K, mol, cd and rad of their ``ssd:Units`` definitions are the
    same text ("0" for one left out), else "Unit mismatch in connection"."""
    base = {}
    for u in doc.getElementsByTagName("ssc:Unit"):
        b = _child(u, "ssc:BaseUnit")
        base[u.getAttribute("name")] = {
            k: (b.getAttribute(k) if b is not None and b.hasAttribute(k) else "0")
            for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
        }
    system = _child(doc.documentElement, "ssd:System")
    unit = {}
    for comp in _children(_child(system, "ssd:Elements")):
        for c in _children(_child(comp, "ssd:Connectors")):
            real = _child(c, "ssc:Real")
            if real is not None and real.getAttribute("unit"):
                unit[(comp.getAttribute("name"), c.getAttribute("name"))] = real.getAttribute(
                    "unit"
                )
    out = []
    for conn in _children(_child(system, "ssd:Connections")):
        a = (conn.getAttribute("startElement"), conn.getAttribute("startConnector"))
        b = (conn.getAttribute("endElement"), conn.getAttribute("endConnector"))
        if a in unit and b in unit and base.get(unit[a], {}) != base.get(unit[b], {}):
            out.append(f"{a} -> {b}: unit mismatch {unit[a]} -> {unit[b]}")
    return out


def rule_parameters(doc) -> list[str]:
    """``Values.cpp``, ``Values::importFromSnapshot`` / ``importStartValuesHelper``: an inline
    binding is ``ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters``
    (a ParameterSet right under the binding is deprecated); each ``ssv:Parameter`` holds
    ``ssv:Real``, ``ssv:Integer`` or ``ssv:Boolean`` ("Unknown ParameterBinding-type"
    otherwise); an Integer is read with ``as_int``, so it fits 32 bits."""
    out = []
    for b in doc.getElementsByTagName("ssd:ParameterBinding"):
        if _child(b, "ssv:ParameterSet") is not None:
            out.append("ssv:ParameterSet directly under ssd:ParameterBinding")
    for par in doc.getElementsByTagName("ssv:Parameter"):
        kids = _children(par)
        kind = kids[0].tagName if kids else ""
        if kind not in ("ssv:Real", "ssv:Integer", "ssv:Boolean"):
            out.append(f"{par.getAttribute('name')}: {kind or 'no value'}")
        elif kind == "ssv:Integer" and not -(2**31) <= int(kids[0].getAttribute("value")) < 2**31:
            out.append(f"{par.getAttribute('name')}: Integer beyond 32 bits")
    return out


def omsimulator_problems(ssd_text: str, fmi_versions: dict[str, str]) -> list[str]:
    """Every rule above broken by the SSD (``fmi_versions``: FMU source -> fmiVersion)."""
    doc = minidom.parseString(ssd_text)
    return (
        rule_root(doc)
        + rule_system_type(doc)
        + rule_elements(doc, fmi_versions)
        + rule_connectors(doc)
        + rule_connections(doc)
        + rule_units(doc)
        + rule_parameters(doc)
    )


def _fmi_version(fmu) -> str:
    with zipfile.ZipFile(fmu) as z:
        md = z.read("modelDescription.xml").decode()
    return re.search(r'fmiVersion="([^"]+)"', md).group(1)


def _ssp_parts(ssp: Path) -> tuple[str, dict[str, str]]:
    with zipfile.ZipFile(ssp) as z:
        text = z.read("SystemStructure.ssd").decode()
        versions = {}
        for name in z.namelist():
            if name.endswith(".fmu"):
                z.extract(name, ssp.parent / "unpacked")
                versions[name] = _fmi_version(ssp.parent / "unpacked" / name)
    return text, versions


def _schema_errors(ssd_text: str) -> list:
    import fmpy
    from lxml import etree

    xsd = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    ok = schema.validate(etree.fromstring(ssd_text.encode()))
    return [] if ok else [str(e) for e in schema.error_log]


# ---- systems -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def native3() -> dict[str, tuple[Path, Path]]:
    """Model identifier -> (FMI 2.0 native FMU, its FMI 3.0 twin)."""
    from fmus.native.fmi3 import build_fmi3
    from tests.fmus.test_native import native_fmus

    out = {}
    for fmu2 in native_fmus().values():
        fmu3, _ = build_fmi3(fmu2, fmu2.parent / "fmi3")
        out[fmu2.stem] = (fmu2, fmu3)
    return out


def _hri_config(tmp_path: Path, native3, fmi2: tuple[str, ...] = ()) -> Path:
    """configs/hri_kr5_fmi3.toml on the built twins, the instances named in ``fmi2`` on their
    FMI 2.0 versions instead."""
    text = (CONFIGS / "hri_kr5_fmi3.toml").read_text()
    for inst, ident in re.findall(r'\[instances\.(\w+)\]\nfmu = "[^"]*/(\w+)\.fmu"', text):
        fmu2, fmu3 = native3[ident]
        new = fmu2 if inst in fmi2 else fmu3
        text = re.sub(rf'(\[instances\.{inst}\]\nfmu = )"[^"]*"', rf'\g<1>"{new.as_posix()}"', text)
    return write(tmp_path / ("hri_mixed.toml" if fmi2 else "hri_fmi3.toml"), text)


def _feedthrough_config(tmp_path, f3, cfmus) -> Path:
    """FMI 3.0 Feedthroughs (Int64 beyond 2^53, Binary, a Float64 array, a Float32 converted
    into a Real) beside FMI 2.0 ones with an Enumeration and a String."""
    pairs = [("a.fa_out", "b.fa"), ("a.i64_out", "b.i64"), ("a.bin_out", "b.bin"),
             ("a.f64_out", "two.r"), ("two.i_out", "b.i32"), ("two.e_out", "c.e"),
             ("two.s_out", "c.s"), ("a.f32_out", "c.r")]  # fmt: skip
    conns = "".join(
        f'[[connections]]\nfrom = "{a}"\nto = "{b}"\n'
        + ("convert = true\n" if a == "a.f32_out" else "")
        for a, b in pairs
    )
    return write(
        tmp_path / "mixed.toml",
        '[simulation]\nstop = 0.2\nstep = 0.1\nalgorithm = "gauss-seidel"\n'
        f'[instances.a]\nfmu = "{f3["Feedthrough"]}"\n'
        'parameters = { i64 = 9007199254740993, bin = "abcd", fa = [1.0, 2.0, 3.0], f64 = 0.25 }\n'
        f'[instances.b]\nfmu = "{f3["Feedthrough"]}"\n'
        f'[instances.two]\nfmu = "{cfmus["Feedthrough"]}"\n'
        'parameters = { i = 5, e = 2, s = "x", b = true }\n'
        f'[instances.c]\nfmu = "{cfmus["Feedthrough"]}"\n' + conns,
    )


@pytest.fixture(scope="module")
def f3():
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler (gcc) for the FMI 3.0 test FMUs")
    from tests.cosim.fmi3_fmus import build_all

    return build_all()


# ---- tests -------------------------------------------------------------------------------


def test_rules_catch_what_omsimulator_refuses(tmp_path, fmus):
    """The rules reject an SSD as robocosim wrote it before: no org.openmodelica annotation,
    a String connector, an ``ssv:String`` binding, an Integer beyond 32 bits."""
    ssd = f"""<?xml version="1.0"?>
<ssd:SystemStructureDescription version="1.0" name="old"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="old"><ssd:Elements>
    <ssd:Component name="plant" type="application/x-fmu-sharedlibrary" source="{fmus["Ramp"]}">
      <ssd:Connectors><ssd:Connector name="robot" kind="parameter"><ssc:String/></ssd:Connector>
      </ssd:Connectors>
      <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
        <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
          <ssv:Parameter name="robot"><ssv:String value="kr5"/></ssv:Parameter>
          <ssv:Parameter name="n"><ssv:Integer value="9007199254740993"/></ssv:Parameter>
        </ssv:Parameters></ssv:ParameterSet>
      </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
    </ssd:Component></ssd:Elements></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>"""
    problems = omsimulator_problems(ssd, {str(fmus["Ramp"]): "2.0"})
    assert problems == [
        "no org.openmodelica annotation first in the system's ssd:Annotations",
        "robot: type 'String'",
        "robot: ssv:String",
        "n: Integer beyond 32 bits",
    ]


def test_mixed_fmi2_fmi3_export_keeps_the_rules_and_the_schema(tmp_path, f3, cfmus):
    """Every FMI type through an .ssp: schema-valid, within OMSimulator's rules (String and
    Binary connectors left out, their connections and values, the 64-bit integer and the
    converting Float32 -> Real connection kept in our annotation), and back bit for bit."""
    cfg = _feedthrough_config(tmp_path, f3, cfmus)
    system = load_and_validate(cfg)
    ssp = export_ssp(system, tmp_path / "mixed.ssp")
    text, versions = _ssp_parts(ssp)
    assert sorted(set(versions.values())) == ["2.0", "3.0"]
    assert _schema_errors(text) == []
    assert omsimulator_problems(text, versions) == []
    # the step and the tolerances as OMSimulator reads them
    master = minidom.parseString(text).getElementsByTagName("oms:FixedStepMaster")[0]
    assert float(master.getAttribute("stepSize")) == 0.1
    tol = system.config.simulation.loop_tolerance
    assert float(master.getAttribute("relativeTolerance")) == tol
    a = Master(system).run()
    back = load_and_validate(ssp)
    assert back.config.simulation.algorithm == "gauss-seidel"
    ends = [(f"{system.names[lk.src]}.{lk.src_port.name}",
             f"{system.names[lk.dst]}.{lk.dst_port.name}") for lk in system.links]  # fmt: skip
    assert [(c.source, c.target) for c in back.config.connections] == ends  # the same order
    assert [c.source for c in back.config.connections if c.convert] == ["a.f32_out"]
    b = Master(back).run()
    assert a.ok and b.ok and a.names == b.names
    assert a.data.tobytes() == b.data.tobytes() and a.text == b.text
    assert b.text[b.names.index("b.i64_out")][-1] == "9007199254740993"
    assert b.text[b.names.index("b.bin_out")][-1] == a.text[a.names.index("a.bin_out")][-1]


def test_fmpy_ssp_reads_the_connections_and_parameters(tmp_path, f3, cfmus):
    """``fmpy.ssp.ssd.read_ssd`` (it validates against the schema) finds the components, the
    connections OMSimulator takes and the parameter values an SSV holds; fmpy reads no step
    (``simulate_ssp`` takes it as an argument), so the step is OMSimulator's stepSize above."""
    from fmpy.ssp.ssd import read_ssd

    cfg = _feedthrough_config(tmp_path, f3, cfmus)
    system = load_and_validate(cfg)
    ssd = read_ssd(str(export_ssp(system, tmp_path / "mixed.ssp")))
    assert [c.name for c in ssd.system.elements] == ["a", "b", "two", "c"]
    got = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
           for c in ssd.system.connections}  # fmt: skip
    expected = {
        (system.names[lk.src], lk.src_port.name, system.names[lk.dst], lk.dst_port.name)
        for lk in system.links
        if not {"String", "Binary"} & {lk.src_port.type, lk.dst_port.type}
    }
    assert got == expected and len(got) == len(system.links) - 2  # the String, the Binary
    values = {
        (c.name, p.name): (p.type, p.value)
        for c in ssd.system.elements
        for b in c.parameterBindings
        for ps in b.parameterValues
        for p in ps.parameters
    }
    assert values == {
        ("a", "fa[1]"): ("Real", "1.0"),
        ("a", "fa[2]"): ("Real", "2.0"),
        ("a", "fa[3]"): ("Real", "3.0"),
        ("a", "f64"): ("Real", "0.25"),
        ("two", "i"): ("Integer", "5"),
        ("two", "e"): ("Integer", "2"),
        ("two", "b"): ("Boolean", "true"),
    }


@pytest.mark.parametrize("fmi2", [(), ("plant", "human")], ids=["fmi3", "mixed"])
def test_hri_fmi3_round_trip_runs_bit_identical(tmp_path, native3, fmi2):
    """configs/hri_kr5_fmi3.toml (all FMI 3.0 with arrays; mixed: plant and human on their FMI
    2.0 versions) exported as .ssp: within OMSimulator's rules and the schema, the String
    ``robot`` parameters in our annotation, and the import runs bit for bit as the TOML."""
    cfg = _hri_config(tmp_path, native3, fmi2)
    system = load_and_validate(cfg, stop_time=1.0)
    ssp = export_ssp(system, tmp_path / "hri.ssp")
    text, versions = _ssp_parts(ssp)
    assert sorted(set(versions.values())) == (["2.0", "3.0"] if fmi2 else ["3.0"])
    assert _schema_errors(text) == [] and omsimulator_problems(text, versions) == []
    assert 'name="robot"' not in text  # a String: no connector, no ssv binding
    back = load_and_validate(ssp)
    assert back.config.instances["plant"].parameters["robot"] == "kr5_arc_true"
    assert list(back.config.instances["ntsm"].parameters) == ["robot", "mass_scale"]
    a, b = Master(system).run(), Master(back).run()
    assert a.ok and b.ok and a.names == b.names and len(a.times) == 101
    assert a.data.tobytes() == b.data.tobytes()


def test_an_ssd_as_omsimulator_writes_it_gives_the_step(tmp_path, fmus):
    """Without our annotation the step is OMSimulator's ``oms:FixedStepMaster stepSize``
    (written with six decimals, as ``SystemWC::exportToSSD_SimulationInformation`` does)."""
    text = f"""<?xml version="1.0"?>
<ssd:SystemStructureDescription version="1.0" name="oms"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd">
  <ssd:System name="root"><ssd:Elements>
    <ssd:Component name="src" type="application/x-fmu-sharedlibrary" source="{fmus["Ramp"]}"/>
  </ssd:Elements>
  <ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations>
    <oms:SimulationInformation><oms:FixedStepMaster description="oms-ma" stepSize="{{h}}"
      absoluteTolerance="0.000100" relativeTolerance="0.000100"/></oms:SimulationInformation>
  </oms:Annotations></ssc:Annotation></ssd:Annotations></ssd:System>
  <ssd:DefaultExperiment startTime="0.000000" stopTime="0.500000"/>
</ssd:SystemStructureDescription>"""
    ssd = write(tmp_path / "oms.ssd", text.replace("{h}", "0.100000"))
    system = load_and_validate(ssd)
    assert system.config.simulation.step == 0.1
    r = Master(system).run()
    assert r.ok and len(r.times) == 6
    bad = write(tmp_path / "bad.ssd", text.replace("{h}", "fast"))
    with pytest.raises(ConfigError, match="FixedStepMaster stepSize: expected a number > 0"):
        load_and_validate(bad)


def test_ssd_export_references_fmi3_fmus_where_they_are(tmp_path, native3):
    """An .ssd (not an archive) of the FMI 3.0 HRI system runs as the TOML config."""
    cfg = _hri_config(tmp_path, native3)
    system = load_and_validate(cfg, stop_time=0.2)
    (tmp_path / "x").mkdir()
    ssd = export_ssd(system, tmp_path / "x" / "hri.ssd")
    a, b = Master(system).run(), Master(load_and_validate(ssd)).run()
    assert a.ok and b.ok and np.array_equal(a.times, b.times)
    assert a.data.tobytes() == b.data.tobytes()


def test_a_connection_across_units_goes_to_our_annotation(tmp_path):
    """m into s: our validation warns, OMSimulator would refuse it (``rule_units``); the SSD
    leaves it out, our annotation keeps it in its place."""
    from cosim.config.ssp import load_ssp
    from cosim.engine.mock import MockComponent, mock_system

    src = MockComponent("Source", outputs={"x": 0.0, "t": 0.0}, units={"x": "m", "t": "s"})
    dst = MockComponent("Sink", inputs={"u": 0.0, "v": 0.0}, units={"u": "s", "v": "s"})
    src.info.units = {"m": {"m": 1}, "s": {"s": 1}}
    dst.info.units = {"s": {"s": 1}}
    system = mock_system({"src": src, "dst": dst}, ["src.x -> dst.u", "src.t -> dst.v"],
                         stop=1.0, step=0.5)  # fmt: skip
    ssd = export_ssd(system, tmp_path / "units.ssd")
    text = ssd.read_text()
    doc = minidom.parseString(text)
    mock = {c.getAttribute("source"): "2.0" for c in doc.getElementsByTagName("ssd:Component")}
    assert omsimulator_problems(text, mock) == []
    kept = [c.getAttribute("startConnector") for c in doc.getElementsByTagName("ssd:Connection")]
    assert kept == ["t"]
    # the rule does catch it when the connection is written into the SSD
    conns = doc.getElementsByTagName("ssd:Connections")[0]
    extra = doc.createElement("ssd:Connection")
    for k, v in (("startElement", "src"), ("startConnector", "x"), ("endElement", "dst"),
                 ("endConnector", "u")):  # fmt: skip
        extra.setAttribute(k, v)
    conns.appendChild(extra)
    assert rule_units(doc) == ["('src', 'x') -> ('dst', 'u'): unit mismatch m -> s"]
    cfg, problems = load_ssp(ssd)
    assert problems.items == []
    assert [(c.source, c.target) for c in cfg.connections] == [
        ("src.x", "dst.u"),
        ("src.t", "dst.v"),
    ]
