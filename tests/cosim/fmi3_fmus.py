"""Build the small FMI 3.0 C test FMUs (co-simulation) with gcc, and cache them.

One C source (``fmu3_c/fmi3_test.c``), one model per build (``-DMODEL_<name>``), with closed
forms:

- ``StateSpace``: ``x' = A x + B u`` by one explicit Euler step per doStep, ``x`` (Float64[2]),
  ``A`` (Float64[2, 2], row-major), ``B`` and ``x0`` (Float64[2]) arrays: for a constant ``u``
  and steps ``H``, ``x_k = x* + M^k (x0 - x*)`` with ``M = I + H A`` and ``x* = -A^-1 B u``.
- ``Feedthrough``: every FMI 3.0 type (Float32, Float64, Int8 ... UInt64, Boolean, String,
  Binary, Enumeration ``Mode`` {A=1, B=2, C=3}) and a Float64[3] array: ``<v>_out = <v>`` at
  once.
- ``Counter``: ``n = n0 + k`` (Int64, ``n0`` = 2^60 + 1 by default, beyond float64's 2^53),
  ``m = m0 - k`` (UInt64, ``m0`` = 2^64 - 2), ``k32 = k`` (UInt32) after k steps; a step starting
  at or after ``t_end`` (0.5 s) is not taken: ``terminateSimulation = true``, last successful
  time ``t``.
- ``Affine``: ``y = a u + b (1 + t)`` (direct feedthrough, FMU state get/set): two in a loop
  solve ``y1 = (a1 b2 + b1)(1 + t) / (1 - a1 a2)``.
- ``Clocked``: has an input Clock ``tick``, which the master does not support.

Each model's variables are listed here once; from them come ``modelDescription.xml`` and the
C header ``model.h`` (variable table, offsets ``OFF_<name>``, element counts ``CNT_<name>``,
start values); the FMI 3.0 functions the source does not define are generated from fmpy's
``fmi3FunctionTypes.h`` as stubs returning fmi3Error (``stubs.h``), since fmpy binds every
function of the standard. The FMUs are cached under ``build/test_fmus/<hash>/fmi3/``.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from tests.cosim.c_fmus import CFLAGS, compiler

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
SOURCE = HERE / "fmu3_c" / "fmi3_test.c"
WARNINGS = ("-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter")
#: storage array of each FMI 3.0 type in the C source, and its type code there
FIELD = {
    "Float32": "f32", "Float64": "f64", "Int8": "i8", "UInt8": "u8", "Int16": "i16",
    "UInt16": "u16", "Int32": "i32", "UInt32": "u32", "Int64": "i64", "UInt64": "u64",
    "Boolean": "b", "Enumeration": "i64", "Clock": "b", "String": "str", "Binary": "bin",
}  # fmt: skip
FIELDS = ("f32", "f64", "i8", "u8", "i16", "u16", "i32", "u32", "i64", "u64", "b")
CODE = {f: k for k, f in enumerate(FIELDS)} | {"str": 11, "bin": 12}
C_TYPE = {
    "f32": "fmi3Float32", "f64": "fmi3Float64", "i8": "fmi3Int8", "u8": "fmi3UInt8",
    "i16": "fmi3Int16", "u16": "fmi3UInt16", "i32": "fmi3Int32", "u32": "fmi3UInt32",
    "i64": "fmi3Int64", "u64": "fmi3UInt64", "b": "fmi3Boolean",
}  # fmt: skip
#: the functions fmi3_test.c defines (the others become stubs)
DEFINED = {
    "GetVersion", "SetDebugLogging", "InstantiateCoSimulation", "FreeInstance",
    "EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset", "DoStep",
    "EnterStepMode", "GetFMUState", "SetFMUState", "FreeFMUState", "SerializedFMUStateSize",
    "SerializeFMUState", "DeserializeFMUState", "GetString", "SetString", "GetBinary",
    "SetBinary",
} | {f"{io}{t}" for io in ("Get", "Set") for t in (
    "Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
    "UInt64", "Boolean")}  # fmt: skip

N0 = 2**60 + 1
M0 = 2**64 - 2
EVERY_TYPE = (
    ("f32", "Float32", 1.5), ("f64", "Float64", 0.0), ("i8", "Int8", -3), ("u8", "UInt8", 200),
    ("i16", "Int16", -30000), ("u16", "UInt16", 60000), ("i32", "Int32", -(2**31)),
    ("u32", "UInt32", 2**32 - 1), ("i64", "Int64", -(2**63)), ("u64", "UInt64", 2**64 - 1),
    ("b", "Boolean", False), ("s", "String", "init"), ("bin", "Binary", "00ff"),
    ("e", "Enumeration", 1),
)  # fmt: skip


def _var(name, typ, causality, start=None, shape=(), variability=None, **attrs) -> dict:
    return {"name": name, "type": typ, "causality": causality, "start": start,
            "shape": tuple(shape), "variability": variability, "attrs": attrs}  # fmt: skip


def _feedthrough_vars() -> list[dict]:
    ins, outs = [], []
    for name, typ, start in EVERY_TYPE:
        extra = {"declaredType": "Mode"} if typ == "Enumeration" else {}
        if name == "f64":
            extra = {"unit": "m"}
        ins.append(_var(name, typ, "input", start, **extra))
        outs.append(_var(f"{name}_out", typ, "output", None, **extra))
    ins.append(_var("fa", "Float64", "input", [0.0, 0.0, 0.0], (3,)))
    outs.append(_var("fa_out", "Float64", "output", None, (3,)))
    return ins + outs


MODELS: dict[str, dict] = {
    "StateSpace": {
        "vars": [
            _var("A", "Float64", "parameter", [-1.0, 0.5, 0.0, -2.0], (2, 2), "fixed"),
            _var("B", "Float64", "parameter", [1.0, 0.5], (2,), "fixed"),
            _var("x0", "Float64", "parameter", [1.0, -1.0], (2,), "fixed"),
            _var("u", "Float64", "input", 0.0),
            _var("x", "Float64", "output", None, (2,)),
        ],
        "deps": {"x": ""},
        "state": True,
    },
    "Feedthrough": {
        "vars": _feedthrough_vars(),
        "deps": {f"{n}_out": n for n, *_ in EVERY_TYPE} | {"fa_out": "fa"},
        "state": True,
    },
    "Counter": {
        "vars": [
            _var("n0", "Int64", "parameter", N0, (), "fixed"),
            _var("m0", "UInt64", "parameter", M0, (), "fixed"),
            _var("t_end", "Float64", "parameter", 0.5, (), "fixed", unit="s"),
            _var("n", "Int64", "output"),
            _var("m", "UInt64", "output"),
            _var("k32", "UInt32", "output"),
        ],
        "deps": {"n": "", "m": "", "k32": ""},
        "state": False,
        "experiment": {"startTime": 0.0, "stopTime": 1.0, "stepSize": 0.1},
    },
    "Affine": {
        "vars": [
            _var("a", "Float64", "parameter", 0.5, (), "fixed"),
            _var("b", "Float64", "parameter", 1.0, (), "fixed"),
            _var("u", "Float64", "input", 0.0),
            _var("y", "Float64", "output"),
        ],
        "deps": {"y": "u"},
        "state": True,
    },
    "Clocked": {
        "vars": [
            _var("tick", "Clock", "input", None, (), "discrete", intervalVariability="triggered"),
            _var("f64", "Float64", "input", 0.0),
            _var("f64_out", "Float64", "output"),
        ],
        "deps": {"f64_out": "f64"},
        "state": False,
    },
}


for _model in MODELS.values():  # the independent variable, value reference 0
    _model["vars"].insert(0, _var("time", "Float64", "independent", None, (), "continuous"))


def value_references(model: dict) -> dict[str, int]:
    """variable -> value reference (0 for ``time``, then 1, 2, ... in declaration order)."""
    return {v["name"]: k for k, v in enumerate(model["vars"])}


def _start_values(v: dict) -> list:
    start = v["start"]
    return list(start) if isinstance(start, list) else [start]


def _xml_start(typ: str, values: list) -> str:
    def one(x):
        if typ == "Boolean":
            return "true" if x else "false"
        return repr(float(x)) if typ.startswith("Float") else str(x)

    return " ".join(one(x) for x in values)


def model_description(name: str, token: str) -> str:
    """The FMI 3.0 modelDescription.xml of model ``name``."""
    model = MODELS[name]
    vrs = value_references(model)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" modelName="{name}" '
        f'instantiationToken="{token}" generationTool="robocosim tests" '
        'variableNamingConvention="structured">',
        f'  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true" '
        f'canGetAndSetFMUState="{"true" if model["state"] else "false"}" '
        f'canSerializeFMUState="{"true" if model["state"] else "false"}" '
        'hasEventMode="false"/>',
        '  <UnitDefinitions><Unit name="m"><BaseUnit m="1"/></Unit>'
        '<Unit name="s"><BaseUnit s="1"/></Unit></UnitDefinitions>',
        "  <TypeDefinitions>",
        '    <EnumerationType name="Mode"><Item name="A" value="1"/><Item name="B" value="2"/>'
        '<Item name="C" value="3"/></EnumerationType>',
        "  </TypeDefinitions>",
    ]
    if "experiment" in model:
        attrs = " ".join(f'{k}="{v!r}"' for k, v in model["experiment"].items())
        lines.append(f"  <DefaultExperiment {attrs}/>")
    lines.append("  <ModelVariables>")
    for v in model["vars"]:
        typ = v["type"]
        attrs = f'name="{v["name"]}" valueReference="{vrs[v["name"]]}" causality="{v["causality"]}"'
        if v["variability"]:
            attrs += f' variability="{v["variability"]}"'
        attrs += "".join(f" {a}={quoteattr(str(x))}" for a, x in v["attrs"].items())
        children = "".join(f'<Dimension start="{d}"/>' for d in v["shape"])
        if v["start"] is not None:
            if typ in ("String", "Binary"):
                children = (
                    "".join(f"<Start value={quoteattr(str(x))}/>" for x in _start_values(v))
                    + children
                )
            else:
                attrs += f" start={quoteattr(_xml_start(typ, _start_values(v)))}"
        lines.append(
            f"    <{typ} {attrs}>{children}</{typ}>" if children else f"    <{typ} {attrs}/>"
        )
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    outs = [v for v in model["vars"] if v["causality"] == "output"]
    for v in outs:
        deps = " ".join(str(vrs[d]) for d in model["deps"][v["name"]].split())
        lines.append(f'    <Output valueReference="{vrs[v["name"]]}" dependencies="{deps}"/>')
    for v in outs:
        lines.append(f'    <InitialUnknown valueReference="{vrs[v["name"]]}"/>')
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def _c_value(field: str, x) -> str:
    if field in ("f32", "f64"):
        return repr(float(x or 0.0))
    if field == "b":
        return "1" if x else "0"
    if field == "u64":
        return f"{int(x or 0)}ULL"
    if field == "i64":
        x = int(x or 0)
        return f"(-{-x - 1}LL - 1)" if x < 0 else f"{x}LL"
    if field == "u32":
        return f"{int(x or 0)}U"
    if field == "i32":
        x = int(x or 0)
        return f"(-{-x - 1} - 1)" if x < 0 else str(x)
    return str(int(x or 0))


def model_header(name: str, token: str) -> str:
    """The C header ``model.h`` of model ``name`` (see the module docstring)."""
    model = MODELS[name]
    vrs = value_references(model)
    size = dict.fromkeys((*FIELDS, "str", "bin"), 0)
    starts: dict[str, list] = {f: [] for f in size}
    table, offsets = [], {}
    out = ["/* generated by tests/cosim/fmi3_fmus.py */", "#pragma once", "#define STRMAX 256",
           "#define BINMAX 64"]  # fmt: skip
    for v in model["vars"]:
        field = FIELD[v["type"]]
        count = math.prod(v["shape"]) if v["shape"] else 1
        values = _start_values(v) if v["start"] is not None else [None]
        values = (values * count)[:count] if len(values) != count else values
        offsets[v["name"]] = (field, size[field], count)
        out.append(f"#define OFF_{v['name']} {size[field]}")
        out.append(f"#define CNT_{v['name']} {count}")
        table.append(f"{{{vrs[v['name']]}, {CODE[field]}, {size[field]}, {count}}}")
        starts[field] += values
        size[field] += count
    for f in FIELDS:
        vals = [_c_value(f, x) for x in starts[f]] or ["0"]
        out.append(f"#define N_{f} {size[f]}")
        out.append(f"static const {C_TYPE[f]} START_{f}[N_{f} + 1] = {{{', '.join(vals)}}};")
    out.append(f"#define N_str {size['str']}")
    strs = ['"' + str(x or "").replace('"', '\\"') + '"' for x in starts["str"]] or ['""']
    out.append(f"static const char *START_str[N_str + 1] = {{{', '.join(strs)}}};")
    out.append(f"#define N_bin {size['bin']}")
    blobs = [bytes.fromhex(x or "") for x in starts["bin"]] or [b""]
    out.append(
        "static const fmi3Byte START_bin[N_bin + 1][BINMAX] = {"
        + ", ".join("{" + ", ".join(str(b) for b in (blob or b"\0")) + "}" for blob in blobs)
        + "};"
    )
    sizes = ", ".join(str(len(b)) for b in blobs)
    out.append(f"static const size_t START_binlen[N_bin + 1] = {{{sizes}}};")
    out.append("typedef struct { unsigned vr; int type, off, count; } Var;")
    out.append(f"static const Var VARS[] = {{{', '.join(table)}}};")
    pairs = []
    for v in model["vars"]:
        src = v["name"][: -len("_out")]
        if v["name"].endswith("_out") and src in offsets:
            field, off, count = offsets[src]
            pairs.append(f"{{{CODE[field]}, {off}, {offsets[v['name']][1]}, {count}}}")
    pairs.append("{-1, 0, 0, 0}")
    out.append("typedef struct { int type, src, dst, count; } Pair;")
    out.append(f"static const Pair PAIRS[] = {{{', '.join(pairs)}}};")
    out.append(f'#define INSTANTIATION_TOKEN "{token}"')
    out.append(f"#define CAN_GET_SET_STATE {1 if model['state'] else 0}")
    return "\n".join(out) + "\n"


_TYPEDEF = re.compile(r"typedef\s+([\w ]+?\*?)\s*fmi3(\w+)TYPE\s*\(([^;]*?)\);", re.S)


def stubs(header: Path) -> str:
    """Definitions returning fmi3Error (NULL, nothing) of every function type of ``header``
    (fmpy's ``fmi3FunctionTypes.h``) that fmi3_test.c does not define."""
    out = ["/* generated by tests/cosim/fmi3_fmus.py: functions the test FMUs do not offer */"]
    for ret, name, params in _TYPEDEF.findall(header.read_text()):
        if name in DEFINED:
            continue
        params = " ".join(params.split())
        body = {"fmi3Status": "return fmi3Error;", "fmi3Instance": "return NULL;"}.get(
            ret.strip(), ""
        )
        out.append(f"{ret} fmi3{name}({params}) {{ {body} }}")
    return "\n".join(out) + "\n"


def _hash() -> str:
    import fmpy

    h = hashlib.sha256()
    h.update(SOURCE.read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(fmpy.__version__.encode())
    proc = subprocess.run([compiler(), "--version"], capture_output=True, text=True)
    h.update(proc.stdout.encode())
    h.update(" ".join(CFLAGS + WARNINGS).encode())
    return h.hexdigest()[:16]


def build_all(out_root: Path | None = None) -> dict[str, Path]:
    """Build (or reuse) every model; returns model name -> .fmu path."""
    import fmpy

    digest = _hash()
    out = (out_root or ROOT / "build" / "test_fmus") / digest / "fmi3"
    paths = {name: out / f"{name}.fmu" for name in MODELS}
    if all(p.is_file() for p in paths.values()):
        return paths
    include = Path(fmpy.__file__).parent / "c-code"
    for name in MODELS:
        if paths[name].is_file():
            continue
        token = (
            "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"robocosim-tests/fmi3/{name}/{digest}")) + "}"
        )
        with tempfile.TemporaryDirectory(prefix="rcs_fmu3_") as tmp:
            d = Path(tmp)
            (d / "model.h").write_text(model_header(name, token))
            (d / "stubs.h").write_text(stubs(include / "fmi3FunctionTypes.h"))
            so = d / f"{name}.so"
            cmd = [compiler(), *CFLAGS, *WARNINGS, f"-DMODEL_{name}", f"-I{d}", f"-I{include}"]
            cmd += [str(SOURCE), "-o", str(so), "-lm"]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode:
                raise RuntimeError(f"compiling {SOURCE} failed: {' '.join(cmd)}\n{proc.stderr}")
            target = paths[name]
            target.parent.mkdir(parents=True, exist_ok=True)
            staged = target.with_name(f".{name}.{os.getpid()}.fmu")
            with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", model_description(name, token))
                z.write(so, f"binaries/x86_64-linux/{name}.so")
            os.replace(staged, target)
    return paths
