"""The robocosim command line: exit codes, outputs written, no tracebacks for user errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.cli import main
from cosim.results.files import read_csv
from tests.cosim.conftest import write

ROOT = Path(__file__).resolve().parents[2]


def good(fmus) -> dict:
    return {
        "connections": ["ramp.y -> lag.u[1]", "lag.y[1] -> g.u"],
        "simulation": {"stop": 1.0, "step": 0.1, "algorithm": "gauss-seidel"},
        "instances": {
            "ramp": {"fmu": str(fmus["Ramp"]), "parameters": {"slope": 2.0}},
            "lag": {"fmu": str(fmus["Lag"]), "parameters": {"tau": [0.5, 1.0]}},
            "g": {"fmu": str(fmus["Gain"]), "decimation": 2},
        },
        "outputs": {"variables": ["ramp.y", "lag.y", "g.y"], "interval": 0.2},
        "plots": [{"file": "lag.png", "y": ["lag.y"], "title": "lag", "ylabel": "-"}],
    }


def test_run_writes_csv_npz_summary_and_plot(tmp_path, fmus, capsys):
    cfg = write(tmp_path / "sys.toml", tomli_w.dumps(good(fmus)))
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    names, units, t, data = read_csv(out / "results.csv")
    assert names == ["ramp.y", "lag.y[1]", "lag.y[2]", "g.y"] and units == ["", "", "", ""]
    assert (out / "results.csv").read_text().splitlines()[0].startswith("time [s],ramp.y,")
    assert np.allclose(t, np.arange(6) * 0.2, atol=1e-15) and t[-1] == 1.0
    assert np.allclose(data[:, 0], 2 * t, rtol=1e-14)
    z = np.load(out / "results.npz")
    assert np.array_equal(z["data"], data) and list(z["names"]) == names
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["macro_steps"] == 10 and s["fmu_steps"]["g"] == 5
    assert s["real_time_factor"] > 0 and s["wall_time_s"] > 0
    assert (out / "lag.png").stat().st_size > 1000
    assert "sys.toml: 10 steps to t = 1 s" in capsys.readouterr().out


def test_run_overrides(tmp_path, fmus):
    cfg = write(tmp_path / "sys.toml", tomli_w.dumps(good(fmus)))
    out = tmp_path / "o"
    rc = main(
        [
            "run",
            str(cfg),
            "--out",
            str(out),
            "--stop-time",
            "2.0",
            "--step",
            "0.05",
            "--set",
            "ramp.slope=-1.5",
            "--set",
            "ramp.offset=1",
        ]
    )
    assert rc == 0
    _, _, t, data = read_csv(out / "results.csv")
    assert t[-1] == 2.0 and len(t) == 11
    assert np.allclose(data[:, 0], -1.5 * t + 1.0, rtol=1e-14)


def test_validate_ok_and_bad_inputs_exit_2(tmp_path, fmus, capsys):
    cfg = write(tmp_path / "sys.toml", tomli_w.dumps(good(fmus)))
    assert main(["validate", str(cfg)]) == 0
    assert "sys.toml: OK: 3 instance(s), 2 scalar connection(s)" in capsys.readouterr().out
    assert main(["validate", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: cannot read the file" in capsys.readouterr().err
    assert main(["run", str(cfg), "--set", "nobody.x=1"]) == 2
    assert "--set 'nobody.x=1': no instance 'nobody'" in capsys.readouterr().err
    assert main(["run", str(cfg), "--step", "-0.3"]) == 2
    assert main(["frobnicate"]) == 2
    assert main(["run"]) == 2


def test_failed_run_exits_1_and_writes_results_up_to_the_failure(tmp_path, fmus, capsys):
    d = good(fmus)
    d["instances"]["ramp"] = {"fmu": str(fmus["Failer"]), "parameters": {"t_fail": 0.55}}
    d["outputs"] = {"variables": ["ramp.y"]}
    d["connections"] = ["ramp.y -> lag.u[1]", "lag.y[1] -> g.u"]
    cfg = write(tmp_path / "f.toml", tomli_w.dumps(d))
    out = tmp_path / "o"
    assert main(["run", str(cfg), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "instance 'ramp' (Failer.fmu): fmi2DoStep at t = 0.5 s" in err
    _, _, t, data = read_csv(out / "results.csv")
    assert np.allclose(t, np.arange(6) * 0.1) and np.allclose(data[:, 0], t)
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


def test_console_script_prints_no_traceback(tmp_path):
    bad = write(tmp_path / "bad.toml", "[simulation]\nstop = 'x'\n")
    r = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "validate", str(bad)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "bad.toml: simulation.stop" in r.stderr


# ---- hypothesis: malformed configs never produce a traceback -------------------------------

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda c: st.one_of(
        st.lists(c, max_size=3), st.dictionaries(st.text(max_size=6), c, max_size=3)
    ),
    max_leaves=6,
)
PATHS = [
    ("simulation", "stop"),
    ("simulation", "step"),
    ("simulation", "start"),
    ("simulation", "algorithm"),
    ("simulation", "order"),
    ("instances", "ramp", "fmu"),
    ("instances", "lag", "parameters", "tau"),
    ("instances", "g", "decimation"),
    ("instances", "g", "feedthrough"),
    ("connections",),
    ("outputs", "variables"),
    ("outputs", "interval"),
    ("plots",),
    ("instances", "lag"),
    ("simulation",),
    ("instances", "ramp", "parameters", "slope"),
    ("outputs",),
    ("extra",),
]


def _mutate(d: dict, path: tuple, value) -> dict:
    node = d
    for p in path[:-1]:
        if not isinstance(node.get(p), dict):
            node[p] = {}
        node = node[p]
    if value is None:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value
    return d


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(muts=st.lists(st.tuples(st.sampled_from(PATHS), values), min_size=1, max_size=4))
def test_malformed_configs_never_raise(tmp_path, fmus, muts, capsys):
    d = good(fmus)
    for path, value in muts:
        d = _mutate(d, path, value)
    try:
        text = tomli_w.dumps(d)
    except (TypeError, ValueError):
        return  # not representable in TOML (e.g. None in a list)
    cfg = write(tmp_path / "h.toml", text)
    rc = main(["validate", str(cfg)])
    err = capsys.readouterr().err
    assert rc in (0, 2)
    if rc == 2:
        assert "h.toml" in err


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=st.text(max_size=200))
def test_arbitrary_text_never_raises(tmp_path, text, capsys):
    cfg = tmp_path / "x.toml"
    cfg.write_text(text, encoding="utf-8")
    assert main(["validate", str(cfg)]) == 2
    assert "x.toml" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["fmus.cli", "calibration.cli", "cosim.sweep.cli"])
def test_plugin_modules_are_optional(name):
    from cosim.cli import PLUGINS, build_parser

    assert name in PLUGINS
    build_parser()  # missing plug-ins are skipped silently


def test_export_then_run_the_ssp_gives_the_same_csv(tmp_path, fmus):
    cfg = write(tmp_path / "sys.toml", tomli_w.dumps(good(fmus)))
    assert main(["run", str(cfg), "--out", str(tmp_path / "a")]) == 0
    assert main(["export", str(cfg), str(tmp_path / "sys.ssp")]) == 0
    assert main(["run", str(tmp_path / "sys.ssp"), "--out", str(tmp_path / "b")]) == 0
    a = read_csv(tmp_path / "a" / "results.csv")
    b = read_csv(tmp_path / "b" / "results.csv")
    assert a[0] == b[0] and np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])
    assert main(["export", str(cfg), str(tmp_path / "sys.zip")]) == 2


@settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    sets=st.lists(st.text(max_size=20), max_size=3),
    stop=st.one_of(st.none(), st.floats(allow_nan=True)),
    step=st.one_of(st.none(), st.floats(allow_nan=True)),
)
def test_malformed_overrides_give_config_errors_only(tmp_path, fmus, sets, stop, step):
    from cosim.common.problems import ConfigError
    from cosim.config.validate import load_and_validate

    cfg = write(tmp_path / "o.toml", tomli_w.dumps(good(fmus)))
    try:
        load_and_validate(cfg, sets=sets, stop_time=stop, step=step)
    except ConfigError as e:
        assert all(p.file == "o.toml" for p in e.problems)


def test_output_into_a_pipe_whose_reader_left_ends_quietly(tmp_path):
    # `robocosim inspect FMU | head -3`: the reader is gone before the command writes
    fmu = Path(__file__).resolve().parents[2] / "build" / "fmus" / "RobotPlant.fmu"
    if not fmu.is_file():
        pytest.skip("needs make fmus")
    code = "import sys; from cosim.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "inspect", str(fmu)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
    )
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141
    assert err == ""
