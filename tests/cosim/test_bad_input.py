"""Input at the edges of the checks: integers beyond int32, SSP values of the wrong kind,
duplicate SSP components, FMI 1.0 FMUs, output files outside ``--out``, unwritable ``--out``.

Each case must exit 2 with the file and key (or SSD element) named, before anything runs.
"""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
import tomli_w

from cosim.cli import main
from cosim.config.ssp import NS
from cosim.config.validate import INT32
from tests.cosim.conftest import write

ROOT = Path(__file__).resolve().parents[2]
PLANT = ROOT / "build" / "fmus" / "RobotPlantNative.fmu"
needs_plant = pytest.mark.skipif(not PLANT.is_file(), reason="needs make fmus")


def _ramp_config(tmp_path: Path, fmus, **extra) -> Path:
    doc = {
        "simulation": {"stop": 0.2, "step": 0.1},
        "instances": {"ramp": {"fmu": str(fmus["Ramp"])}},
        **extra,
    }
    return write(tmp_path / "sys.toml", tomli_w.dumps(doc))


def _plant_config(tmp_path: Path, fmu: Path, substeps) -> Path:
    return write(
        tmp_path / "p.toml",
        f"""
[simulation]
stop = 0.02
step = 0.01
[instances.plant]
fmu = "{fmu}"
[instances.plant.parameters]
robot = "kr5_arc"
substeps = {substeps}
""",
    )


# ---- integers ------------------------------------------------------------------------------
@needs_plant
@pytest.mark.parametrize("value", [99999999999999, 4294967297, 2**31, -(2**31) - 1])
def test_integers_beyond_int32_are_refused_at_validate(tmp_path, capsys, value):
    cfg = _plant_config(tmp_path, PLANT, value)
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "p.toml: instances.plant.parameters.substeps: 'substeps'" in err
    assert f"{value} does not fit an FMI 2.0 Integer (32-bit: -2147483648 .. 2147483647)" in err


@needs_plant
def test_int32_bounds_themselves_pass_the_range_check(tmp_path, capsys):
    lo, hi = INT32
    assert (lo, hi) == (-2147483648, 2147483647)  # C int, FMI 2.0 fmi2Integer
    for v in (hi, lo):
        main(["validate", str(_plant_config(tmp_path, PLANT, v))])
        assert "does not fit" not in capsys.readouterr().err


