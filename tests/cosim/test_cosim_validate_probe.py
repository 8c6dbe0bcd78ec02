"""validate loads what it can without simulating; inspect and SSP export with declared types."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.config.ssp_export import export_ssd, export_ssp
from cosim.config.validate import load_and_validate
from tests.cosim.conftest import write


def _rezip(src: Path, dst: Path, rename: dict[str, str | None]) -> Path:
    """Copy an FMU, renaming (or, with None, dropping) members."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            name = rename.get(item.filename, item.filename)
            if name is not None:
                zout.writestr(name, zin.read(item.filename))
    return dst


def test_validate_reports_missing_binaries_and_refused_values_at_once(tmp_path, cfmus, capsys):
    so = "binaries/linux64/Counter.so"
    no_bin = _rezip(cfmus["Counter"], tmp_path / "NoBin.fmu", {so: "binaries/win64/Counter.dll"})
    wrong = _rezip(cfmus["Counter"], tmp_path / "Wrong.fmu", {so: "binaries/linux64/Other.so"})
    good = write(
        tmp_path / "good.toml",
        f'[simulation]\nstop = 0.2\nstep = 0.1\n[instances.c]\nfmu = "{cfmus["Counter"]}"\n',
    )
    assert main(["validate", str(good)]) == 0
    assert "good.toml: OK" in capsys.readouterr().out
    bad = write(
        tmp_path / "bad.toml",
        "[simulation]\nstop = 0.2\nstep = 0.1\n"
        f'[instances.a]\nfmu = "{no_bin}"\n[instances.b]\nfmu = "{wrong}"\n',
    )
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert (
        "instances.a.fmu: NoBin.fmu has no binary for this platform (linux64) (it has win64)" in err
    )
    assert (
        "instances.b.fmu: Wrong.fmu: binaries/linux64/ has no Counter.so for the model "
        "identifier 'Counter' (it has Other.so)" in err
    )


@pytest.mark.fmu
def test_validate_reports_a_parameter_value_the_fmu_refuses(tmp_path, built_fmus, capsys):
    cfg = write(
        tmp_path / "kr5.toml",
        "[simulation]\nstop = 0.1\nstep = 0.01\n"
        f'[instances.plant]\nfmu = "{built_fmus["RobotPlant"]}"\n'
        'parameters = { robot = "kr5" }\n'
        f'[instances.ok]\nfmu = "{built_fmus["RobotPlant"]}"\n'
        'parameters = { robot = "kr5_arc" }\n',
    )
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "1 error(s)" in err
    # refused by an error status or only by an error message in the FMU's log: both count
    assert "kr5.toml: instances.plant.fmu: " in err and "with the config's values" in err
    assert "instances.ok" not in err.split("warning")[0]  # the valid robot name passes


def test_inspect_shows_units_of_declared_types(cfmus, capsys):
    assert main(["inspect", str(cfmus["Feedthrough"])]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.split()[:1] == ["r_out"])
    assert " m " in f" {row} "


def _system(tmp_path, cfmus):
    cfg = write(
        tmp_path / "ft.toml",
        'connections = ["a.e_out -> b.e", "a.r_out -> b.r", "a.s_out -> b.s"]\n'
        "[simulation]\nstop = 0.2\nstep = 0.1\n"
        f'[instances.a]\nfmu = "{cfmus["Feedthrough"]}"\nparameters = {{ e = 2, s = "x" }}\n'
        f'[instances.b]\nfmu = "{cfmus["Feedthrough"]}"\n',
    )
    return load_and_validate(cfg)


def test_ssp_export_is_schema_valid_with_enumerations_and_units(tmp_path, cfmus):
    import fmpy
    from lxml import etree

    system = _system(tmp_path, cfmus)
    ssd = export_ssd(system, tmp_path / "ft.ssd")
    schema_dir = Path(fmpy.__file__).parent / "ssp" / "schema"
    schema = etree.XMLSchema(etree.parse(str(schema_dir / "SystemStructureDescription.xsd")))
    doc = etree.parse(str(ssd))
    assert schema.validate(doc), schema.error_log
    ns = {
        "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
        "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    }
    e = doc.find(".//ssd:Component[@name='b']/ssd:Connectors/ssd:Connector[@name='e']", ns)
    assert e[0].tag.endswith("}Enumeration") and e[0].get("name") == "Mode"
    items = doc.findall(".//ssd:Enumerations/ssc:Enumeration[@name='Mode']/ssc:Item", ns)
    assert [(i.get("name"), i.get("value")) for i in items] == [("A", "1"), ("B", "2"), ("C", "3")]
    r = doc.find(".//ssd:Component[@name='a']/ssd:Connectors/ssd:Connector[@name='r_out']", ns)
    assert r[0].get("unit") == "m"  # from the declared type
    assert doc.find(".//ssd:Units/ssc:Unit[@name='m']", ns) is not None
    # and it comes back as the same system
    back = load_and_validate(ssd)
    assert back.config.simulation.step == 0.1 and len(back.links) == 3


def test_ssp_archive_round_trip_runs_the_same(tmp_path, cfmus):
    from cosim.engine.master import run

    system = _system(tmp_path, cfmus)
    ref = run(system)
    target = export_ssp(system, tmp_path / "ft.ssp")
    again = run(load_and_validate(target))
    assert ref.ok and again.ok
    assert again.names == ref.names and (again.data == ref.data)[:, ~_nan(ref)].all()
    assert again.text == ref.text


def _nan(r):
    import numpy as np

    return np.isnan(r.data).all(axis=0)
