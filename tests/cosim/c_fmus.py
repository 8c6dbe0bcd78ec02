"""Build the small C test FMUs (FMI 2.0 co-simulation) with gcc, and cache them.

Four C sources, one or more models each, one model per build (``-DMODEL_<name>``), listed in
:data:`FAMILIES`; their fmi2Get/fmi2Set functions come from the macros of one header,
:data:`GETSET` (``fmu_c/fmu_getset.h``):

- ``small_fmu`` (``fmu_c/small_fmu.c``), for the stepping kernel's tests and bench:
  ``VanDerPol`` (x1' = x2, x2' = mu (1 - x1^2) x2 - x1 + u) and ``Feedthrough`` (y, yi, yb =
  u, ui, ub; an error, a terminate or a warning from a given time on).
- ``lag_fmu`` (``fmu_c/lag_fmu.c``): ``Lag``, ``x' = -a x + b u``, ``y = x``, stepped exactly for
  an input extrapolated with its derivative; it provides ``y'`` and takes ``u'``
  (``maxOutputDerivativeOrder`` 1, ``canInterpolateInputs``), for the coupling order.
- ``hostile`` (``fmu_c/hostile_fmu.c``): ``Hostile``, y' = 1 + u (explicit Euler), n = the
  doSteps done, z = 2 y; parameter ``mode`` picks one way to misbehave (crash, abort, exit,
  hang, NaN, chdir, rounding mode, a refused output, warnings, a flood of output) from doStep
  ``at_step`` on, for the master's failure tests.
- ``testfmu`` (``native_src/testfmu.c``), FMUs of every kind for the master, with closed forms:

  - ``Counter``: ``n(t_k) = k`` (Integer), ``odd = n % 2`` (Boolean); a step starting at or
    after ``t_end`` (default 0.5 s) is refused with fmi2Discard + fmi2Terminated (no FMU state
    get/set).
  - ``Feedthrough``: ``r_out, i_out, b_out, s_out, e_out = r, i, b, s, e`` at once (every
    type; ``r_out``'s unit comes from its declared type ``Length`` [m]; ``e`` is an
    Enumeration ``Mode`` {A=1, B=2, C=3}).
  - ``FirstOrder``: explicit Euler on ``dx/dt = (u - x)/tau``: for a constant ``u`` and steps
    of ``H``: ``x_m = u + (x0 - u) (1 - H/tau)^m``.
  - ``Affine``: ``y = a u + b (1 + t)`` (direct feedthrough): two of them in a loop solve
    ``y1 = (a1 b2 + b1)(1 + t) / (1 - a1 a2)`` (with ``b2`` scaled likewise).
  - ``Resource``: reads ``resources/value.txt`` ("42.5 héllo wörld") at instantiation:
    ``value`` = 42.5, ``text`` = "héllo wörld".

Each model's variables are listed here once; from them come ``modelDescription.xml`` and the C
header ``model.h``. A source keeps each FMI type's values in one array (its ``layout``: letter
``A`` per type); the header defines ``A_<variable>`` (the index in that array, which is also the
value reference), ``NA`` (the array's size), ``A_START`` (the start values), ``MODEL_GUID`` and
``CAN_GET_SET_STATE``. The FMUs are cached under ``build/test_fmus/<hash>/<family>/`` (hash of
the sources, this file, fmpy's version, the compiler and its flags), so a session builds each
at most once. Used by the tests and by bench/.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared", "-std=c99", "-D_POSIX_C_SOURCE=200809L")
#: the warnings a source is held to, as errors
STRICT = ("-Wall", "-Wextra", "-Werror")
#: The fmi2Get/fmi2Set block every C test FMU includes (part of each family's hash).
GETSET = HERE / "fmu_c" / "fmu_getset.h"
RESOURCE_TEXT = "42.5 héllo wörld"
#: the Resource FMU is copied here: spaces and non-ASCII characters in the extracted path
RESOURCE_NAME = "dir with spaces ü/Résource modèl.fmu"
#: C type of each array letter of a layout
C_TYPES = {"R": "double", "I": "int", "B": "int", "S": "const char *"}


@dataclass(frozen=True)
class Family:
    """One C source and the models it builds.

    ``layout``: FMI type -> the letter of the array that holds it. ``cflags``: flags besides
    :data:`CFLAGS` (the warnings it is clean of). ``models``: name -> ``vars``
    (name, type, causality, variability, start, attributes), ``deps`` (output -> the inputs it
    depends on, space separated), ``state`` (FMU state get/set), and optionally
    ``experiment`` (DefaultExperiment), ``resources`` (file -> text) and ``file`` (the FMU's
    path below the family's folder, default ``<name>.fmu``).
    """

    source: Path
    layout: dict[str, str]
    cflags: tuple[str, ...]
    models: dict[str, dict]


def _parameter(name: str, typ: str, start, unit: str | None = None) -> tuple:
    return (name, typ, "parameter", "fixed", start, {"unit": unit} if unit else {})


FAMILIES: dict[str, Family] = {
    "small_fmu": Family(
        HERE / "fmu_c" / "small_fmu.c",
        {"Real": "R", "Integer": "I", "Boolean": "B"},
        STRICT,
        {
            "VanDerPol": {
                "vars": [
                    _parameter("mu", "Real", 1.0),
                    _parameter("x1_0", "Real", 2.0),
                    _parameter("x2_0", "Real", 0.0),
                    _parameter("substeps", "Integer", 1),
                    ("u", "Real", "input", "continuous", 0.0, {}),
                    ("x1", "Real", "output", "continuous", None, {}),
                    ("x2", "Real", "output", "continuous", None, {}),
                    ("positive", "Boolean", "output", "discrete", None, {}),
                    ("crossings", "Integer", "output", "discrete", None, {}),
                ],
                # the outputs depend on the state only
                "deps": {"x1": "", "x2": "", "positive": "", "crossings": ""},
                "state": True,
            },
            "Feedthrough": {
                "vars": [
                    _parameter("error_at", "Real", -1.0),
                    _parameter("terminate_at", "Real", -1.0),
                    _parameter("warn_at", "Real", -1.0),
                    ("u", "Real", "input", "continuous", 0.0, {}),
                    ("ui", "Integer", "input", "discrete", 0, {}),
                    ("ub", "Boolean", "input", "discrete", False, {}),
                    ("y", "Real", "output", "continuous", None, {}),
                    ("yi", "Integer", "output", "discrete", None, {}),
                    ("yb", "Boolean", "output", "discrete", None, {}),
                ],
                "deps": {"y": "u", "yi": "ui", "yb": "ub"},
                "state": True,
            },
        },
    ),
    "lag_fmu": Family(
        HERE / "fmu_c" / "lag_fmu.c",
        {"Real": "R"},
        STRICT,
        {
            "Lag": {
                "vars": [
                    _parameter("a", "Real", 1.0, "1/s"),
                    _parameter("b", "Real", 1.0, "1/s"),
                    _parameter("x0", "Real", 0.0),
                    ("u", "Real", "input", "continuous", 0.0, {}),
                    ("y", "Real", "output", "continuous", None, {}),
                ],
                "deps": {"y": ""},
                "state": True,
                "capabilities": {"maxOutputDerivativeOrder": "1", "canInterpolateInputs": "true"},
            },
        },
    ),
    "hostile": Family(
        HERE / "fmu_c" / "hostile_fmu.c",
        {"Real": "R", "Integer": "I", "Boolean": "B"},
        STRICT,
        {
            "Hostile": {
                "vars": [
                    _parameter("mode", "Integer", 0),
                    _parameter("at_step", "Integer", 500),
                    ("u", "Real", "input", "continuous", 0.0, {}),
                    ("y", "Real", "output", "continuous", 0.0, {}),
                    ("n", "Integer", "output", "discrete", 0, {}),
                    ("z", "Real", "output", "continuous", 0.0, {}),
                ],
                "deps": {"y": "", "n": "", "z": ""},
                "state": False,
            },
        },
    ),
    "testfmu": Family(
        HERE / "native_src" / "testfmu.c",
        {"Real": "R", "Integer": "I", "Boolean": "I", "Enumeration": "I", "String": "S"},
        (),
        {
            "Counter": {
                "vars": [
                    _parameter("t_end", "Real", 0.5, "s"),
                    ("n", "Integer", "output", "discrete", None, {}),
                    ("odd", "Boolean", "output", "discrete", None, {}),
                ],
                "deps": {"n": "", "odd": ""},
                "state": False,
                "experiment": {"startTime": 0.0, "stopTime": 1.0, "stepSize": 0.1},
            },
            "Feedthrough": {
                "vars": [
                    ("r", "Real", "input", "continuous", 0.0, {"unit": "m"}),
                    ("i", "Integer", "input", "discrete", 0, {}),
                    ("b", "Boolean", "input", "discrete", False, {}),
                    ("s", "String", "input", "discrete", "init", {}),
                    ("e", "Enumeration", "input", "discrete", 1, {"declaredType": "Mode"}),
                    ("r_out", "Real", "output", "continuous", None, {"declaredType": "Length"}),
                    ("i_out", "Integer", "output", "discrete", None, {}),
                    ("b_out", "Boolean", "output", "discrete", None, {}),
                    ("s_out", "String", "output", "discrete", None, {}),
                    ("e_out", "Enumeration", "output", "discrete", None, {"declaredType": "Mode"}),
                ],
                "deps": {"r_out": "r", "i_out": "i", "b_out": "b", "s_out": "s", "e_out": "e"},
                "state": True,
            },
            "FirstOrder": {
                "vars": [
                    _parameter("tau", "Real", 0.5, "s"),
                    _parameter("x0", "Real", 1.0),
                    ("u", "Real", "input", "continuous", 0.0, {}),
                    ("x", "Real", "output", "continuous", None, {}),
                ],
                "deps": {"x": ""},
                "state": True,
            },
            "Affine": {
                "vars": [
                    _parameter("a", "Real", 0.5),
                    _parameter("b", "Real", 1.0),
                    ("u", "Real", "input", "continuous", 0.0, {}),
                    ("y", "Real", "output", "continuous", None, {}),
                ],
                "deps": {"y": "u"},
                "state": True,
            },
            "Resource": {
                "vars": [
                    ("value", "Real", "output", "discrete", None, {}),
                    ("text", "String", "output", "discrete", None, {}),
                ],
                "deps": {"value": "", "text": ""},
                "state": True,
                "resources": {"value.txt": RESOURCE_TEXT + "\n"},
                "file": RESOURCE_NAME,
            },
        },
    ),
}


def value_references(family: Family, model: dict) -> dict[str, tuple[str, int]]:
    """variable -> (array letter, index = value reference) in the family's layout."""
    count = dict.fromkeys(set(family.layout.values()), 0)
    out = {}
    for name, typ, *_ in model["vars"]:
        arr = family.layout[typ]
        out[name] = (arr, count[arr])
        count[arr] += 1
    return out


def _start_text(typ: str, start) -> str:
    if typ == "Boolean":
        return "true" if start else "false"
    return repr(float(start)) if typ == "Real" else str(start)


def model_description(family: Family, name: str, guid: str) -> str:
    model = family.models[name]
    vrs = value_references(family, model)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{guid}" '
        'generationTool="robocosim tests" variableNamingConvention="structured" '
        'numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true" '
        f'canGetAndSetFMUstate="{"true" if model["state"] else "false"}" '
        'canNotUseMemoryManagementFunctions="true"'
        + "".join(f' {k}="{v}"' for k, v in model.get("capabilities", {}).items())
        + "/>",
        '  <UnitDefinitions><Unit name="m"/><Unit name="s"/></UnitDefinitions>',
        "  <TypeDefinitions>",
        '    <SimpleType name="Length"><Real quantity="Length" unit="m"/></SimpleType>',
        '    <SimpleType name="Mode"><Enumeration><Item name="A" value="1"/>'
        '<Item name="B" value="2"/><Item name="C" value="3"/></Enumeration></SimpleType>',
        "  </TypeDefinitions>",
    ]
    if "experiment" in model:
        attrs = " ".join(f'{k}="{v!r}"' for k, v in model["experiment"].items())
        lines.append(f"  <DefaultExperiment {attrs}/>")
    lines.append("  <ModelVariables>")
    index = {}
    for k, (vname, typ, caus, var, start, attrs) in enumerate(model["vars"], start=1):
        index[vname] = k
        extra = "".join(f" {a}={quoteattr(str(v))}" for a, v in attrs.items())
        st = "" if start is None else f" start={quoteattr(_start_text(typ, start))}"
        lines.append(
            f'    <ScalarVariable name="{vname}" valueReference="{vrs[vname][1]}" '
            f'causality="{caus}" variability="{var}"><{typ}{st}{extra}/></ScalarVariable>'
        )
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    outs = [v for v in model["vars"] if v[2] == "output"]
    lines.append("    <Outputs>")
    for v in outs:
        deps = " ".join(str(index[d]) for d in model["deps"][v[0]].split())
        lines.append(f'      <Unknown index="{index[v[0]]}" dependencies="{deps}"/>')
    lines.append("    </Outputs>")
    if outs:
        lines.append("    <InitialUnknowns>")
        lines += [f'      <Unknown index="{index[v[0]]}"/>' for v in outs]
        lines.append("    </InitialUnknowns>")
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def _c_start(arr: str, start) -> str:
    if arr == "R":
        return repr(float(start or 0.0))
    if arr == "S":
        return '"' + str(start or "").replace('"', '\\"') + '"'
    return str(int(start or 0))


