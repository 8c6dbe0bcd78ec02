"""``modelDescription.xml`` completed from a port table: units, start values, model structure.

pythonfmu (and the native FMUs' generator) write the variables;
:func:`postprocess_model_description` adds what they omit or write inexactly, from the FMU's
:class:`fmus.ports.FmuSpec`: units and ``<UnitDefinitions>``, Real start values as the shortest
round-trip ``repr``, ``<Outputs>`` with their real ``dependencies`` (direct feedthrough), the
``<InitialUnknowns>`` and the :data:`CAPABILITIES` flags. Both builds use it (:mod:`fmus.build`
for the Python FMUs, :mod:`fmus.native.tables` for the native ones), so it sits below both.

Examples
--------
The post-processing of a spring's model description (``f = k x``, the output fed through
from ``x``) adds the units and the model structure, with FMI's 1-based
indices (``f`` is variable 3, ``x`` variable 2, ``k`` variable 1):

>>> from fmus.ports import FmuSpec, Port
>>> spec = FmuSpec("Spring", "A linear spring f = k x.", (
...     Port("k", "parameter", "fixed", "N/m", 100.0, "Stiffness"),
...     Port("x", "input", "continuous", "m", 0.0, "Elongation"),
...     Port("f", "output", "continuous", "N", None, "Force",
...          depends_on=("x",), init_depends_on=("k",)),
... ))
>>> def variable(name, causality, variability, start):
...     real = "<Real/>" if start is None else f'<Real start="{start}"/>'
...     return (f'<ScalarVariable name="{name}" causality="{causality}" '
...             f'variability="{variability}">{real}</ScalarVariable>')
>>> xml = ('<fmiModelDescription fmiVersion="2.0"><CoSimulation/><ModelVariables>'
...        + variable("k", "parameter", "fixed", 100.0)
...        + variable("x", "input", "continuous", 0.0)
...        + variable("f", "output", "continuous", None)
...        + "</ModelVariables><ModelStructure/></fmiModelDescription>")
>>> root = ET.fromstring(postprocess_model_description(xml.encode(), spec))
>>> [u.get("name") for u in root.find("UnitDefinitions")]
['N', 'N/m', 'm']
>>> structure = root.find("ModelStructure")
>>> [(part.tag, [(u.get("index"), u.get("dependencies")) for u in part]) for part in structure]
[('Outputs', [('3', '2')]), ('InitialUnknowns', [('3', '1 2')])]
"""

from __future__ import annotations

from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

from fmus.ports import UNITS, FmuSpec

#: FMI 2.0 CoSimulation capability flags written into every modelDescription.xml.
CAPABILITIES = {
    "needsExecutionTool": False,
    "canHandleVariableCommunicationStepSize": True,
    "canBeInstantiatedOnlyOncePerProcess": False,
    "canGetAndSetFMUstate": True,
    "canSerializeFMUstate": True,
}


def _indices(root: ET.Element) -> dict[str, int]:
    variables = root.find("ModelVariables")
    return {sv.get("name"): i + 1 for i, sv in enumerate(variables.findall("ScalarVariable"))}


def postprocess_model_description(
    xml_text: bytes, spec: FmuSpec, capabilities: dict | None = None
) -> bytes:
    """Add units, UnitDefinitions, Outputs dependencies and InitialUnknowns from ``spec``.

    Also sets the :data:`CAPABILITIES` flags on ``<CoSimulation>`` and rewrites Real start
    values as the shortest round-trip ``repr`` (pythonfmu writes 16 significant digits).

    Parameters
    ----------
    xml_text : bytes
        A ``modelDescription.xml`` whose variables are ``spec``'s scalars.
    spec : fmus.ports.FmuSpec
        The port table.
    capabilities : dict or None, optional
        Further ``<CoSimulation>`` flags of this FMU (the derivative flags of a Python shell,
        ``fmus.build.derivative_capabilities``), over :data:`CAPABILITIES`; default none.

    Returns
    -------
    bytes
        The pretty-printed, UTF-8 ``modelDescription.xml`` (InitialUnknowns in ascending
        index order, as FMI 2.0 requires).
    """
    root = ET.fromstring(xml_text)
    cosim = root.find("CoSimulation")
    for key, value in {**CAPABILITIES, **(capabilities or {})}.items():
        cosim.set(key, str(value).lower())

    used_units = sorted({u for p in spec.ports for u in p.units() if u is not None})
    if used_units:
        units_el = ET.Element("UnitDefinitions")
        for unit in used_units:
            u = ET.SubElement(units_el, "Unit", name=unit)
            ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in UNITS[unit].items()})
        root.insert(list(root).index(cosim) + 1, units_el)

    index = _indices(root)
    by_name = {sv.get("name"): sv for sv in root.find("ModelVariables")}
    for port in spec.ports:
        for scalar, unit in zip(port.scalar_names(), port.units(), strict=True):
            if unit is not None and port.type == "Real":
                by_name[scalar].find("Real").set("unit", unit)
        if port.type == "Real" and port.causality != "output":
            # pythonfmu writes 16 significant digits, not always the double itself (2 pi 2.7)
            for scalar, start in zip(port.scalar_names(), port.start_values(), strict=True):
                real = by_name[scalar].find("Real")
                if start is not None and real.get("start") is not None:
                    real.set("start", repr(float(start)))

    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = spec.by_causality("output")
    if outputs:
        out_el = ET.SubElement(structure, "Outputs")
        init_el = ET.SubElement(structure, "InitialUnknowns")
        for port in outputs:
            feed = [index[s] for dep in port.depends_on for s in spec.port(dep).scalar_names()]
            init = [index[s] for dep in port.init_depends_on for s in spec.port(dep).scalar_names()]
            init += feed
            for scalar in port.scalar_names():
                ET.SubElement(
                    out_el,
                    "Unknown",
                    index=str(index[scalar]),
                    dependencies=" ".join(map(str, sorted(set(feed)))),
                )
            if port.initial in (None, "calculated", "approx"):
                for scalar in port.scalar_names():
                    ET.SubElement(
                        init_el,
                        "Unknown",
                        index=str(index[scalar]),
                        dependencies=" ".join(map(str, sorted(set(init)))),
                    )
        # InitialUnknowns are sorted by index (FMI 2.0 requires ascending order)
        items = sorted(init_el, key=lambda e: int(e.get("index")))
        for child in list(init_el):
            init_el.remove(child)
        init_el.extend(items)
        if not items:
            structure.remove(init_el)
    pretty = parseString(ET.tostring(root, encoding="UTF-8")).toprettyxml(
        indent="  ", encoding="UTF-8"
    )
    return b"\n".join(line for line in pretty.splitlines() if line.strip()) + b"\n"
