"""The master with small C FMUs of every kind (tests/cosim/c_fmus.py), against closed forms
and against fmpy.simulate_fmu: every FMI type, multi-rate holds, normal termination, loops,
resources on odd paths, input files, shortened last steps, DefaultExperiment defaults."""

from __future__ import annotations

import json
import math

import fmpy
import numpy as np
import pytest

from cosim.cli import main
from cosim.common.problems import ConfigError
from cosim.config.validate import load_and_validate
from cosim.engine.master import run
from cosim.results.files import read_csv_text
from tests.cosim.conftest import write

ALGORITHMS = ["jacobi", "gauss-seidel"]


def toml(tmp_path, body: str, name: str = "sys.toml"):
    return write(tmp_path / name, body)


# ---- normal termination, Integer/Boolean outputs, DefaultExperiment --------------------------
@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("decimation", [1, 2])
def test_counter_terminates_normally_and_integer_outputs_are_recorded(
    tmp_path, cfmus, algorithm, decimation, capsys
):
    # no [simulation] stop/step: the FMU's DefaultExperiment (stop 1 s, step 0.1 s)
    cfg = toml(
        tmp_path,
        f'[simulation]\nalgorithm = "{algorithm}"\n[instances.c]\nfmu = "{cfmus["Counter"]}"\n'
        f"decimation = {decimation}\n",
    )
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    text = capsys.readouterr()
    assert "DefaultExperiment (stopTime) of instance 'c'" in text.err
    # the step from t_end = 0.5 is refused (decimation 2: the slow step from 0.6)
    t_end = 0.5 if decimation == 1 else 0.6
    assert f"ended at t = {t_end:g} s by instance 'c'" in text.out
    names, _, t, data, _ = read_csv_text(out / "results.csv")
    assert names == ["c.n", "c.odd"]
    k = np.arange(round(t_end / 0.1) + 1)
    np.testing.assert_allclose(t, k * 0.1, rtol=0, atol=1e-12)
    n = k // decimation  # held over each slow step
    assert np.array_equal(data[:, 0], n) and np.array_equal(data[:, 1], n % 2)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["terminated_by"]["instance"] == "c"
    assert summary["terminated_by"]["time"] == pytest.approx(t_end)
    if decimation == 1:  # the same as fmpy (which also ends at the last successful time)
        ref = fmpy.simulate_fmu(str(cfmus["Counter"]), output_interval=0.1)
        assert ref["time"][-1] == pytest.approx(t[-1])
        assert np.array_equal(ref["n"][-1], data[-1, 0])


def test_discard_without_termination_request_fails(tmp_path, cfmus):
    from cosim.engine.mock import MockComponent, mock_system

    m = MockComponent("M", outputs={"y": 0.0}, step=lambda t, h, v: 2)
    r = run(mock_system({"m": m}, [], stop=1.0, step=0.1), {"m": m})
    assert not r.ok and "fmi2Discard" in str(r.error) and r.terminated is None
    m2 = MockComponent("M", outputs={"y": 0.0}, terminate_at=0.3)
    r2 = run(mock_system({"m": m2}, [], stop=1.0, step=0.1), {"m": m2})
    assert r2.ok and r2.terminated["time"] == pytest.approx(0.3)


# ---- every type through a feedthrough chain, with and without decimation ---------------------
def signal(k: int) -> tuple:
    """The input file's values at t_k = 0.1 k: (r, i, b, s, e)."""
    return (0.5 * k, k - 3, k % 2, f"s{k} é", 1 + k % 3)


def write_signal_csv(path, n: int):
    rows = ["time [s],ft1.r [m],ft1.i,ft1.b,ft1.s,ft1.e"]
    for k in range(n + 1):
        r, i, b, s, e = signal(k)
        rows.append(f"{0.1 * k!r},{r!r},{i},{'true' if b else 'false'},{s},{e}")
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")