def model_header(family: Family, name: str, guid: str) -> str:
    model = family.models[name]
    vrs = value_references(family, model)
    letters = sorted(set(family.layout.values()), key="RIBS".index)
    starts: dict[str, list[str]] = {a: [] for a in letters}
    lines = ["/* generated by tests/cosim/c_fmus.py */", "#pragma once"]
    for vname, _typ, _caus, _var, start, _attrs in model["vars"]:
        arr, k = vrs[vname]
        lines.append(f"#define {arr}_{vname} {k}")
        starts[arr].append(_c_start(arr, start))
    for arr in letters:
        vals = starts[arr] or [_c_start(arr, None)]
        lines.append(f"#define N{arr} {len(starts[arr])}")
        lines.append(f"static const {C_TYPES[arr]} {arr}_START[] = {{{', '.join(vals)}}};")
    lines.append(f'#define MODEL_GUID "{guid}"')
    lines.append(f"#define CAN_GET_SET_STATE {1 if model['state'] else 0}")
    return "\n".join(lines) + "\n"


def compiler() -> str:
    """``$CC``, else gcc, else cc."""
    return os.environ.get("CC") or shutil.which("gcc") or "cc"


def _hash(family: Family) -> str:
    import fmpy

    h = hashlib.sha256()
    h.update(family.source.read_bytes())
    h.update(GETSET.read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(fmpy.__version__.encode())
    proc = subprocess.run([compiler(), "--version"], capture_output=True, text=True)
    h.update(proc.stdout.encode())
    h.update(" ".join(CFLAGS + family.cflags).encode())
    return h.hexdigest()[:16]


def build_all(family: str = "testfmu", out_root: Path | None = None) -> dict[str, Path]:
    """Build (or reuse) every model of ``family``; returns model name -> .fmu path."""
    import fmpy

    fam = FAMILIES[family]
    digest = _hash(fam)
    out = (out_root or ROOT / "build" / "test_fmus") / digest / family
    paths = {name: out / m.get("file", f"{name}.fmu") for name, m in fam.models.items()}
    if all(p.is_file() for p in paths.values()):
        return paths
    include = Path(fmpy.__file__).parent / "c-code"
    for name, model in fam.models.items():
        if paths[name].is_file():
            continue
        guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"robocosim-tests/{family}/{name}/{digest}"))
        with tempfile.TemporaryDirectory(prefix="rcs_cfmu_") as tmp:
            d = Path(tmp)
            (d / "model.h").write_text(model_header(fam, name, guid))
            so = d / f"{name}.so"
            cmd = [compiler(), *CFLAGS, *fam.cflags, f"-DMODEL_{name}", f"-I{d}", f"-I{include}"]
            cmd += [str(fam.source), "-o", str(so), "-lm"]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode:
                raise RuntimeError(f"compiling {fam.source} failed: {' '.join(cmd)}\n{proc.stderr}")
            target = paths[name]
            target.parent.mkdir(parents=True, exist_ok=True)
            staged = target.with_name(f".{name}.{os.getpid()}.fmu")
            with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", model_description(fam, name, guid))
                z.write(so, f"binaries/linux64/{name}.so")
                for fname, text in model.get("resources", {}).items():
                    z.writestr(f"resources/{fname}", text.encode("utf-8"))
            os.replace(staged, target)
    return paths