@needs_plant
def test_declared_min_and_max_are_checked(tmp_path, capsys):
    fmu = tmp_path / "Bounded.fmu"
    with zipfile.ZipFile(PLANT) as zin, zipfile.ZipFile(fmu, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                text = re.sub(
                    r'(name="substeps".*?<Integer start="4")',
                    r'\1 min="1" max="64"',
                    text,
                    count=1,
                    flags=re.S,
                )
                assert 'min="1" max="64"' in text
                data = text.encode()
            zout.writestr(item, data)
    for value, words in (
        (0, "0 is below the declared min 1"),
        (65, "65 is above the declared max 64"),
    ):
        assert main(["validate", str(_plant_config(tmp_path, fmu, value))]) == 2
        assert words in capsys.readouterr().err
    assert main(["validate", str(_plant_config(tmp_path, fmu, 64))]) == 0


# ---- SSP -----------------------------------------------------------------------------------
def _ssd(tmp_path: Path, fmus, capsys) -> Path:
    cfg = _ramp_config(tmp_path, fmus)
    ssd = tmp_path / "sys.ssd"
    assert main(["export", str(cfg), str(ssd)]) == 0
    assert main(["validate", str(ssd)]) == 0  # the unmodified export is good
    capsys.readouterr()
    return ssd


def _edit(ssd: Path, fn) -> Path:
    tree = ET.parse(ssd)
    fn(tree.getroot())
    tree.write(ssd, encoding="utf-8", xml_declaration=True)
    return ssd


def _set_annotation(root, **sim):
    import json

    ann = next(
        a
        for a in root.iter(f"{{{NS['ssc']}}}Annotation")
        if a.get("type") == "org.robocosim.settings"
    )
    ann = ann[0] if len(ann) else ann  # the JSON is the text of its one element
    data = json.loads(ann.text)
    data["simulation"].update(sim)
    ann.text = json.dumps(data)


def _experiment(root):
    return root.find("ssd:DefaultExperiment", NS)


@pytest.mark.parametrize(
    "edit, key, words",
    [
        (
            lambda r: _experiment(r).set("stopTime", "-1"),
            "DefaultExperiment stopTime",
            "stop -1.0 s must be after start 0.0 s",
        ),
        (
            lambda r: _experiment(r).set("stopTime", "nan"),
            "DefaultExperiment stopTime",
            "expected a finite number, got nan",
        ),
        (
            lambda r: _experiment(r).set("startTime", "soon"),
            "DefaultExperiment startTime",
            "expected a finite number, got 'soon'",
        ),
        (
            lambda r: _set_annotation(r, loop_max_iterations="many"),
            "Annotation[org.robocosim.settings] simulation.loop_max_iterations",
            "expected an integer >= 1, got 'many'",
        ),
        (
            lambda r: _set_annotation(r, loop_tolerance=-5),
            "Annotation[org.robocosim.settings] simulation.loop_tolerance",
            "expected a positive number, got -5",
        ),
        (
            lambda r: _set_annotation(r, step=0),
            "Annotation[org.robocosim.settings] simulation.step",
            "expected a positive number, got 0",
        ),
        (
            lambda r: _set_annotation(r, algorithm="newton"),
            "Annotation[org.robocosim.settings] simulation.algorithm",
            "expected one of ('jacobi', 'gauss-seidel')",
        ),
    ],
)
def test_ssd_values_are_checked_like_toml_values(tmp_path, fmus, capsys, edit, key, words):
    ssd = _edit(_ssd(tmp_path, fmus, capsys), edit)
    assert main(["validate", str(ssd)]) == 2
    err = capsys.readouterr().err
    assert f"sys.ssd: {key}: {words}" in err, err
    assert "Traceback" not in err
    assert main(["run", str(ssd), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()


def test_a_command_line_stop_time_replaces_a_bad_ssd_stop_time(tmp_path, fmus, capsys):
    ssd = _edit(_ssd(tmp_path, fmus, capsys), lambda r: _experiment(r).set("stopTime", "nan"))
    assert main(["run", str(ssd), "--stop-time", "0.3", "--out", str(tmp_path / "o")]) == 0
    assert "3 steps to t = 0.3 s" in capsys.readouterr().out


def test_ssd_real_parameter_must_be_finite(tmp_path, fmus, capsys):
    cfg = _ramp_config(tmp_path, fmus)
    text = cfg.read_text() + "\n[instances.ramp.parameters]\nslope = 2.0\n"
    cfg.write_text(text)
    ssd = tmp_path / "sys.ssd"
    assert main(["export", str(cfg), str(ssd)]) == 0
    ssd.write_text(ssd.read_text().replace('value="2.0"', 'value="inf"'))
    assert main(["validate", str(ssd)]) == 2
    assert "'slope': ssv:Real value 'inf' is not a finite number" in capsys.readouterr().err


def test_duplicate_ssp_component_names_are_refused(tmp_path, fmus, capsys):
    def dup(root):
        elements = root.find("ssd:System/ssd:Elements", NS)
        comp = elements.find("ssd:Component", NS)
        elements.append(ET.fromstring(ET.tostring(comp)))

    ssd = _edit(_ssd(tmp_path, fmus, capsys), dup)
    assert main(["validate", str(ssd)]) == 2
    err = capsys.readouterr().err
    assert "Elements/Component[1] 'ramp': duplicate component name 'ramp'" in err
    assert "(also Elements/Component[0] 'ramp')" in err


def test_fmi_1_fmu_is_refused_with_a_plain_message(tmp_path, capsys):
    fmu = tmp_path / "Old.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr(
            "modelDescription.xml",
            '<?xml version="1.0"?><fmiModelDescription fmiVersion="1.0" modelName="Old" '
            'modelIdentifier="Old" guid="{0}" numberOfContinuousStates="0" '
            'numberOfEventIndicators="0"><ModelVariables/></fmiModelDescription>',
        )
    cfg = write(
        tmp_path / "old.toml",
        f'[simulation]\nstop = 1.0\nstep = 0.1\n[instances.old]\nfmu = "{fmu}"\n',
    )
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert (
        "old.toml: instances.old.fmu: Old.fmu: FMI 1.0 is not supported; robocosim runs "
        "FMI 2.0 and 3.0 co-simulation FMUs"
    ) in err


def test_a_zip_without_model_description_is_named(tmp_path, capsys):
    fmu = tmp_path / "Empty.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("readme.txt", "nothing")
    cfg = write(
        tmp_path / "e.toml", f'[simulation]\nstop = 1.0\nstep = 0.1\n[instances.e]\nfmu = "{fmu}"\n'
    )
    assert main(["validate", str(cfg)]) == 2
    assert "Empty.fmu has no modelDescription.xml" in capsys.readouterr().err


# ---- output files ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "extra, key, words",
    [
        ({"outputs": {"file": "../../x.csv"}}, "outputs.file", "'../../x.csv' contains '..'"),
        ({"outputs": {"file": "/tmp/x.csv"}}, "outputs.file", "'/tmp/x.csv' is an absolute path"),
        (
            {"plots": [{"file": "../../x.png", "y": ["ramp.y"]}]},
            "plots[0].file",
            "'../../x.png' contains '..'",
        ),
        (
            {"plots": [{"file": "/tmp/x.png", "y": ["ramp.y"]}]},
            "plots[0].file",
            "'/tmp/x.png' is an absolute path",
        ),
    ],
)
def test_output_files_outside_the_output_folder_are_refused(
    tmp_path, fmus, capsys, extra, key, words
):
    base = tmp_path / "a" / "b"
    base.mkdir(parents=True)
    cfg = _ramp_config(base, fmus, **extra)
    assert main(["validate", str(cfg)]) == 2
    assert f"sys.toml: {key}: {words}" in capsys.readouterr().err
    out = base / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    assert not list(tmp_path.rglob("x.csv")) and not list(tmp_path.rglob("x.png"))


def test_a_subfolder_inside_the_output_folder_is_fine(tmp_path, fmus):
    cfg = _ramp_config(
        tmp_path,
        fmus,
        outputs={"file": "data/r.csv"},
        plots=[{"file": "fig/y.png", "y": ["ramp.y"]}],
    )
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "data" / "r.csv").is_file()
    assert (tmp_path / "out" / "fig" / "y.png").is_file()


