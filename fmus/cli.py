"""``robocosim inspect FMU`` and ``robocosim build-fmus`` (registered by ``cosim.cli``).

Handlers return the exit code: 0 ok, 1 the build failed, 2 bad input (missing or invalid FMU,
unknown FMU name). User errors print one message, never a traceback.

Examples
--------
The ports table of an extracted FMU folder (a spring's ``modelDescription.xml``, written in a
temporary folder):

>>> import tempfile
>>> from fmus.native.tables import model_description
>>> from fmus.ports import FmuSpec, Port
>>> spec = FmuSpec("Spring", "A linear spring f = k x.", (
...     Port("k", "parameter", "fixed", "N/m", 100.0, "Stiffness"),
...     Port("x", "input", "continuous", "m", 0.0, "Elongation"),
...     Port("f", "output", "continuous", "N", None, "Force",
...          depends_on=("x",), init_depends_on=("k",)),
... ))
>>> with tempfile.TemporaryDirectory() as folder:
...     xml = model_description(spec, "Spring", "{00000000-0000-0000-0000-000000000000}")
...     _ = (Path(folder) / "modelDescription.xml").write_bytes(xml)
...     print(format_ports(folder))
Spring (2.0, robocosim fmus.native (CasADi-generated C)): A linear spring f = k x.
name  causality  variability  type  unit  start  feedthrough  description
k     parameter  fixed        Real  N/m   100.0               Stiffness
x     input      continuous   Real  m     0.0                 Elongation
f     output     continuous   Real  N            x            Force
CoSimulation: needsExecutionTool=False canGetAndSetFMUstate=True canSerializeFMUstate=True
"""

from __future__ import annotations

import argparse
import re
import sys
import zipfile
from pathlib import Path

_STRUCTURED = re.compile(r"^(?P<base>.+)\[(?P<i>\d+)\]$")


def register(subparsers) -> None:
    """Add the ``inspect`` and ``build-fmus`` subcommands to an argparse subparsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The robocosim parser's subparsers; each subcommand sets ``func`` to its handler.
    """
    p = subparsers.add_parser(
        "inspect",
        help="print the ports table of an FMU",
        description="Print an FMU's model description as a table, one row per port: name, "
        "causality, variability, type, unit, start, feedthrough and description.",
    )
    p.add_argument("fmu", help="path to a .fmu file (or an extracted FMU folder)")
    p.set_defaults(func=cmd_inspect)
    p = subparsers.add_parser(
        "build-fmus",
        help="build the FMUs, Python and native C (idempotent), or those of one robot",
        description="Build the robocosim FMUs into the output folder: the pythonfmu FMUs and "
        "the native C ones (both unless --python or --native is given). With --robot FILE "
        "(a robot .toml, calibrated ones included) build that robot's RobotPlant and "
        "TrajectoryController instead, sized to its joints, with the robot embedded. An FMU "
        "whose sources are unchanged is not rebuilt unless --force is given.",
    )
    p.add_argument("--out", type=Path, default=Path("build/fmus"), help="output folder")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    kind = p.add_mutually_exclusive_group()
    kind.add_argument("--python", action="store_true", help="only the pythonfmu FMUs")
    kind.add_argument("--native", action="store_true", help="only the native C FMUs")
    p.add_argument(
        "--robot", type=Path, help="robot file (.toml) whose plant and controller FMUs to build"
    )
    p.add_argument("--tip", help="tip link of a URDF robot (default: its only leaf link)")
    p.add_argument(
        "names",
        nargs="*",
        help="models to build, e.g. RobotPlant or RobotPlantNative (default: all available)",
    )
    p.set_defaults(func=cmd_build_fmus)


def _rows(md) -> list[list[str]]:
    """One row per port: consecutive ``v[1]..v[m]`` with equal attributes are grouped."""
    outputs = {u.variable.name: u for u in md.outputs}
    rows: list[list[str]] = []
    group: list = []

    def attrs(v):
        deps = ""
        if v.name in outputs:
            d = outputs[v.name].dependencies
            deps = "-" if not d else ", ".join(sorted({_base(x.name) for x in d}))
        unit = v.unit or (getattr(v.declaredType, "unit", None) if v.declaredType else None)
        return (v.causality, v.variability, v.type, unit or "", v.description or "", deps)

    def flush():
        if not group:
            return
        first = group[0]
        name = first.name
        if getattr(first, "shape", None):  # an FMI 3.0 array: its element names' extent
            name += "[" + ",".join(f"1..{n}" for n in first.shape) + "]"
        if len(group) > 1:
            i0, i1 = _STRUCTURED.match(first.name)["i"], _STRUCTURED.match(group[-1].name)["i"]
            name = f"{_base(first.name)}[{i0}..{i1}]"
        starts = [v.start for v in group]
        start = (
            ""
            if starts[0] is None
            else (starts[0] if len(set(starts)) == 1 else "[" + ", ".join(map(str, starts)) + "]")
        )
        c, var, t, unit, desc, deps = attrs(first)
        rows.append([name, c, var, t, unit, str(start), deps, desc])
        group.clear()

    for v in md.modelVariables:
        m = _STRUCTURED.match(v.name)
        if group:
            prev = group[-1]
            pm = _STRUCTURED.match(prev.name)
            same = (
                m
                and pm
                and m["base"] == pm["base"]
                and int(m["i"]) == int(pm["i"]) + 1
                and attrs(v)[:4] == attrs(prev)[:4]
            )
            if not same:
                flush()
        group.append(v)
    flush()
    return rows


def _base(name: str) -> str:
    m = _STRUCTURED.match(name)
    return m["base"] if m else name