def expected_published(algorithm: str, d1: int, d2: int, n: int) -> tuple[list[int], list[int]]:
    """Which file sample k' each of ft1 and ft2 shows at t_k (the spec of the multi-rate holds:
    an instance reads its inputs when it steps and publishes at the end of its step)."""
    if algorithm == "jacobi":  # inputs read at the step's start from the values at that time
        p1 = [d1 * (k // d1) for k in range(n + 1)]
        p2 = [p1[d2 * (k // d2)] for k in range(n + 1)]
        return p1, p2
    # Gauss-Seidel: a decimated ft1 publishes at the end of its step what it read at its
    # start; a non-decimated one is re-read at each communication point (consistent values)
    if d1 == 1:
        p1 = list(range(n + 1))
    else:
        p1 = [0 if k < d1 else d1 * (k // d1 - 1) for k in range(n + 1)]
    # ft2 steps after ft1 in the same macro step: it sees what ft1 computed from the inputs it
    # read at its step's start (at the end of ft1's step), else what ft1 published before
    seen = [j + 1 - d1 if (j + 1) % d1 == 0 else p1[j] for j in range(n)]
    if d2 == 1:  # non-decimated feedthrough: re-read at each communication point
        p2 = list(p1)
    else:
        p2 = [p1[0] if k < d2 else seen[d2 * (k // d2 - 1)] for k in range(n + 1)]
    return p1, p2


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize(("d1", "d2"), [(1, 1), (3, 1), (3, 2)])
def test_every_type_through_a_feedthrough_chain(tmp_path, cfmus, algorithm, d1, d2):
    n = 12
    write_signal_csv(tmp_path / "u.csv", n)
    ports = ["r", "i", "b", "s", "e"]
    conns = ", ".join(f'"ft1.{p}_out -> ft2.{p}"' for p in ports)
    cfg = toml(
        tmp_path,
        f"connections = [{conns}]\n"
        f'[simulation]\nstop = 1.2\nstep = 0.1\nalgorithm = "{algorithm}"\n'
        f'[instances.ft1]\nfmu = "{cfmus["Feedthrough"]}"\ndecimation = {d1}\n'
        f'[instances.ft2]\nfmu = "{cfmus["Feedthrough"]}"\ndecimation = {d2}\n'
        '[[inputs]]\nfile = "u.csv"\n',
    )
    system = load_and_validate(cfg)
    r = run(system)
    assert r.ok, r.error
    p1, p2 = expected_published(algorithm, d1, d2, n)
    for inst, pub in (("ft1", p1), ("ft2", p2)):
        for j, port in enumerate(ports):
            col = r.names.index(f"{inst}.{port}_out")
            want = [signal(k)[j] for k in pub]
            got = r.text[col] if port == "s" else r.data[:, col].tolist()
            assert got == want, (inst, port, got, want)
    assert r.types[r.names.index("ft1.e_out")] == "Enumeration"
    assert r.units[r.names.index("ft1.r_out")] == "m"  # from the declared type Length


def test_string_and_boolean_results_round_trip_through_the_csv(tmp_path, cfmus):
    write_signal_csv(tmp_path / "u.csv", 3)
    cfg = toml(
        tmp_path,
        f'[simulation]\nstop = 0.3\nstep = 0.1\n[instances.ft1]\nfmu = "{cfmus["Feedthrough"]}"\n'
        '[[inputs]]\nfile = "u.csv"\n[outputs]\nvariables = ["ft1.s_out", "ft1.b_out"]\n',
    )
    out = tmp_path / "o"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    lines = (out / "results.csv").read_text(encoding="utf-8").splitlines()
    assert lines[0] == "time [s],ft1.s_out,ft1.b_out"
    assert lines[2] == "0.1,s1 é,1"  # shortest round-trip numbers, not 0.10000000000000001
    npz = np.load(out / "results.npz")
    assert list(npz["types"]) == ["String", "Boolean"]
    assert list(npz["text"][:, 0]) == [signal(k)[3] for k in range(4)]


# ---- type checks and conversions -------------------------------------------------------------
def test_real_to_integer_needs_convert_and_then_rounds(tmp_path, cfmus):
    base = (
        f'[simulation]\nstop = 1.0\nstep = 0.1\n[instances.lag]\nfmu = "{cfmus["FirstOrder"]}"\n'
        "[instances.lag.parameters]\nu = 4.0\nx0 = -1.0\ntau = 0.5\n"
        f'[instances.ft]\nfmu = "{cfmus["Feedthrough"]}"\n'
    )
    bad = toml(tmp_path, base + '[[connection]]\nfrom = "lag.x"\nto = "ft.i"\n', "bad.toml")
    with pytest.raises(ConfigError) as e:
        load_and_validate(bad)
    assert "type mismatch: 'lag.x' is Real, 'ft.i' is Integer" in str(e.value)
    ok = toml(
        tmp_path,
        base + '[[connection]]\nfrom = "lag.x"\nto = "ft.i"\nconvert = true\n'
        '[[connection]]\nfrom = "lag.x"\nto = "ft.b"\nconvert = true\n',
        "ok.toml",
    )
    r = run(load_and_validate(ok))
    assert r.ok, r.error
    x = r.column("lag.x")
    want_i = [math.copysign(math.floor(abs(v) + 0.5), v) for v in x]
    assert r.column("ft.i_out").tolist() == want_i
    assert r.column("ft.b_out").tolist() == [float(v != 0) for v in x]
    s = toml(tmp_path, base + '[[connection]]\nfrom = "lag.x"\nto = "ft.s"\nconvert = true\n')
    with pytest.raises(ConfigError, match="String values cannot be converted"):
        load_and_validate(s)


# ---- first-order system: closed form under each step size, holds, shortened last step --------
@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize(("step", "decimation"), [(0.1, 1), (0.05, 1), (0.1, 3)])
def test_first_order_matches_the_euler_closed_form(tmp_path, cfmus, algorithm, step, decimation):
    u, x0, tau = 2.0, 1.0, 0.5
    cfg = toml(
        tmp_path,
        f'[simulation]\nstop = 1.2\nstep = {step}\nalgorithm = "{algorithm}"\n'
        f'[instances.lag]\nfmu = "{cfmus["FirstOrder"]}"\ndecimation = {decimation}\n'
        f"[instances.lag.parameters]\nu = {u}\nx0 = {x0}\ntau = {tau}\n",
    )
    r = run(load_and_validate(cfg))
    assert r.ok, r.error
    k = np.arange(len(r.times))
    big = decimation * step
    # recorded only (not connected): held over each slow step, never from its end
    want = u + (x0 - u) * (1 - big / tau) ** (k // decimation)
    np.testing.assert_allclose(r.column("lag.x"), want, rtol=1e-13)
    if decimation == 1:
        ref = fmpy.simulate_fmu(
            str(cfmus["FirstOrder"]),
            stop_time=1.2,
            output_interval=step,
            start_values={"u": u, "x0": x0, "tau": tau},
        )
        np.testing.assert_allclose(r.column("lag.x"), ref["x"], rtol=1e-13)


def test_a_step_that_does_not_divide_the_span_shortens_the_last_step(tmp_path, cfmus):
    u, x0, tau, h, stop = 2.0, 1.0, 0.5, 0.1, 1.05
    cfg = toml(
        tmp_path,
        f'[simulation]\nstop = {stop}\nstep = {h}\n[instances.lag]\nfmu = "{cfmus["FirstOrder"]}"'
        f"\n[instances.lag.parameters]\nu = {u}\nx0 = {x0}\ntau = {tau}\n",
    )
    system = load_and_validate(cfg)
    assert any("the last of 11 macro steps is shortened" in str(w) for w in system.warnings)
    r = run(system)
    assert r.ok and r.times[-1] == stop and len(r.times) == 12
    x10 = u + (x0 - u) * (1 - h / tau) ** 10
    x11 = x10 + 0.05 * (u - x10) / tau
    assert r.column("lag.x")[-1] == pytest.approx(x11, rel=1e-13)
    ref = fmpy.simulate_fmu(
        str(cfmus["FirstOrder"]), stop_time=stop, output_interval=h,
        start_values={"u": u, "x0": x0, "tau": tau},
    )  # fmt: skip
    assert ref["time"][-1] == pytest.approx(stop) and ref["x"][-1] == pytest.approx(x11)


# ---- a two-FMU algebraic loop ----------------------------------------------------------------
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_two_fmu_algebraic_loop_solves_the_linear_system(tmp_path, cfmus, algorithm):
    a1, b1, a2, b2 = 0.5, 1.0, -0.25, 2.0
    cfg = toml(
        tmp_path,
        'connections = ["p.y -> q.u", "q.y -> p.u"]\n'
        f'[simulation]\nstop = 1.0\nstep = 0.1\nalgorithm = "{algorithm}"\n'
        f'[instances.p]\nfmu = "{cfmus["Affine"]}"\nparameters = {{ a = {a1}, b = {b1} }}\n'
        f'[instances.q]\nfmu = "{cfmus["Affine"]}"\nparameters = {{ a = {a2}, b = {b2} }}\n',
    )
    r = run(load_and_validate(cfg))
    assert r.ok, r.error
    t = r.times
    y1 = (a1 * b2 + b1) * (1 + t) / (1 - a1 * a2)
    y2 = a2 * y1 + b2 * (1 + t)
    np.testing.assert_allclose(r.column("p.y"), y1, rtol=1e-9)
    np.testing.assert_allclose(r.column("q.y"), y2, rtol=1e-9)
    assert r.summary["loop_iterations"] > 0
    assert r.summary["fmu_steps"]["p"] > 10  # loop iterations are FMU steps


def test_fmu_step_counts_include_loop_iterations_exactly(tmp_path):
    from cosim.engine.mock import MockComponent, mock_system

    def half(name):  # y = 0.5 u + 1 at once: a loop of two converges geometrically
        m = MockComponent(name, inputs={"u": 0.0}, outputs={"y": 0.0},
                          compute=lambda v: v.update(y=0.5 * v["u"] + 1.0))  # fmt: skip
        m.record_times = True
        return m

    comps = {"a": half("A"), "b": half("B")}
    system = mock_system(comps, ["a.y -> b.u", "b.y -> a.u"], stop=0.5, step=0.1)
    r = run(system, comps)
    assert r.ok and r.summary["loop_iterations"] > 0
    for name, m in comps.items():
        assert r.summary["fmu_steps"][name] == len(m.step_times)


# ---- resources on a path with spaces and non-ASCII characters ---------------------------------
def test_resource_file_on_an_odd_path(tmp_path, cfmus):
    fmu = cfmus["Resource"]
    assert " " in str(fmu) and "é" in fmu.name
    cfg = toml(tmp_path, f'[simulation]\nstop = 0.2\nstep = 0.1\n[instances.res]\nfmu = "{fmu}"\n')
    out = tmp_path / "o"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    names, _, _, data, text = read_csv_text(out / "results.csv")
    assert data[:, names.index("res.value")].tolist() == [42.5] * 3
    assert text[names.index("res.text")] == ["héllo wörld"] * 3


# ---- input files -----------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["hold", "linear"])
def test_input_file_hold_or_linear(tmp_path, cfmus, mode):
    (tmp_path / "u.csv").write_text("time [s],ft.r [m],ft.i\n0,0,0\n0.25,5,7\n1,20,9\n")
    cfg = toml(
        tmp_path,
        f'[simulation]\nstop = 1.0\nstep = 0.125\n[instances.ft]\nfmu = "{cfmus["Feedthrough"]}"\n'
        f'[[inputs]]\nfile = "u.csv"\ninterpolation = "{mode}"\n',
    )
    r = run(load_and_validate(cfg))
    assert r.ok, r.error
    t = r.times
    if mode == "hold":
        want = np.where(t < 0.25, 0.0, np.where(t < 1.0, 5.0, 20.0))
    else:
        want = np.interp(t, [0, 0.25, 1], [0, 5, 20])
    np.testing.assert_allclose(r.column("ft.r_out"), want, rtol=1e-15)
    # Integer columns always hold
    assert r.column("ft.i_out").tolist() == np.where(t < 0.25, 0, np.where(t < 1, 7, 9)).tolist()


def test_inputs_driven_by_a_file_are_not_reported_unconnected(tmp_path, cfmus):
    (tmp_path / "u.csv").write_text("time [s],ft.r [m]\n0,0\n1,1\n")
    cfg = toml(
        tmp_path,
        f'[simulation]\nstop = 1.0\nstep = 0.5\n[instances.ft]\nfmu = "{cfmus["Feedthrough"]}"\n'
        '[[inputs]]\nfile = "u.csv"\n',
    )
    unconnected = [str(w) for w in load_and_validate(cfg).warnings if "not connected" in str(w)]
    # the file drives r; the Feedthrough FMU's other inputs keep their start values
    assert unconnected == [
        "warning: sys.toml: instances.ft: inputs i, b, s, e are not connected "
        "(they keep their start values)"
    ]


def test_input_file_errors_name_the_column(tmp_path, cfmus):
    (tmp_path / "u.csv").write_text("time [s],ft.r [km],ft.i,ft.nope,ft.r_out\n0,1,1.5,0,0\n")
    cfg = toml(
        tmp_path,
        f'[simulation]\nstop = 1.0\nstep = 0.1\n[instances.ft]\nfmu = "{cfmus["Feedthrough"]}"\n'
        '[[inputs]]\nfile = "u.csv"\n',
    )
    with pytest.raises(ConfigError) as e:
        load_and_validate(cfg)
    msg = str(e.value)
    assert "inputs[0].file[ft.r]: 'ft.r': the file gives [km], the FMU's unit is [m]" in msg
    assert "inputs[0].file[ft.i]: 'ft.i' line 2: '1.5' is not an Integer value" in msg
    assert "inputs[0].file[ft.nope]" in msg and "no variable 'nope'" in msg
    assert "inputs[0].file[ft.r_out]: 'ft.r_out' is an output, expected an input" in msg


def test_start_value_on_a_connected_input_is_a_warning(tmp_path, cfmus):
    cfg = toml(
        tmp_path,
        'connections = ["a.r_out -> b.r"]\n[simulation]\nstop = 0.2\nstep = 0.1\n'
        f'[instances.a]\nfmu = "{cfmus["Feedthrough"]}"\n'
        f'[instances.b]\nfmu = "{cfmus["Feedthrough"]}"\nparameters = {{ r = 3.0 }}\n',
    )
    system = load_and_validate(cfg)
    assert any(
        "start value 3.0 of input 'b.r' is overwritten by connections[0]" in str(w)
        for w in system.warnings
    )


def test_set_and_plot_every_type(tmp_path, cfmus):
    cfg = toml(
        tmp_path,
        "[simulation]\nstop = 0.2\nstep = 0.1\n"
        f'[instances.ft]\nfmu = "{cfmus["Feedthrough"]}"\n'
        '[[plots]]\nfile = "p.png"\ny = ["ft.i_out", "ft.b_out", "ft.e_out", "ft.r_out"]\n',
    )
    out = tmp_path / "o"
    sets = ["ft.i=-7", "ft.b=true", 'ft.s="héllo, \\"you\\""', "ft.e=3", "ft.r=0.25"]
    assert main(["run", str(cfg), "--out", str(out), *sum((["--set", s] for s in sets), [])]) == 0
    names, _, _, data, text = read_csv_text(out / "results.csv")
    row = {n: (text[j][-1] if j in text else data[-1, j]) for j, n in enumerate(names)}
    assert row == {
        "ft.r_out": 0.25, "ft.i_out": -7, "ft.b_out": 1, "ft.s_out": 'héllo, "you"', "ft.e_out": 3,
    }  # fmt: skip
    assert (out / "p.png").stat().st_size > 1000
    with pytest.raises(ConfigError, match="'i': expected an Integer value, got 1.5"):
        load_and_validate(cfg, sets=["ft.i=1.5"])
