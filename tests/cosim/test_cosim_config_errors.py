"""Every config error class produces its message, naming the file and the key."""

from __future__ import annotations

import pytest

from cosim.common.problems import ConfigError
from cosim.config.schema import load_config
from cosim.config.validate import load_and_validate, validate
from cosim.fmi.components import ComponentInfo, Port
from tests.cosim.conftest import write

HEAD = """
[simulation]
stop = 1.0
step = 0.1
"""


def instances(fmus, **kinds):
    return "\n".join(f'[instances.{n}]\nfmu = "{fmus[k]}"\n' for n, k in kinds.items())


def errors_of(path) -> list[str]:
    with pytest.raises(ConfigError) as e:
        load_and_validate(path)
    return [str(p) for p in e.value.problems if p.severity == "error"]


def one_error(tmp_path, fmus, body: str, **kinds) -> str:
    path = write(tmp_path / "hri.toml", body + HEAD + instances(fmus, **kinds))
    errs = errors_of(path)
    assert len(errs) == 1, errs
    return errs[0]


def test_unknown_variable_message(tmp_path, fmus):
    msg = one_error(
        tmp_path, fmus, 'connections = ["ramp.y -> lag.u[3]"]\n', ramp="Ramp", lag="Lag"
    )
    assert msg == (
        "hri.toml: connections[0]: 'lag.u[3]': FMU Lag has no variable 'u[3]' (it has u[1]..u[2])"
    )


def test_unknown_instance_with_suggestion(tmp_path, fmus):
    msg = one_error(tmp_path, fmus, 'connections = ["rmp.y -> lag.u[1]"]\n', ramp="Ramp", lag="Lag")
    assert msg == "hri.toml: connections[0]: 'rmp.y': no instance 'rmp' (did you mean 'ramp'?)"


def test_wrong_direction(tmp_path, fmus):
    msg = one_error(tmp_path, fmus, 'connections = ["lag.u[1] -> g.u"]\n', lag="Lag", g="Gain")
    assert "connections[0]: 'lag.u[1]' is an input, expected an output" in msg
    msg = one_error(
        tmp_path, fmus, 'connections = ["lag.y[1] -> ramp.y"]\n', lag="Lag", ramp="Ramp"
    )
    assert "'ramp.y' is an output, expected an input (connections go output -> input)" in msg


def test_input_driven_twice(tmp_path, fmus):
    msg = one_error(
        tmp_path,
        fmus,
        'connections = ["ramp.y -> g.u", "lag.y[1] -> g.u"]\n',
        ramp="Ramp",
        lag="Lag",
        g="Gain",
    )
    assert msg == ("hri.toml: connections[1]: input 'g.u' is driven twice (also by connections[0])")


def test_vector_length_mismatch(tmp_path, fmus):
    msg = one_error(tmp_path, fmus, 'connections = ["ramp.y -> lag.u"]\n', ramp="Ramp", lag="Lag")
    assert "'ramp.y' has 1 element(s) but 'lag.u' has 2" in msg


def test_unconnected_input_is_a_warning(tmp_path, fmus):
    path = write(tmp_path / "w.toml", HEAD + instances(fmus, g="Gain"))
    system = load_and_validate(path)
    assert [str(w) for w in system.warnings] == [
        "warning: w.toml: instances.g: input 'u' is not connected (it keeps its start value 0)"
    ]
    # an input the config sets is held at that value on purpose: no warning
    held = write(
        tmp_path / "h.toml",
        HEAD + instances(fmus, g="Gain") + "[instances.g.parameters]\nu = 0.5\n",
    )
    assert load_and_validate(held).warnings == []


def _info(name, **ports) -> ComponentInfo:
    vs = {}
    for vname, (causality, typ, unit) in ports.items():
        vs[vname] = Port(vname, len(vs), typ, causality, "continuous", unit, 0)
    return ComponentInfo(name, vs, {v: [] for v, (c, _, _) in ports.items() if c == "output"})


