"""FMUs that crash, hang or misbehave, through ``robocosim run`` (in the C kernel and in the
Python loop): the run ends with the instance, the call and the time named, the rows up to the
last completed macro step on disk, and a second run into the same folder succeeds.

The hostile FMU (``tests/cosim/fmu_c/hostile_fmu.c``) misbehaves from doStep 500 of 1000 (1 ms
steps) as its ``mode`` says, beside a well-behaved instance of the same FMU that feeds it
(``good.y -> bad.u``). The truth for every row is the FMUs' arithmetic redone here: ``good.y``
adds ``h * (1 + 0)`` per step, ``bad.y`` adds ``h * (1 + good.y)`` from the previous step's
value (Jacobi), ``n = k``, ``z = 2 y``, time ``k * h``.
"""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import numpy as np
import pytest

from cosim import supervisor
from cosim.cli import main
from cosim.results.files import read_csv
from cosim.results.outdir import LOCK_NAME, read_state, read_summary
from tests.cosim.conftest import write

H, N, AT = 0.001, 1000, 500
PATHS = ("kernel", "python")


@pytest.fixture(scope="module")
def hostile() -> Path:
    import shutil

    from tests.cosim.c_fmus import build_all

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler (gcc) for the C test FMUs")
    return build_all("hostile")["Hostile"]


@pytest.fixture(params=PATHS)
def path(request, monkeypatch) -> str:
    """Each case in both stepping paths (the child inherits the environment)."""
    monkeypatch.setenv("ROBOCOSIM_KERNEL", "1" if request.param == "kernel" else "0")
    monkeypatch.setattr(supervisor, "GRACE", 0.5)
    return request.param


def config(tmp_path: Path, fmu: Path, mode: int, extra: str = "", name: str = "h") -> Path:
    return write(
        tmp_path / f"{name}.toml",
        f"""
connections = ["good.y -> bad.u"]
[simulation]
stop = {N * H}
step = {H}
{extra}
[instances.good]
fmu = "{fmu}"
[instances.bad]
fmu = "{fmu}"
[instances.bad.parameters]
mode = {mode}
at_step = {AT}
""",
    )


def truth(rows: int) -> dict[str, np.ndarray]:
    """The rows of a well-behaved run, in the FMUs' own arithmetic."""
    good, bad = [0.0], [0.0]
    for _ in range(rows - 1):
        g, b = good[-1], bad[-1]
        good.append(g + H * (1.0 + 0.0))
        bad.append(b + H * (1.0 + g))
    k = np.arange(rows)
    g, b = np.array(good)[:rows], np.array(bad)[:rows]
    return {"time": k * H, "good.y": g, "good.n": k, "good.z": 2 * g, "bad.y": b, "bad.n": k,
            "bad.z": 2 * b}  # fmt: skip


def check_rows(out: Path, rows: int, allow_nan: bool = False) -> None:
    """The CSV holds exactly ``rows`` rows, each as the truth has it (bit for bit)."""
    names, _, t, data = read_csv(out / "results.csv")
    assert len(t) == rows
    want = truth(rows)
    assert np.array_equal(t, want["time"])
    for name in ("good.y", "good.n", "good.z", "bad.n") + (() if allow_nan else ("bad.y",)):
        assert np.array_equal(data[:, names.index(name)], want[name]), name
    z = np.load(out / "results.npz")
    assert np.array_equal(z["time"], t) and np.array_equal(z["data"], data, equal_nan=True)


def run(cfg: Path, out: Path, *args: str) -> int:
    return main(["run", str(cfg), "--out", str(out), *args])


