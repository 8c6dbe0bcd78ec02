"""Build infrastructure: validation, modelDescription post-processing, resource locations,
self-contained resources, idempotent builds. Runs against every FMU the build produced."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmus import build
from fmus.controller_ports import SPECS
from fmus.ports import UNITS, FmuSpec, Port
from fmus.vendor import vendor_name

PY = sys.executable


def test_every_built_fmu_validates_with_zero_messages(built_fmus):
    assert built_fmus, "no FMU was built"
    for name, path in built_fmus.items():
        assert validate_fmu(str(path)) == [], name


def test_model_structure_follows_port_table(built_fmus):
    for name, path in built_fmus.items():
        spec = SPECS[name]
        md = read_model_description(str(path))
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
        assert md.coSimulation.needsExecutionTool is False
        names = [v.name for v in md.modelVariables]
        assert names == spec.scalar_names()
        by_var = {u.variable.name: u for u in md.outputs}
        for port in spec.by_causality("output"):
            feed = {s for d in port.depends_on for s in spec.port(d).scalar_names()}
            for scalar in port.scalar_names():
                deps = {v.name for v in (by_var[scalar].dependencies or [])}
                assert deps == feed, (name, scalar)  # real feedthrough, "" when none
        initial = {u.variable.name for u in md.initialUnknowns}
        assert initial == {s for p in spec.by_causality("output") for s in p.scalar_names()}
        units = {
            s: u for p in spec.ports for s, u in zip(p.scalar_names(), p.units(), strict=False)
        }
        for v in md.modelVariables:
            port = spec.port(v.name.split("[")[0])
            assert v.unit == (units[v.name] if port.type == "Real" else None), v.name
        assert {u.name for u in md.unitDefinitions} <= set(UNITS)


def test_port_table_rejects_bad_rows():
    with pytest.raises(ValueError, match="unit 'furlong'"):
        Port("x", "input", "continuous", "furlong", 0.0, "bad unit")
    with pytest.raises(ValueError, match="start has 2 values, expected 3"):
        Port("x", "input", "continuous", "m", (0.0, 1.0), "bad start", size=3)
    with pytest.raises(ValueError, match="outputs are calculated"):
        Port("y", "output", "continuous", "m", 1.0, "output with start")
    y = Port("y", "output", "continuous", "m", None, "y", depends_on=("nope",))
    with pytest.raises(ValueError, match="depends_on 'nope' is no input"):
        FmuSpec("Bad", "bad", (y,))
    assert Port("q", "input", "continuous", "rad", 0.0, "q", size=2).scalar_names() == [
        "q[1]",
        "q[2]",
    ]


def test_build_is_idempotent(built_fmus, tmp_path):
    found, _ = build.available_shells()
    info = found["Human"]
    path, rebuilt = build.build_fmu(info, tmp_path)
    assert rebuilt
    stamp = path.stat().st_mtime_ns
    again, rebuilt = build.build_fmu(info, tmp_path)
    assert not rebuilt and again.stat().st_mtime_ns == stamp


def test_fmu_bundles_project_code_and_prebuilt_functions(built_fmus):
    with zipfile.ZipFile(built_fmus["RobotPlant"]) as z:
        names = set(z.namelist())
        entry = z.read("resources/slavemodule.txt").decode()
    package = vendor_name("RobotPlant", build.stored_hash(built_fmus["RobotPlant"]))
    assert entry == f"{package}_fmu" and f"resources/{entry}.py" in names
    assert f"resources/{package}/fmus/shell.py" in names
    assert f"resources/{package}/plant/dynamics.py" in names
    assert f"resources/{package}/plant/robots/kr5_arc_true.toml" in names
    assert not any(n.startswith(("resources/plant/", "resources/fmus/")) for n in names)
    for key in ("plant_step_1", "plant_step_4", "plant_output", "plant_orientation"):
        assert f"resources/casadi_functions/{key}.casadi" in names
        assert f"resources/casadi_functions/{key}.so" in names
    assert "resources/casadi_functions/manifest.json" in names
    assert "resources/requirements.txt" in names
    assert not any("native" in n or "__pycache__" in n for n in names)


_RUNNER = textwrap.dedent(
    """
    import sys
    # Drop the editable install of robocosim and the repository: only third-party packages stay.
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in getattr(f, "__module__", "")]
    sys.path_hooks[:] = [h for h in sys.path_hooks if "editable" not in repr(h).lower()]
    sys.path[:] = [p for p in sys.path if p and "__editable__" not in p
                   and (not p.startswith({repo!r}) or p.startswith({repo!r} + "/.venv"))]
    sys.path_importer_cache.clear()
    try:
        import plant  # noqa: F401
        raise SystemExit("plant importable from outside the FMU")
    except ModuleNotFoundError:
        pass
    from fmpy import simulate_fmu
    res = simulate_fmu({fmu!r}, stop_time=0.05, output_interval=0.01,
                       start_values={{"amplitude": 0.0, "x[1]": 0.6046643914627151}},
                       output=["f[1]"])
    print("plant from", sys.modules["plant"].__file__ if "plant" in sys.modules else None)
    print("f1", repr(float(res["f[1]"][-1])))
    """
)


def test_fmu_runs_from_clean_directory_without_project_on_path(built_fmus, tmp_path):
    code = _RUNNER.format(repo=str(build.ROOT), fmu=str(built_fmus["Human"]))
    proc = subprocess.run(
        [PY, "-c", code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = dict(line.split(" ", 1) for line in proc.stdout.strip().splitlines()[-2:])
    assert str(build.ROOT) not in lines["plant"]
    # f0 = 0, K_h = 0.2 s, K_f = 1, K_c = 500 N/m, e = x_d - x = 0.1 m: f = 50 (1 - e^{-t/0.2})
    assert float(lines["f1"]) == pytest.approx(50 * (1 - 2.718281828459045**-0.25), rel=1e-6)


_FORMS = {
    # form -> instantiates? pythonfmu 0.7's C wrapper alone only strips a literal "file://" and
    # decodes "%20" (the last three crash it); the status layer (fmus/status_shim.c) decodes all
    "file:///{p}": True,
    "file:////{p}": True,
    "/{p}": True,
    "file:/{p}": True,
    "file://localhost/{p}": True,
    "file:///{q}": True,
}


@pytest.mark.parametrize("form", list(_FORMS))
def test_resource_location_forms(built_fmus, form, tmp_path):
    """Every URI form of a local folder instantiates (``q``: the path with each ``/`` written
    ``%2F``), through the status layer's decoding (docs/fmus/README.md)."""
    script = textwrap.dedent(
        f"""
        import sys, pathlib
        sys.path.insert(0, {str(build.ROOT)!r})
        from tests.fmus.fmu_helpers import Extracted
        ex = Extracted(pathlib.Path({str(built_fmus["Human"])!r}))
        res = str(pathlib.Path(ex.dir, "resources").resolve()).lstrip("/")
        q = res.replace("/", "%2F")
        inst = ex.instance(resource_uri={form!r}.format(p=res, q=q))
        inst.init()
        print("STEP", inst.step(0.0, 0.01))
        """
    )
    proc = subprocess.run(
        [PY, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    # "STEP ok" printed is success: see docs/fmus/README.md for the exit-time aborts measured
    works = "STEP ok" in proc.stdout
    assert works == _FORMS[form], proc.stdout + proc.stderr[-2000:]


def test_generated_doc_pages_are_up_to_date():
    from fmus.docs import DOCS, pages

    for name, text in pages().items():
        assert (DOCS / name).read_text() == text, f"docs/fmus/{name} is stale: python -m fmus.docs"


def test_doc_pages_show_no_sphinx_roles():
    # Markdown shows ":class:`x`" as it is written: the generated pages carry code spans
    from fmus.docs import DOCS, ROLE

    for page in sorted(DOCS.glob("*.md")):
        text = page.read_text()
        assert not re.search(r":[a-z]+:`", text), f"{page.name}: {ROLE.findall(text)[:3]}"


def test_cli_inspect_prints_ports_and_rejects_bad_input(built_fmus, tmp_path, capsys):
    import argparse

    from fmus import cli

    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(["inspect", str(built_fmus["Human"])])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "x_d[1..3]" in out and "output" in out and "needsExecutionTool=False" in out
    bad = tmp_path / "bad.fmu"
    bad.write_text("not a zip")
    for target in (bad, tmp_path / "missing.fmu"):
        args = parser.parse_args(["inspect", str(target)])
        assert args.func(args) == 2
        assert str(target) in capsys.readouterr().err
    args = parser.parse_args(["build-fmus", "--out", str(tmp_path), "NoSuchFmu"])
    assert args.func(args) == 2
    assert "NoSuchFmu" in capsys.readouterr().err