def test_type_mismatch_and_unit_mismatch_warning(tmp_path):
    path = write(
        tmp_path / "t.toml",
        HEAD
        + """
connections = []
[instances.a]
fmu = "a.fmu"
[instances.b]
fmu = "b.fmu"
""",
    )
    cfg, p = load_config(path)
    from cosim.config.schema import ConnectionConfig

    cfg.connections = [
        ConnectionConfig("a.x", "b.n", "connections[0]"),
        ConnectionConfig("a.v", "b.w", "connections[1]"),
    ]
    infos = {
        "a": _info("A", x=("output", "Real", "m"), v=("output", "Real", "m/s")),
        "b": _info("B", n=("input", "Integer", None), w=("input", "Real", "km/h")),
    }
    with pytest.raises(ConfigError) as e:
        validate(cfg, p, infos)
    msgs = [str(x) for x in e.value.problems]
    assert "t.toml: connections[0]: type mismatch: 'a.x' is Real, 'b.n' is Integer" in msgs
    assert "warning: t.toml: connections[1]: unit mismatch: 'a.v' is in m/s, 'b.w' in km/h" in msgs


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        (
            "[simulation]\nstop = 1.0\nstepp = 0.1\n",
            ["simulation.stepp: unknown key (did you mean 'step'?)", "simulation.step: missing"],
        ),
        (
            "[simulation]\nstop = 1.0\nstep = -0.1\n",
            ["simulation.step: expected a positive number, got -0.1"],
        ),
        (
            '[simulation]\nstop = "1"\nstep = 0.1\n',
            ["simulation.stop: expected a finite number, got '1'"],
        ),
        (
            '[simulation]\nstop = 1.0\nstep = 0.1\nalgorithm = "gauss_seidel"\n',
            [
                "simulation.algorithm: expected one of ('jacobi', 'gauss-seidel'), got "
                "'gauss_seidel' (did you mean 'gauss-seidel'?)"
            ],
        ),
        (
            "[simulation]\nstart = 2.0\nstop = 1.0\nstep = 0.1\n",
            ["simulation.stop: stop 1.0 s must be after start 2.0 s"],
        ),
        (
            "[simulation]\nstop = 1.0\nstep = 0.1\n[outputs]\ninterval = 0.25\n",
            ["outputs.interval: the interval 0.25 s is not a whole multiple of the step 0.1 s"],
        ),
        (
            "[simulation]\nstop = 1.0\nstep = 0.1\n[outputs]\nfile = 3\n",
            ["outputs.file: expected a file name ending in .csv, got 3"],
        ),
        (
            '[simulation]\nstop = 1.0\nstep = 0.1\n[[plots]]\nfile = "a.png"\ny = [1]\n',
            ["plots[0].y: expected a list of strings, got [1]"],
        ),
        (
            'connections = ["g.y => g.u"]\n[simulation]\nstop = 1.0\nstep = 0.1\n',
            ["connections[0]: expected 'source.output -> target.input', got 'g.y => g.u'"],
        ),
        (
            "[simulation]\nstop = 1.0\nstep = 0.1\n[extra]\n",
            ["extra: unknown key; expected one of"],
        ),
        ("[simulation\nstop = 1.0\n", ["not valid TOML"]),
    ],
)
def test_bad_keys_and_values(tmp_path, fmus, body, expected):
    path = write(tmp_path / "bad.toml", body + instances(fmus, g="Gain"))
    errs = errors_of(path)
    assert len(errs) == len(expected), errs
    for e, x in zip(errs, expected, strict=True):
        assert e.startswith("bad.toml: ") and x in e, (e, x)


