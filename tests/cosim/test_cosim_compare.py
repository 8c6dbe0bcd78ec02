"""robocosim compare and [[checks]]: against fmpy's own results, with exit codes and JUnit XML."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import fmpy
import numpy as np
import pytest
from fmpy.util import write_csv as fmpy_write_csv

from cosim.cli import main
from tests.cosim.conftest import write

U, X0, TAU = 2.0, 1.0, 0.5


def first_order(tmp_path, cfmus, extra: str = "", name: str = "fo.toml"):
    return write(
        tmp_path / name,
        f'[simulation]\nstop = 1.0\nstep = 0.1\n[instances.lag]\nfmu = "{cfmus["FirstOrder"]}"\n'
        f"[instances.lag.parameters]\nu = {U}\nx0 = {X0}\ntau = {TAU}\n" + extra,
    )


def fmpy_reference(tmp_path, cfmus, scale: float = 1.0, at: int | None = None, rename=True):
    """fmpy's result for the same FMU (columns time, x), as fmpy writes it, renamed lag.x
    (unless ``rename`` is false)."""
    res = fmpy.simulate_fmu(
        str(cfmus["FirstOrder"]), stop_time=1.0, output_interval=0.1,
        start_values={"u": U, "x0": X0, "tau": TAU},
    )  # fmt: skip
    if at is not None:
        res["x"][at] *= scale
    path = tmp_path / "ref.csv"
    fmpy_write_csv(str(path), res)
    if rename:
        text = path.read_text().replace('"x"', '"lag.x"').replace("x\n", "lag.x\n", 1)
        path.write_text(text)
    return path


@pytest.fixture
def results(tmp_path, cfmus):
    out = tmp_path / "out"
    assert main(["run", str(first_order(tmp_path, cfmus)), "--out", str(out)]) == 0
    return out


def test_compare_agrees_with_fmpys_csv_and_writes_junit(tmp_path, cfmus, results, capsys):
    ref = fmpy_reference(tmp_path, cfmus)
    junit = tmp_path / "j.xml"
    for res in (results / "results.csv", results / "results.npz"):
        assert main(["compare", str(res), str(ref), "--rtol", "1e-12", "--junit", str(junit)]) == 0
    assert "1 of 1 signal(s) agree" in capsys.readouterr().out
    suite = ET.parse(junit).getroot()
    assert suite.get("tests") == "1" and suite.get("failures") == "0"
    assert [c.get("name") for c in suite.iter("testcase")] == ["lag.x"]


def test_compare_with_fmpys_names_by_prefix_or_by_the_one_instance(
    tmp_path, cfmus, results, capsys
):
    ref = fmpy_reference(tmp_path, cfmus, rename=False)  # fmpy's column is "x", ours "lag.x"
    res = str(results / "results.csv")
    junit = tmp_path / "j.xml"
    assert main(["compare", res, str(ref), "--rtol", "1e-12", "--prefix", "lag."]) == 0
    out = capsys.readouterr().out
    assert "1 of 1 signal(s) agree" in out and "without an instance" not in out
    assert main(["compare", res, str(ref), "--rtol", "1e-12", "--junit", str(junit)]) == 0
    out = capsys.readouterr().out
    assert "1 reference signal(s) matched by name without an instance: x as lag.x" in out
    assert "1 of 1 signal(s) agree" in out
    assert [c.get("name") for c in ET.parse(junit).getroot().iter("testcase")] == ["x"]
    # a value off by 1 % is still found through the matched name
    off = fmpy_reference(tmp_path, cfmus, scale=1.01, at=7, rename=False)
    assert main(["compare", res, str(off), "--rtol", "1e-6"]) == 1
    assert "DIFFERS x: differs most at t = 0.7 s" in capsys.readouterr().err
    assert main(["compare", res, str(ref), "--prefix", "lag"]) == 2
    assert "expected INSTANCE. (with the dot)" in capsys.readouterr().err


def test_compare_leaves_a_name_of_several_instances_unmatched(tmp_path, cfmus, capsys):
    extra = f'[instances.lag2]\nfmu = "{cfmus["FirstOrder"]}"\n'
    out = tmp_path / "two"
    assert (
        main(["run", str(first_order(tmp_path, cfmus, extra, "two.toml")), "--out", str(out)]) == 0
    )
    ref = fmpy_reference(tmp_path, cfmus, rename=False)
    assert main(["compare", str(out / "results.csv"), str(ref)]) == 1
    err = capsys.readouterr().err
    assert "x: missing in results.csv; 2 instances have it (lag.x, lag2.x)" in err
    assert "--prefix INSTANCE." in err
    assert main(["compare", str(out / "results.csv"), str(ref), "--prefix", "lag.",
                 "--rtol", "1e-12"]) == 0  # fmt: skip


def test_compare_names_the_worst_point_and_exits_1(tmp_path, cfmus, results, capsys):
    ref = fmpy_reference(tmp_path, cfmus, scale=1.01, at=7)
    junit = tmp_path / "j.xml"
    code = main(["compare", str(results / "results.csv"), str(ref), "--junit", str(junit)])
    assert code == 1
    err = capsys.readouterr().err
    x7 = U + (X0 - U) * (1 - 0.1 / TAU) ** 7
    assert f"lag.x: differs most at t = 0.7 s: {x7!r} vs reference {x7 * 1.01!r}" in err
    fail = ET.parse(junit).getroot().find("testcase/failure")
    assert fail is not None and "t = 0.7 s" in fail.get("message")
    # a loose tolerance accepts it; the tube mode (fmpy.util.validate_signal) too
    assert main(["compare", str(results / "results.csv"), str(ref), "--rtol", "0.02"]) == 0
    assert main(["compare", str(results / "results.csv"), str(ref), "--tube"]) == 0
    far = fmpy_reference(tmp_path, cfmus, scale=3.0, at=7)
    assert main(["compare", str(results / "results.csv"), str(far), "--tube"]) == 1


def test_compare_bad_input_exits_2(tmp_path, results, capsys):
    csv = results / "results.csv"
    assert main(["compare", str(csv), str(tmp_path / "nope.csv")]) == 2
    assert "nope.csv: no such file" in capsys.readouterr().err
    bad = write(tmp_path / "bad.csv", "a,b\n1,2\n")
    assert main(["compare", str(csv), str(bad)]) == 2
    assert "the first column must be the time" in capsys.readouterr().err
    assert main(["compare", str(csv), str(csv), "--signals", "ghost.*"]) == 2
    assert "--signals 'ghost.*': no signal" in capsys.readouterr().err
    assert main(["compare", str(csv), str(csv), "--signals", "lag.*"]) == 0


def test_compare_on_a_common_time_grid(tmp_path):
    t = np.linspace(0, 1, 11)
    write(tmp_path / "a.csv", "time,y\n" + "".join(f"{a!r},{2 * a!r}\n" for a in t.tolist()))
    fine = np.linspace(0, 1, 101)
    write(tmp_path / "b.csv", "time [s],y\n" + "".join(f"{a!r},{2 * a!r}\n" for a in fine.tolist()))
    # the coarse results are interpolated at the fine reference's points: a line is exact
    assert main(["compare", str(tmp_path / "a.csv"), str(tmp_path / "b.csv")]) == 0
    short = np.linspace(0, 0.5, 6)
    write(tmp_path / "c.csv", "time,y\n" + "".join(f"{a!r},{2 * a!r}\n" for a in short.tolist()))
    assert main(["compare", str(tmp_path / "c.csv"), str(tmp_path / "b.csv")]) == 1


def test_checks_in_the_config_set_the_exit_code(tmp_path, cfmus, capsys):
    x_end = U + (X0 - U) * (1 - 0.1 / TAU) ** 10
    ref = fmpy_reference(tmp_path, cfmus)
    good = first_order(
        tmp_path, cfmus,
        f'[[checks]]\nsignal = "lag.x"\nfinal = {x_end!r}\nmax_abs = 2.0\n'
        f'[[checks]]\nsignal = "lag.x"\nreference = "{ref.name}"\nrtol = 1e-12\n',
    )  # fmt: skip
    out = tmp_path / "o1"
    junit = tmp_path / "checks.xml"
    assert main(["run", str(good), "--out", str(out), "--junit", str(junit)]) == 0
    assert "checks: 2 of 2 hold" in capsys.readouterr().out
    assert ET.parse(junit).getroot().get("tests") == "2"
    assert (out / "checks.xml").is_file()
    bad = first_order(
        tmp_path, cfmus, '[[checks]]\nsignal = "lag.x"\nmax_abs = 1.5\nrms = 0.1\n', "bad.toml"
    )
    assert main(["run", str(bad), "--out", str(tmp_path / "o2")]) == 1
    err = capsys.readouterr().err
    assert f"max |y| = {x_end:.10f}" in err and "at t = 1 s exceeds max_abs 1.5" in err
    assert "rms" in err and "exceeds 0.1" in err
    nobound = first_order(tmp_path, cfmus, '[[checks]]\nsignal = "lag.x"\n', "nb.toml")
    assert main(["validate", str(nobound)]) == 2
    assert "checks[0]: expected a reference file or a bound" in capsys.readouterr().err