def run_command(cfg: Path, out: Path, *args: str) -> tuple[int, str]:
    """``robocosim run`` in a fresh interpreter: (exit code, stderr)."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(cfg), "--out", str(out), *args]
    proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stderr


def rerun_is_clean(tmp_path: Path, fmu: Path, out: Path) -> None:
    """A well-behaved run into the same folder: complete, nothing of the failed run left."""
    assert run(config(tmp_path, fmu, 0, name="clean"), out) == 0
    s = read_summary(out)
    assert s["status"] == "ok" and s["final_time"] == N * H
    check_rows(out, N + 1)
    assert sorted(p.name for p in out.iterdir()) == ["results.csv", "results.npz", "summary.json"]
    assert not (out / LOCK_NAME).exists()


CRASHES = [  # mode, what ended the child, the call, its time, rows kept
    (1, ("signal", "SIGSEGV"), "fmi2DoStep", AT * H, AT + 1),
    (2, ("signal", "SIGABRT"), "fmi2DoStep", AT * H, AT + 1),
    (3, ("exit_status", 3), "fmi2DoStep", AT * H, AT + 1),
    (5, ("signal", "SIGSEGV"), "fmi2Terminate", N * H, N + 1),
    (7, ("signal", "SIGSEGV"), "fmi2FreeInstance", N * H, N + 1),
    (15, ("signal", "SIGSEGV"), "fmi2EnterInitializationMode", 0.0, 0),
]


@pytest.mark.parametrize("mode, ended, call, at, rows", CRASHES)
def test_a_crashing_fmu_fails_the_run_and_keeps_its_rows(
    tmp_path, hostile, path, capsys, mode, ended, call, at, rows
):
    out = tmp_path / "out"
    if mode == 3:  # exit() runs the exit handlers of every library this process ever loaded
        code, err = run_command(config(tmp_path, hostile, mode), out)
    else:
        code, err = run(config(tmp_path, hostile, mode), out), capsys.readouterr().err
    assert code == 1, err
    s = read_summary(out)
    assert s["status"] == "failed" and read_state(out) == "failed"
    assert s["crash"]["instance"] == "bad" and s["crash"]["call"] == call
    assert s["crash"]["time"] == at and s["crash"][ended[0]] == ended[1]
    assert f"instance 'bad' (Hostile.fmu): {call} at t = {at:g} s" in err
    assert (f"killed by {ended[1]}" if ended[0] == "signal" else "exited with status 3") in err
    assert "Traceback" not in err
    check_rows(out, rows)
    assert s["final_time"] == (at if rows else 0.0)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    rerun_is_clean(tmp_path, hostile, out)


@pytest.mark.parametrize("mode, call, at, rows", [(4, "fmi2DoStep", AT * H, AT + 1),
                                                  (6, "fmi2Terminate", N * H, N + 1)])  # fmt: skip
def test_a_call_over_call_timeout_fails_the_run(tmp_path, hostile, path, capsys, mode, call,
                                                at, rows):  # fmt: skip
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, mode), out, "--call-timeout", "0.5") == 1
    err = capsys.readouterr().err
    s = read_summary(out)
    assert s["status"] == "failed" and s["crash"]["call"] == call
    assert f"instance 'bad' (Hostile.fmu): {call} at t = {at:g} s" in err
    assert "did not return within 0.5 s (call_timeout)" in s["error"]
    check_rows(out, rows)
    rerun_is_clean(tmp_path, hostile, out)


def test_the_config_sets_the_call_timeout(tmp_path, hostile, path):
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, 4, "call_timeout = 0.5"), out) == 1
    assert "did not return within 0.5 s" in read_summary(out)["error"]
    check_rows(out, AT + 1)


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_ends_a_run_whose_fmu_hangs(tmp_path, hostile, path, capsys, sig, code):
    import glob
    import tempfile
    import time

    out = tmp_path / "out"
    done = threading.Event()

    def signal_once_hung() -> None:  # the FMU says so on its stderr, which goes to the log
        pattern = f"{tempfile.gettempdir()}/robocosim-log_{os.getpid()}_*/fmu-output.log"
        t0 = time.monotonic()
        while not done.is_set() and time.monotonic() - t0 < 60:
            if any("never returns" in Path(p).read_text() for p in glob.glob(pattern)):
                os.kill(os.getpid(), sig)
                return
            time.sleep(0.01)

    watcher = threading.Thread(target=signal_once_hung)
    watcher.start()
    try:
        assert run(config(tmp_path, hostile, 4), out) == code
    finally:
        done.set()
        watcher.join()
    s = read_summary(out)
    assert s["status"] == "interrupted" and s["signal"] == signal.Signals(sig).name
    assert s["interrupted_at"] == s["final_time"] == AT * H
    assert "fmi2DoStep at t = 0.5 s: did not return within 0.5 s" in s["error"]
    check_rows(out, AT + 1)
    assert "Traceback" not in capsys.readouterr().err
    rerun_is_clean(tmp_path, hostile, out)


@pytest.mark.parametrize("mode, text", [(8, "nan"), (9, "inf")])
def test_a_non_finite_output_fails_the_run_naming_the_variable(
    tmp_path, hostile, path, capsys, mode, text
):
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, mode), out) == 1
    s = read_summary(out)
    # bad.y turns non-finite in the doStep from t = 0.5 s: its value at t = 0.501 s
    assert f"bad.y = {text} at t = 0.501 s" in s["error"]
    assert "allow_non_finite" in capsys.readouterr().err
    check_rows(out, AT + 1)
    rerun_is_clean(tmp_path, hostile, out)


def test_allow_non_finite_lets_them_through(tmp_path, hostile, path):
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, 8, "allow_non_finite = true"), out) == 0
    names, _, t, data = read_csv(out / "results.csv")
    y = data[:, names.index("bad.y")]
    assert np.isnan(y[AT + 1 :]).all() and np.isfinite(y[: AT + 1]).all()
    check_rows(out, N + 1, allow_nan=True)


def test_chdir_in_an_fmu_does_not_move_a_relative_out(tmp_path, hostile, path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(config(tmp_path, hostile, 10), Path("rel")) == 0  # doStep calls chdir("/")
    assert read_summary(tmp_path / "rel")["status"] == "ok"
    check_rows(tmp_path / "rel", N + 1)


def test_an_fmus_rounding_mode_changes_neither_the_master_nor_the_other_fmu(
    tmp_path, hostile, path
):
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, 11), out) == 0  # fesetround(FE_UPWARD) in doStep
    names, _, t, data = read_csv(out / "results.csv")
    want = truth(N + 1)
    assert np.array_equal(t, want["time"])  # start + k*h rounded to nearest
    assert np.array_equal(data[:, names.index("good.y")], want["good.y"])
    # bad's own arithmetic from its first upward-rounded step on is its business
    assert np.array_equal(data[: AT + 1, names.index("bad.y")], want["bad.y"][: AT + 1])


def test_warnings_are_counted_per_instance(tmp_path, hostile, path):
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, 13), out) == 0
    w = read_summary(out)["warnings_by_instance"]
    assert list(w) == ["bad"] and w["bad"]["count"] == N - AT
    assert len(w["bad"]["first"]) == 5
    assert w["bad"]["first"][0].startswith("fmi2DoStep at t = 0.5 s")
    assert "doStep: a warning" in w["bad"]["first"][0]
    check_rows(out, N + 1)


def test_fmu_output_goes_to_a_log_in_out(tmp_path, hostile, path, capfd):
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, 14), out) == 0
    console = capfd.readouterr()
    assert "xxxxxxxx" not in console.out + console.err
    log = (out / "fmu-output.log").read_text()
    assert log.count("x" * 1022 + "\n") == 1024
    assert "hostile: the last line on stdout" in log and "hostile: a line on stderr" in log
    assert "fmu-output.log" in read_summary(out)["files"]
    rerun_is_clean(tmp_path, hostile, out)  # the previous run's log is removed with it


def test_the_fmu_output_is_shown_when_the_run_fails(tmp_path, hostile, path, capsys):
    out = tmp_path / "out"
    cfg = config(tmp_path, hostile, 14)  # bad prints at step 500; third crashes at step 700
    cfg.write_text(
        cfg.read_text() + f'[instances.third]\nfmu = "{hostile}"\n[instances.third.parameters]\n'
        "mode = 1\nat_step = 700\n"
    )
    assert run(cfg, out) == 1
    err = capsys.readouterr().err
    assert "instance 'third' (Hostile.fmu): fmi2DoStep at t = 0.7 s" in err
    assert "the FMUs' last output" in err and "hostile: a line on stderr" in err
    assert "fmu-output.log" in read_summary(out)["files"]
    check_rows(out, 701)


def test_a_refused_output_is_named_by_validate_and_gives_no_made_up_row(
    tmp_path, hostile, path, capsys
):
    cfg = config(tmp_path, hostile, 12)  # fmi2GetReal refuses bad.z
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "instances.bad.fmu: output 'z' cannot be read after initialization" in err
    assert "z cannot be read" in err
    out = tmp_path / "out"
    assert run(cfg, out) == 1
    err = capsys.readouterr().err
    assert "fmi2GetReal of y, z (recording) at t = 0 s returned fmi2Error" in err
    check_rows(out, 0)  # no row of values the FMU did not give
    rerun_is_clean(tmp_path, hostile, out)


def test_instantiate_returning_null_says_so(tmp_path, hostile, path, capsys, monkeypatch):
    monkeypatch.setenv("HOSTILE_NULL_INSTANCE", "bad")
    cfg = config(tmp_path, hostile, 0)
    assert main(["validate", str(cfg)]) == 2
    assert "fmi2Instantiate returned NULL" in capsys.readouterr().err
    out = tmp_path / "out"
    assert run(cfg, out) == 1
    assert (
        "instance 'bad' (Hostile.fmu): fmi2Instantiate returned NULL"
        in (read_summary(out)["error"])
    )
    check_rows(out, 0)
    monkeypatch.delenv("HOSTILE_NULL_INSTANCE")
    rerun_is_clean(tmp_path, hostile, out)


def test_in_process_runs_behave_as_before(tmp_path, hostile, path):
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, 8), out, "--in-process") == 1
    assert "bad.y = nan at t = 0.501 s" in read_summary(out)["error"]
    check_rows(out, AT + 1)


def test_the_process_running_the_fmus_ends_without_its_exit_handlers(tmp_path, hostile, path):
    # an FMU library that aborts at process exit (after every file is written) cannot turn a
    # complete run into exit 134: the child ends with os._exit
    out = tmp_path / "out"
    assert run(config(tmp_path, hostile, 16), out) == 0
    assert read_summary(out)["status"] == "ok"
    check_rows(out, N + 1)


@pytest.mark.parametrize("how", [[], ["--in-process"]])
def test_the_command_exits_0_when_an_fmu_aborts_at_process_exit(tmp_path, hostile, how):
    import subprocess
    import sys

    out = tmp_path / "out"
    cfg = config(tmp_path, hostile, 16)
    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(cfg), "--out", str(out), *how]
    proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert read_summary(out)["status"] == "ok"
    check_rows(out, N + 1)


def test_a_second_signal_ends_a_hung_run_at_once(tmp_path, hostile):
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(config(tmp_path, hostile, 4)), "--out",
           str(out)]  # fmt: skip
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    p = subprocess.Popen(cmd, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    # the FMU says on its stderr (the log, in a temporary folder) that it hangs
    while not any("never returns" in f.read_text() for f in tmp.glob("*/fmu-output.log")):
        assert time.monotonic() - t0 < 60 and p.poll() is None
        time.sleep(0.01)
    p.send_signal(signal.SIGTERM)
    time.sleep(0.1)
    p.send_signal(signal.SIGTERM)
    p.communicate(timeout=10)
    assert p.returncode == -signal.SIGTERM  # killed by the signal, as kill -9 would
    time.sleep(0.2)  # the child follows its parent (PR_SET_PDEATHSIG)
    assert read_state(out) == "killed"
    rerun_is_clean(tmp_path, hostile, out)


def test_a_disk_full_at_the_start_exits_2_leaving_the_folder_as_it_was(tmp_path, hostile):
    import resource
    import subprocess
    import sys

    out = tmp_path / "out"
    cfg = config(tmp_path, hostile, 0)
    assert run(cfg, out) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def tiny_disk():  # the folder's probe (6 bytes) fits, the "running" marker does not
        resource.setrlimit(resource.RLIMIT_FSIZE, (50, 50))

    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(cfg), "--out", str(out)]
    proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=120,
                          preexec_fn=tiny_disk)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert f"output folder {out}: cannot write there" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_every_row_of_the_failure_modes_page_names_tests_that_exist():
    import re

    root = Path(__file__).resolve().parents[2]
    page = (root / "docs" / "failure-modes.md").read_text()
    lines = page.splitlines()
    first = lines.index("| What happens | Exit | On disk in `--out` | Held by |") + 2
    table = lines[first : lines.index("", first)]  # the outcome table, to its end
    assert len(table) >= 25
    for row in table:
        held = re.findall(r"`(test_\w+\.py)::(test_\w+)`", row.split("|")[-2])
        assert held, f"failure-modes row without a test: {row[:60]}"
        for file, name in held:
            source = (root / "tests" / "cosim" / file).read_text()
            assert f"def {name}(" in source, f"{file}::{name} (failure-modes row: {row[:60]})"
