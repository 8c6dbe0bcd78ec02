"""FMI 3.0 co-simulation FMUs in the master, alone and beside FMI 2.0 ones.

The FMI 3.0 C test FMUs (tests/cosim/fmi3_fmus.py) are checked against closed forms (the Euler
recursion of a linear state-space system in matrix-power form, counters beyond 2^53, an
algebraic loop's fixed point) and against ``fmpy.simulate_fmu``; every case runs on both
algorithms and both stepping paths (kernel requested and Python loop), which must agree bit
for bit. Values of every FMI 3.0 type travel exactly (64-bit integers beyond 2^53 included)
and are written exactly in the CSV.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.config.validate import load_and_validate
from cosim.engine.master import Master
from cosim.results.files import read_csv_text, write_results
from tests.cosim.conftest import write
from tests.cosim.fmi3_fmus import M0, N0, build_all

ALGORITHMS = ("jacobi", "gauss-seidel")


@pytest.fixture(scope="module")
def f3() -> dict[str, Path]:
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler (gcc) for the FMI 3.0 test FMUs")
    return build_all()


def run(cfg: Path, use_kernel: bool):
    m = Master(load_and_validate(cfg))
    m.kernel = use_kernel
    return m, m.run()


def both(cfg: Path, kernel: bool):
    """Run ``cfg`` with the kernel allowed and with the Python loop; they agree bit for bit.
    ``kernel``: whether the first run steps in the kernel (else it falls back to Python)."""
    mk, rk = run(cfg, True)
    mp, rp = run(cfg, False)
    assert mk.stepping == ("kernel" if kernel else "python") and mp.stepping == "python"
    assert rk.names == rp.names
    assert rk.data.tobytes() == rp.data.tobytes()
    assert rk.times.tobytes() == rp.times.tobytes()
    assert rk.text == rp.text
    assert str(rk.error) == str(rp.error) and rk.terminated == rp.terminated
    return mk, rk


def test_fmi3_test_fmus_pass_fmpys_validation(f3):
    import fmpy

    for name, path in f3.items():
        md = fmpy.read_model_description(str(path), validate=True)
        assert md.fmiVersion == "3.0", name


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_state_space_arrays_follow_the_euler_closed_form_and_fmpy(tmp_path, f3, algorithm):
    A = np.array([[-0.5, 1.0], [0.0, -1.5]])
    B, x0, u, h, n = np.array([1.0, 0.5]), np.array([1.0, -1.0]), 2.0, 0.05, 20
    cfg = write(
        tmp_path / "ss.toml",
        f'[simulation]\nstop = {n * h}\nstep = {h}\nalgorithm = "{algorithm}"\n'
        f'[instances.ss]\nfmu = "{f3["StateSpace"]}"\n'
        f"[instances.ss.parameters]\nA = [[-0.5, 1.0], [0.0, -1.5]]\nB = [1.0, 0.5]\nu = {u}\n"
        '[outputs]\nvariables = ["ss.x", "ss.A"]\n',
    )
    _, r = both(cfg, kernel=True)
    assert r.ok, r.error
    assert r.names == ["ss.x[1]", "ss.x[2]", "ss.A[1,1]", "ss.A[1,2]", "ss.A[2,1]", "ss.A[2,2]"]
    np.testing.assert_array_equal(r.data[:, 2:], np.tile(A.reshape(-1), (n + 1, 1)))  # row-major
    M = np.eye(2) + h * A
    xs = -np.linalg.solve(A, B * u)  # the fixed point of the recursion
    closed = np.array([xs + np.linalg.matrix_power(M, k) @ (x0 - xs) for k in range(n + 1)])
    np.testing.assert_allclose(r.data[:, :2], closed, rtol=0, atol=1e-13)
    import fmpy

    ref = fmpy.simulate_fmu(
        str(f3["StateSpace"]), stop_time=n * h, step_size=h, output_interval=h,
        start_values={"A": A.reshape(-1).tolist(), "B": B.tolist(), "u": u},
    )  # fmt: skip
    np.testing.assert_allclose(r.data[:, :2], np.stack(ref["x"]), rtol=0, atol=1e-14)


EVERY = {  # Feedthrough input -> a value at the edge of its type
    "f32": 0.1,
    "f64": -2.5,
    "i8": -128,
    "u8": 255,
    "i16": -32768,
    "u16": 65535,
    "i32": -(2**31),
    "u32": 2**32 - 1,
    "i64": 2**62 + 3,
    "u64": 2**64 - 1,
    "b": True,
    "s": "héllo wörld",
    "bin": "deadbeef00",
    "e": 3,
}


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_every_type_travels_exactly_through_two_feedthroughs(tmp_path, f3, algorithm):
    params = "".join(
        f"{k} = {v!r}\n" if not isinstance(v, bool | str) else f"{k} = {str(v).lower()}\n"
        if isinstance(v, bool) else f'{k} = "{v}"\n'
        for k, v in EVERY.items()
    )  # fmt: skip
    conns = "".join(f'  "a.{k}_out -> b.{k}",\n' for k in EVERY) + '  "a.fa_out -> b.fa",\n'
    cfg = write(
        tmp_path / "every.toml",
        f"connections = [\n{conns}]\n"
        f'[simulation]\nstop = 0.3\nstep = 0.1\nalgorithm = "{algorithm}"\n'
        f'[instances.a]\nfmu = "{f3["Feedthrough"]}"\n[instances.a.parameters]\n{params}'
        "fa = [1.0, -2.0, 3.5]\n"
        f'[instances.b]\nfmu = "{f3["Feedthrough"]}"\n'
        '[outputs]\nvariables = ["b.f32_out", "b.f64_out", "b.i8_out", "b.u8_out", "b.i16_out",'
        ' "b.u16_out", "b.i32_out", "b.u32_out", "b.i64_out", "b.u64_out", "b.b_out",'
        ' "b.s_out", "b.bin_out", "b.e_out", "b.fa_out"]\n',
    )
    m, r = both(cfg, kernel=False)  # Float32, Int8, ... are converted in Python
    assert r.ok, r.error
    col = {n: j for j, n in enumerate(r.names)}
    f32 = float(np.float32(0.1))  # a Float32 is widened exactly
    for k, v in EVERY.items():
        j = col[f"b.{k}_out"]
        if k in ("u32", "i64", "u64"):
            assert r.text[j] == [str(v)] * len(r.times), k  # exact beyond 2^53
        elif k in ("s", "bin"):
            assert r.text[j] == [v] * len(r.times), k
        else:
            want = f32 if k == "f32" else float(v)
            assert np.all(r.data[:, j] == want), k
    assert r.types[col["b.bin_out"]] == "Binary"
    np.testing.assert_array_equal(
        r.data[:, [col["b.fa_out[1]"], col["b.fa_out[2]"], col["b.fa_out[3]"]]][-1], [1, -2, 3.5]
    )
    files = write_results(r, m.system.config, tmp_path / "out")
    names, _units, _t, data, text = read_csv_text(files["csv"])
    assert text[names.index("b.s_out")][0] == "héllo wörld"
    csv = files["csv"].read_text(encoding="utf-8").splitlines()
    row = dict(zip([h.split(" [")[0] for h in csv[0].split(",")], csv[-1].split(","), strict=True))
    assert row["b.u64_out"] == str(2**64 - 1) and row["b.i64_out"] == str(2**62 + 3)
    assert row["b.u32_out"] == str(2**32 - 1) and row["b.bin_out"] == "deadbeef00"
    assert row["b.f32_out"] == repr(f32) and row["b.i8_out"] == "-128"


def test_fmpy_gives_the_same_feedthrough_values(f3):
    import fmpy

    res = fmpy.simulate_fmu(
        str(f3["Feedthrough"]), stop_time=0.1, step_size=0.1, output_interval=0.1,
        start_values={"i64": EVERY["i64"], "u64": EVERY["u64"], "f32": 0.1},
    )  # fmt: skip
    assert int(res["i64_out"][-1]) == EVERY["i64"] and int(res["u64_out"][-1]) == EVERY["u64"]
    assert float(res["f32_out"][-1]) == float(np.float32(0.1))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_mixed_fmi2_and_fmi3_with_conversions(tmp_path, f3, cfmus, algorithm):
    """FMI 3.0 outputs into an FMI 2.0 Feedthrough (Float64 is Real, Int32 is Integer: no
    conversion needed) and back, and conversions between FMI 3.0 types with convert = true."""
    cfg = write(
        tmp_path / "mixed.toml",
        f'[simulation]\nstop = 0.3\nstep = 0.1\nalgorithm = "{algorithm}"\n'
        f'[instances.a]\nfmu = "{f3["Feedthrough"]}"\n'
        '[instances.a.parameters]\nf64 = 2.5\ni32 = -7\nb = true\ns = "x"\ne = 2\n'
        "f32 = 0.1\ni64 = 9007199254740993\n"
        f'[instances.two]\nfmu = "{cfmus["Feedthrough"]}"\n'
        f'[instances.c]\nfmu = "{f3["Feedthrough"]}"\n'
        '[[connections]]\nfrom = "a.f64_out"\nto = "two.r"\n'
        '[[connections]]\nfrom = "a.i32_out"\nto = "two.i"\n'
        '[[connections]]\nfrom = "a.b_out"\nto = "two.b"\n'
        '[[connections]]\nfrom = "a.s_out"\nto = "two.s"\n'
        '[[connections]]\nfrom = "a.e_out"\nto = "two.e"\n'
        '[[connections]]\nfrom = "two.r_out"\nto = "c.f64"\n'
        '[[connections]]\nfrom = "two.i_out"\nto = "c.i32"\n'
        '[[connections]]\nfrom = "a.f32_out"\nto = "c.fa[1]"\nconvert = true\n'
        '[[connections]]\nfrom = "a.f64_out"\nto = "c.f32"\nconvert = true\n'
        '[[connections]]\nfrom = "a.f64_out"\nto = "c.i8"\nconvert = true\n'
        '[[connections]]\nfrom = "a.i64_out"\nto = "c.u64"\nconvert = true\n'
        '[[connections]]\nfrom = "a.i64_out"\nto = "c.fa[2]"\nconvert = true\n'
        '[[connections]]\nfrom = "two.i_out"\nto = "c.u8"\nconvert = true\n',
    )
    _, r = both(cfg, kernel=False)
    assert r.ok, r.error
    col = {n: j for j, n in enumerate(r.names)}
    last = {n: r.data[-1, j] for n, j in col.items()}
    assert last["two.r_out"] == 2.5 and last["two.i_out"] == -7 and last["two.b_out"] == 1
    assert last["two.e_out"] == 2 and r.text[col["two.s_out"]][-1] == "x"
    assert last["c.f64_out"] == 2.5 and last["c.i32_out"] == -7
    assert last["c.fa_out[1]"] == float(np.float32(0.1))  # Float32 -> Float64: exact
    assert last["c.fa_out[2]"] == 9007199254740992.0  # 2^53 + 1 rounds to nearest even
    assert last["c.fa_out[3]"] == 0.0  # not driven: keeps its start
    assert last["c.f32_out"] == 2.5 and last["c.i8_out"] == 3  # halves away from zero
    assert r.text[col["c.u64_out"]][-1] == "9007199254740993"
    assert last["c.u8_out"] == 249  # -7 wrapped into 0 .. 255, as a C cast


def test_type_mismatch_without_convert_and_binary_to_string_are_refused(tmp_path, f3, capsys):
    cfg = write(
        tmp_path / "bad.toml",
        f'[simulation]\nstop = 0.3\nstep = 0.1\n[instances.a]\nfmu = "{f3["Feedthrough"]}"\n'
        f'[instances.b]\nfmu = "{f3["Feedthrough"]}"\n'
        '[[connections]]\nfrom = "a.f32_out"\nto = "b.f64"\n'
        '[[connections]]\nfrom = "a.bin_out"\nto = "b.s"\nconvert = true\n'
        '[instances.a.parameters]\ni64 = 9223372036854775808\nbin = "xyz"\n',
    )
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "type mismatch: 'a.f32_out' is Float32, 'b.f64' is Float64" in err
    assert "'a.bin_out' is Binary, 'b.s' is String (String values cannot be converted)" in err
    assert "9223372036854775808 does not fit an FMI 3.0 Int64" in err
    assert "'bin': expected a Binary value as hex text" in err


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("outputs", ["", '[outputs]\nvariables = ["c.n", "c.m"]\n'])
def test_counter_terminates_itself_with_exact_64_bit_counts(tmp_path, f3, algorithm, outputs):
    cfg = write(
        tmp_path / "count.toml",
        f'[simulation]\nstop = 1.0\nstep = 0.1\nalgorithm = "{algorithm}"\n'
        f'[instances.c]\nfmu = "{f3["Counter"]}"\n{outputs}',
    )
    _, r = both(cfg, kernel=bool(outputs))  # UInt32 (k32) is widened in Python
    assert r.ok and r.terminated["instance"] == "c"
    assert r.terminated["time"] == pytest.approx(0.5, abs=1e-12)
    col = {n: j for j, n in enumerate(r.names)}
    k = list(range(len(r.times)))
    assert len(k) == 6  # t = 0 .. 0.5
    assert r.text[col["c.n"]] == [str(N0 + i) for i in k]
    assert r.text[col["c.m"]] == [str(M0 - i) for i in k]
    if "c.k32" in col:
        assert r.text[col["c.k32"]] == [str(i) for i in k]
    import fmpy

    ref = fmpy.simulate_fmu(str(f3["Counter"]), stop_time=1.0, step_size=0.1, output_interval=0.1)
    assert [int(x) for x in ref["n"][:6]] == [N0 + i for i in k]
    assert [int(x) for x in ref["m"][:6]] == [M0 - i for i in k]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_algebraic_loop_of_two_fmi3_fmus_reaches_the_closed_form(tmp_path, f3, algorithm):
    a1, b1, a2, b2 = 0.5, 1.0, -0.4, 2.0
    cfg = write(
        tmp_path / "loop.toml",
        'connections = ["p.y -> q.u", "q.y -> p.u"]\n'
        f'[simulation]\nstop = 0.5\nstep = 0.1\nalgorithm = "{algorithm}"\n'
        "loop_tolerance = 1e-13\nloop_max_iterations = 200\n"
        f'[instances.p]\nfmu = "{f3["Affine"]}"\nparameters = {{ a = {a1}, b = {b1} }}\n'
        f'[instances.q]\nfmu = "{f3["Affine"]}"\nparameters = {{ a = {a2}, b = {b2} }}\n',
    )
    _, r = both(cfg, kernel=False)  # algebraic-loop groups step in Python
    assert r.ok, r.error
    t = r.times
    y1 = (a1 * b2 + b1) * (1 + t) / (1 - a1 * a2)
    np.testing.assert_allclose(r.column("p.y"), y1, rtol=1e-11)
    np.testing.assert_allclose(r.column("q.y"), a2 * y1 + b2 * (1 + t), rtol=1e-11)


def test_an_fmu_with_clocks_is_refused_at_validate(tmp_path, f3, capsys):
    cfg = write(
        tmp_path / "clocked.toml",
        f'[simulation]\nstop = 1.0\nstep = 0.1\n[instances.k]\nfmu = "{f3["Clocked"]}"\n',
    )
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "instances.k.fmu: Clocked.fmu (FMI 3.0) cannot run: it uses clocks (tick)" in err
    assert "Traceback" not in err


def test_slices_and_sets_of_array_elements(tmp_path, f3):
    """A slice connection sets part of an array input (the rest keeps its value); --set
    and outputs take array elements and slices."""
    cfg = write(
        tmp_path / "slice.toml",
        'connections = ["a.fa_out[2..3] -> b.fa[1..2]"]\n'
        f'[simulation]\nstop = 0.2\nstep = 0.1\n[instances.a]\nfmu = "{f3["Feedthrough"]}"\n'
        "parameters = { fa = [1.0, 2.0, 3.0] }\n"
        f'[instances.b]\nfmu = "{f3["Feedthrough"]}"\n'
        '[outputs]\nvariables = ["b.fa_out", "a.fa_out[1..2]"]\n',
    )
    system = load_and_validate(cfg, sets=["b.fa[3]=7.5"])
    r = Master(system).run()
    assert r.ok, r.error
    assert r.names == ["b.fa_out[1]", "b.fa_out[2]", "b.fa_out[3]", "a.fa_out[1]", "a.fa_out[2]"]
    np.testing.assert_array_equal(r.data[-1], [2.0, 3.0, 7.5, 1.0, 2.0])


def test_validate_probes_an_fmi3_binary_and_inspect_lists_its_arrays(tmp_path, f3, capsys):
    cfg = write(
        tmp_path / "probe.toml",
        f'[simulation]\nstop = 0.2\nstep = 0.1\n[instances.ss]\nfmu = "{f3["StateSpace"]}"\n'
        "parameters = { B = [1.0, 2.0] }\n",
    )
    assert main(["validate", str(cfg)]) == 0
    capsys.readouterr()
    assert main(["inspect", str(f3["StateSpace"])]) == 0
    out = capsys.readouterr().out
    assert "StateSpace (3.0, " in out
    assert [ln.split()[:4] for ln in out.splitlines() if ln.startswith(("A[", "x["))] == [
        ["A[1..2,1..2]", "parameter", "fixed", "Float64"],
        ["x[1..2]", "output", "continuous", "Float64"],
    ]


def test_export_to_ssp_and_run_it_gives_the_same_results(tmp_path, f3, cfmus, capsys):
    cfg = write(
        tmp_path / "sys.toml",
        'connections = ["a.fa_out -> b.fa", "a.i64_out -> b.i64", "a.bin_out -> b.bin",'
        ' "a.f64_out -> two.r", "two.i_out -> b.i32"]\n'
        "[simulation]\nstop = 0.2\nstep = 0.1\n"
        f'[instances.a]\nfmu = "{f3["Feedthrough"]}"\n'
        'parameters = { i64 = 9007199254740993, bin = "abcd", fa = [1.0, 2.0, 3.0], f64 = 0.25 }\n'
        f'[instances.b]\nfmu = "{f3["Feedthrough"]}"\n'
        f'[instances.two]\nfmu = "{cfmus["Feedthrough"]}"\nparameters = {{ i = 5 }}\n',
    )
    assert main(["export", str(cfg), str(tmp_path / "sys.ssp")]) == 0
    a = Master(load_and_validate(cfg)).run()
    b = Master(load_and_validate(tmp_path / "sys.ssp")).run()
    assert a.ok and b.ok and a.names == b.names
    assert a.data.tobytes() == b.data.tobytes() and a.text == b.text
    assert a.text[a.names.index("b.i64_out")][-1] == "9007199254740993"


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_fmi2_and_fmi3_instances_step_together_in_the_kernel(tmp_path, f3, algorithm):
    """An Int64 counter into an FMI 2.0 Integer (wrapped to 32 bits), a Float64 array element
    into an FMI 2.0 Real and back: the kernel and the Python loop agree bit for bit."""
    from tests.cosim.c_fmus import build_all as build_fmi2

    ft = build_fmi2("small_fmu")["Feedthrough"]
    cfg = write(
        tmp_path / "kmix.toml",
        f'[simulation]\nstop = 0.6\nstep = 0.05\nalgorithm = "{algorithm}"\n'
        f'[instances.c]\nfmu = "{f3["Counter"]}"\nparameters = {{ t_end = 10.0 }}\n'
        f'[instances.ss]\nfmu = "{f3["StateSpace"]}"\n'
        f'[instances.ft]\nfmu = "{ft}"\n'
        '[[connections]]\nfrom = "c.n"\nto = "ft.ui"\nconvert = true\n'
        '[[connections]]\nfrom = "ss.x[2]"\nto = "ft.u"\n'
        '[[connections]]\nfrom = "ft.y"\nto = "ss.u"\n'
        '[outputs]\nvariables = ["c.n", "c.m", "ss.x", "ft.y", "ft.yi"]\n',
    )
    _, r = both(cfg, kernel=True)
    assert r.ok, r.error
    k = np.arange(len(r.times))
    # ft passes its inputs through at once, so its outputs are consistent at every point
    np.testing.assert_array_equal(r.column("ft.yi"), (N0 + k) % 2**32)
    assert r.text[r.names.index("c.n")][-1] == str(N0 + k[-1])
    np.testing.assert_array_equal(r.column("ft.y"), r.column("ss.x[2]"))


@pytest.mark.parametrize("use_kernel", [True, False])
def test_input_files_drive_fmi3_elements_and_64_bit_values_exactly(tmp_path, f3, use_kernel):
    big = 2**62 + 7
    write(
        tmp_path / "u.csv",
        f"time [s],b.fa[2],b.i64,b.u64,b.f64 [m]\n0.0,1.5,{big},{2**64 - 2},0.25\n"
        f"0.15,-2.5,{big + 1},5,0.5\n",
    )
    cfg = write(
        tmp_path / "in.toml",
        f'[simulation]\nstop = 0.3\nstep = 0.1\n[instances.b]\nfmu = "{f3["Feedthrough"]}"\n'
        '[[inputs]]\nfile = "u.csv"\n'
        '[outputs]\nvariables = ["b.fa_out", "b.i64_out", "b.u64_out", "b.f64_out"]\n'
        '[[checks]]\nsignal = "b.fa_out[2]"\nmax_abs = 2.5\n'
        '[[checks]]\nsignal = "b.i64_out"\nmax_abs = 5e18\n',
    )
    m = Master(load_and_validate(cfg))
    m.kernel = use_kernel
    r = m.run()
    assert r.ok, r.error
    col = {n: j for j, n in enumerate(r.names)}
    np.testing.assert_array_equal(r.column("b.fa_out[2]"), [1.5, 1.5, -2.5, -2.5])
    np.testing.assert_array_equal(r.column("b.fa_out[1]"), [0.0] * 4)  # not driven
    assert r.text[col["b.i64_out"]] == [str(big)] * 2 + [str(big + 1)] * 2
    assert r.text[col["b.u64_out"]] == [str(2**64 - 2)] * 2 + ["5"] * 2
    from cosim.results.checks import evaluate

    outcomes = evaluate(m.system.config, r)
    assert [o.ok for o in outcomes] == [True, True], [o.message for o in outcomes]


def test_a_failing_fmi3_call_is_named_with_its_log_and_the_results_before_it_kept(
    tmp_path, f3, capsys
):
    long = "x" * 300  # the test FMU's strings hold 255 bytes: fmi3SetString refuses it
    write(tmp_path / "s.csv", f"time [s],b.s\n0.0,short\n0.15,{long}\n")
    cfg = write(
        tmp_path / "fail.toml",
        f'[simulation]\nstop = 0.5\nstep = 0.1\n[instances.b]\nfmu = "{f3["Feedthrough"]}"\n'
        '[[inputs]]\nfile = "s.csv"\n[outputs]\nvariables = ["b.s_out", "b.f64_out"]\n',
    )
    r = Master(load_and_validate(cfg)).run()
    assert not r.ok
    msg = str(r.error)
    assert (
        "instance 'b' (Feedthrough.fmu): fmi3SetString of s at t = 0.1 s returned fmi3Error" in msg
    )
    assert "[fmi3Error] log: fmi3SetString: value reference 12 too long" in msg
    assert r.text[0] == ["short", "short"] and r.times.tolist() == [0.0, 0.1]
    assert main(["run", str(cfg), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "fmi3SetString of s at t = 0.1 s returned fmi3Error" in err and "Traceback" not in err
    assert (tmp_path / "out" / "results.csv").read_text().count("\n") == 3  # header + 2 rows
