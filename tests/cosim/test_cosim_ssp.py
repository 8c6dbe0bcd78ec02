"""SSP: export to .ssd/.ssp, import, run: identical results; foreign SSDs; unsupported parts."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from cosim.common.problems import ConfigError
from cosim.config.ssp_export import export_ssd, export_ssp
from cosim.config.validate import load_and_validate
from cosim.engine.master import run
from tests.cosim.conftest import write


def config(tmp_path, fmus):
    return write(
        tmp_path / "sys.toml",
        f"""
connections = ["ramp.y -> lag.u[1]", "g.y -> lag.u[2]", "lag.y[1] -> g.u"]
[simulation]
stop = 1.0
step = 0.05
algorithm = "gauss-seidel"
[instances.ramp]
fmu = "{fmus["Ramp"]}"
parameters = {{ slope = -0.7, offset = 0.25 }}
[instances.lag]
fmu = "{fmus["Lag"]}"
parameters = {{ tau = [0.2, 0.4], x0 = [1.0, 2.0] }}
[instances.g]
fmu = "{fmus["Gain"]}"
decimation = 4
parameters = {{ k = 3 }}
[outputs]
variables = ["lag.y", "g.y"]
interval = 0.1
""",
    )


@pytest.mark.parametrize("kind", ["ssp", "ssd"])
def test_round_trip_export_import_run_identical(tmp_path, fmus, kind):
    system = load_and_validate(config(tmp_path, fmus))
    ref = run(system)
    assert ref.ok and len(ref.times) == 11
    target = tmp_path / "export" / f"sys.{kind}"
    target.parent.mkdir()
    (export_ssp if kind == "ssp" else export_ssd)(system, target)
    if kind == "ssp":
        assert set(zipfile.ZipFile(target).namelist()) == {
            "SystemStructure.ssd",
            "resources/Ramp.fmu",
            "resources/Lag.fmu",
            "resources/Gain.fmu",
        }
    back = load_and_validate(target)
    assert back.config.simulation.algorithm == "gauss-seidel"
    assert back.instances[2].decimation == 4
    assert len(back.links) == 3
    again = run(back)
    assert again.ok
    assert again.names == ref.names
    assert np.array_equal(again.times, ref.times)
    assert np.array_equal(again.data, ref.data)  # bit for bit


FOREIGN = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="foreign"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="root">
    <ssd:Elements>
      <ssd:Component name="src" type="application/x-fmu-sharedlibrary" source="{ramp}">
        <ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
            <ssv:Parameter name="slope"><ssv:Real value="4"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="gain" source="{gain}"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="src" startConnector="y" endElement="gain" endConnector="u"/>
      {extra}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
</ssd:SystemStructureDescription>
"""


def test_foreign_ssd_without_our_annotation_runs_with_a_given_step(tmp_path, fmus):
    ssd = write(
        tmp_path / "foreign.ssd", FOREIGN.format(ramp=fmus["Ramp"], gain=fmus["Gain"], extra="")
    )
    with pytest.raises(ConfigError) as e:
        load_and_validate(ssd)
    assert "foreign.ssd: Annotation[org.robocosim.settings]: no macro step size" in str(e.value)
    r = run(load_and_validate(ssd, step=0.1))
    assert r.ok
    t = np.arange(6) * 0.1
    assert np.allclose(r.column("src.y"), 4 * t, rtol=1e-14)
    assert np.allclose(r.column("gain.y")[1:], 4 * t[:-1], rtol=1e-14)  # Jacobi delay, k = 1


def test_unsupported_ssp_features_are_named(tmp_path, fmus):
    extra = (
        '<ssd:Connection startConnector="x" endElement="gain" endConnector="u"/>'
        '<ssd:Connection startElement="src" startConnector="y" endElement="gain" '
        'endConnector="u"><ssc:LinearTransformation factor="2"/></ssd:Connection>'
    )
    ssd = write(
        tmp_path / "f.ssd", FOREIGN.format(ramp=fmus["Ramp"], gain=fmus["Gain"], extra=extra)
    )
    with pytest.raises(ConfigError) as e:
        load_and_validate(ssd, step=0.1)
    msg = str(e.value)
    assert "f.ssd: Connections/Connection[1]: connections to system-level connectors" in msg
    assert "f.ssd: Connections/Connection[2]: connection transformations are not supported" in msg
    bad = write(tmp_path / "bad.ssd", "<not-ssd/>")
    with pytest.raises(ConfigError, match="bad.ssd: expected an ssd:SystemStructureDescription"):
        load_and_validate(bad)


def test_external_parameter_file_is_read(tmp_path, fmus):
    ssv = write(
        tmp_path / "params.ssv",
        """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="p"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters><ssv:Parameter name="ope"><ssv:Real value="-2.5"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>""",
    )
    text = FOREIGN.format(ramp=fmus["Ramp"], gain=fmus["Gain"], extra="").replace(
        "<ssd:ParameterBinding>", f'<ssd:ParameterBinding source="{ssv.name}" prefix="sl">', 1
    )
    text = text.replace('<ssv:Parameter name="slope"><ssv:Real value="4"/></ssv:Parameter>', "")
    ssd = write(tmp_path / "ext.ssd", text)
    r = run(load_and_validate(ssd, step=0.1))
    assert r.ok
    assert np.allclose(r.column("src.y"), -2.5 * np.arange(6) * 0.1, rtol=1e-14)


def test_input_derivatives_travel_through_an_export(tmp_path, fmus):
    text = config(tmp_path, fmus).read_text()
    text = text.replace('algorithm = "gauss-seidel"', 'input_derivatives = "auto"')
    system = load_and_validate(write(tmp_path / "d.toml", text))
    assert system.config.simulation.input_derivatives == "auto"
    back = load_and_validate(export_ssd(system, tmp_path / "d.ssd"))
    assert back.config.simulation.input_derivatives == "auto"