def test_instance_and_parameter_errors(tmp_path, fmus):
    path = write(
        tmp_path / "p.toml",
        HEAD
        + f"""
[instances.lag]
fmu = "{fmus["Lag"]}"
decimation = 0
parameters = {{ tau = [1.0], x0 = ["a", 1.0], k = 1.0, "y[1]" = 2.0 }}
[instances.bad]
fmu = "nowhere/Missing.fmu"
[instances.ramp]
fmu = "{fmus["Ramp"]}"
parameters = {{ slope = true }}
""",
    )
    errs = errors_of(path)
    expected = [
        "p.toml: instances.lag.decimation: expected an integer >= 1, got 0",
        "p.toml: instances.bad.fmu: FMU file not found: ",
        "p.toml: instances.lag.parameters.tau: 'tau' has 2 element(s), the value has 1",
        "p.toml: instances.lag.parameters.x0: 'x0[1]': expected a Real value, got 'a'",
        "p.toml: instances.lag.parameters.k: FMU Lag has no variable 'k'",
        "p.toml: instances.lag.parameters.y[1]: 'y[1]' (output, continuous) cannot be set",
        "p.toml: instances.ramp.parameters.slope: 'slope': expected a Real value, got True",
    ]
    assert len(errs) == len(expected), errs
    for x in expected:
        assert any(e.startswith(x) for e in errs), (x, errs)


def test_all_problems_are_reported_at_once(tmp_path, fmus):
    path = write(
        tmp_path / "many.toml",
        """
connections = ["ramp.y -> lag.u[9]", "nope.y -> lag.u[1]", "lag.u[2] -> ramp.y"]
[simulation]
stop = 1.0
step = 0.3
algorithm = "euler"
"""
        + instances(fmus, ramp="Ramp", lag="Lag"),
    )
    errs = errors_of(path)
    assert len(errs) == 5, errs  # a step that does not divide the span is a warning
    keys = [e.split(": ")[1] for e in errs]
    assert keys.count("connections[2]") == 2 and "simulation.step" not in keys


def test_element_ranges_connect_and_bad_ranges_are_named(tmp_path, fmus):
    ok = write(
        tmp_path / "r.toml",
        'connections = ["a.y[2..2] -> b.u[1..1]", "a.y[1] -> '
        'b.u[2]"]\n' + HEAD + instances(fmus, a="Lag", b="Lag"),
    )
    system = load_and_validate(ok)
    pairs = [(lk.src_port.name, lk.dst_port.name) for lk in system.links]
    assert pairs == [("y[2]", "u[1]"), ("y[1]", "u[2]")]
    msg = one_error(tmp_path, fmus, 'connections = ["a.y -> b.u[2..3]"]\n', a="Lag", b="Lag")
    assert msg.endswith("'b.u[2..3]': FMU Lag has no variable 'u[2..3]' (it has u[1]..u[2])")


def test_connections_after_a_table_get_a_toml_hint(tmp_path, fmus):
    path = write(
        tmp_path / "late.toml", HEAD + instances(fmus, g="Gain") + 'connections = ["g.y -> g.u"]\n'
    )
    (err,) = errors_of(path)
    assert err.startswith("late.toml: instances.g.connections: unknown key")
    assert "top-level keys must come before the first [table]" in err


def test_set_errors_name_the_command_line_option(tmp_path, fmus):
    path = write(tmp_path / "s.toml", HEAD + instances(fmus, g="Gain"))
    with pytest.raises(ConfigError) as e:
        load_and_validate(path, sets=["g.k=true", "g.nope=1"])
    msgs = [str(p) for p in e.value.problems if p.severity == "error"]
    assert msgs == [
        "s.toml: --set 'g.k=true': 'k': expected a Real value, got True",
        "s.toml: --set 'g.nope=1': FMU Gain has no variable 'nope'",
    ]


def test_a_toml_string_parameter_is_a_path_relative_to_the_config(tmp_path):
    (tmp_path / "sub").mkdir()
    cfg = write(
        tmp_path / "sub" / "c.toml",
        '[instances.a]\nfmu = "a.fmu"\n[instances.a.parameters]\n'
        'robot = "robots/r.toml"\nname = "kr5_arc"\nabsolute = "/x/r.toml"\n',
    )
    config, _ = load_config(cfg)
    params = config.instances["a"].parameters
    assert params["robot"] == str(tmp_path / "sub" / "robots" / "r.toml")
    assert params["name"] == "kr5_arc" and params["absolute"] == "/x/r.toml"