def format_ports(fmu: str | Path) -> str:
    """The ports table of an FMU's modelDescription.xml as aligned text.

    Consecutive vector elements ``v[1]..v[m]`` with equal attributes are one row ``v[1..m]``;
    ``feedthrough`` lists the inputs an output depends on directly (``-`` for none).

    Parameters
    ----------
    fmu : str or pathlib.Path
        A ``.fmu`` file or an extracted FMU folder.

    Returns
    -------
    str
        The model name, FMI version and generation tool, the table, and the CoSimulation
        capability flags.
    """
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    header = [
        "name",
        "causality",
        "variability",
        "type",
        "unit",
        "start",
        "feedthrough",
        "description",
    ]
    rows = [header, *_rows(md)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(header) - 1)]
    lines = [f"{md.modelName} ({md.fmiVersion}, {md.generationTool}): {md.description or ''}"]
    for r in rows:
        lines.append(
            "  ".join(c.ljust(w) for c, w in zip(r[:-1], widths, strict=True)) + "  " + r[-1]
        )
    cs = md.coSimulation
    if cs is not None:
        lines.append(
            f"CoSimulation: needsExecutionTool={cs.needsExecutionTool} "
            f"canGetAndSetFMUstate={cs.canGetAndSetFMUstate} "
            f"canSerializeFMUstate={cs.canSerializeFMUstate}"
        )
    return "\n".join(lines)


def cmd_inspect(args: argparse.Namespace) -> int:
    """Handler of ``robocosim inspect FMU``: print :func:`format_ports`.

    Parameters
    ----------
    args : argparse.Namespace
        ``fmu``: the path given.

    Returns
    -------
    int
        0, or 2 when the file is missing or not a readable FMU (message on stderr).
    """
    path = Path(args.fmu)
    if not path.exists():
        print(f"robocosim inspect: {path}: no such file; expected a .fmu file", file=sys.stderr)
        return 2
    try:
        text = format_ports(path)
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        print(f"robocosim inspect: {path}: not a readable FMU ({exc})", file=sys.stderr)
        return 2
    except Exception as exc:  # fmpy raises plain Exceptions for invalid XML
        print(f"robocosim inspect: {path}: invalid modelDescription.xml ({exc})", file=sys.stderr)
        return 2
    print(text)
    return 0


def _requested(names: list[str], python: bool, native: bool) -> tuple[list[str], list[str]]:
    """Model names per kind: a ``...Native`` name is a native FMU, any other both kinds."""
    py, nat = [], []
    for name in names:
        if name.endswith("Native"):
            nat.append(name[: -len("Native")])
        else:
            py.append(name)
            nat.append(name)
    return ([] if native else py), ([] if python else nat)


def cmd_build_fmus(args: argparse.Namespace) -> int:
    """Handler of ``robocosim build-fmus``: all FMUs, or those of one robot (``--robot``).

    Without ``--robot``: the pythonfmu FMUs (:func:`fmus.build.build_all`) and the native ones
    (:func:`fmus.native.build.build_all`). With it: :func:`fmus.robot_fmus.build_robot_fmus`.

    Parameters
    ----------
    args : argparse.Namespace
        ``out`` (folder), ``force``, ``python`` / ``native`` (one kind only), ``robot`` and
        ``tip`` (a robot file) and ``names`` (models to build, empty for all).

    Returns
    -------
    int
        0 when built or up to date, 1 when a build failed, 2 for bad input: an unknown FMU
        name, an unreadable robot file (message on stderr).
    """
    from fmus.build import ROBOT_SHELLS, SHELLS
    from fmus.native.models import MODELS

    def fail(message: str, code: int) -> int:
        print(f"robocosim build-fmus: {message}", file=sys.stderr)
        return code

    if args.tip is not None and args.robot is None:
        return fail("--tip needs --robot FILE", 2)
    known = list(ROBOT_SHELLS) if args.robot is not None else list(SHELLS)
    python, native = _requested(args.names, args.python, args.native)
    unknown = [n for n in python + native if n not in known or (n in native and n not in MODELS)]
    if unknown:
        choices = [*known, *(f"{n}Native" for n in known if n in MODELS)]
        return fail(f"unknown FMU {unknown[0]!r}; expected one of {', '.join(choices)}", 2)
    if args.robot is not None:
        return _build_robot(args, python, native, fail)
    try:
        status = 0
        if not args.native:
            status = _build_python(args, python)
        if not args.python and status == 0:
            from fmus.native.build import build_all as build_native

            status = build_native(args.out, args.force, native or None)
        return status
    except Exception as exc:
        return fail(f"build failed: {exc}", 1)


def _build_python(args: argparse.Namespace, names: list[str]) -> int:
    from fmus.build import build_all

    if args.names and not names:
        return 0  # only native names asked for
    return build_all(args.out, args.force, names or None)


def _build_robot(args: argparse.Namespace, python: list[str], native: list[str], fail) -> int:
    from fmus.robot_fmus import build_robot_fmus, load_robot_file

    try:
        robot = load_robot_file(args.robot, args.tip)
    except (ValueError, OSError) as exc:
        return fail(str(exc), 2)
    plan = []
    if not args.native and (python or not args.names):
        plan.append(("python", python))
    if not args.python and (native or not args.names):
        plan.append(("native", native))
    try:
        for kind, names in plan:
            for path, rebuilt in build_robot_fmus(robot, args.out, (kind,), names or None,
                                                  args.force):
                print(f"{'built' if rebuilt else 'ok   '} {path}")
    except Exception as exc:
        return fail(f"{args.robot}: build failed: {exc}", 1)
    return 0