# ---- unwritable --out ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "where", ["file", "/proc/robocosim-out", "/proc/self", "/sys/robocosim-out"]
)
def test_unwritable_out_is_found_before_any_fmu_is_read(tmp_path, capsys, where):
    # the FMU does not exist: had the config been validated first, that would be the message
    cfg = write(
        tmp_path / "c.toml", '[simulation]\nstop = 1.0\nstep = 0.1\n[instances.x]\nfmu = "no.fmu"\n'
    )
    if where == "file":
        out = tmp_path / "taken"
        out.write_text("not a folder")
    else:
        out = Path(where)
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"output folder {out}" in err, err
    assert "no.fmu" not in err and "Traceback" not in err
    if where == "file":
        assert out.read_text() == "not a folder"


def test_a_created_out_folder_is_removed_again_when_the_config_is_bad(tmp_path, capsys):
    cfg = write(
        tmp_path / "c.toml", '[simulation]\nstop = 1.0\nstep = 0.1\n[instances.x]\nfmu = "no.fmu"\n'
    )
    out = tmp_path / "new" / "deeper"
    assert main(["run", str(cfg), "--out", str(out)]) == 2
    assert "FMU file not found" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_the_previous_results_stay_when_the_config_is_bad(tmp_path, fmus, capsys):
    cfg = _ramp_config(tmp_path, fmus)
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = write(tmp_path / "bad.toml", cfg.read_text().replace("stop = 0.2", "stop = -1.0"))
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    shutil.rmtree(out)
