"""Process faults injected into real ``robocosim run`` subprocesses: ``kill -9`` at seeded random
points of the run and of the result writing, SIGTERM, SIGINT, a full disk (a file-size limit),
two runs into one folder.

The invariant after every fault: the output folder is either a complete run (``"ok"``, every
file listed in the summary complete) or clearly marked as not one (``"running"`` with no live
holder, ``"failed"``, ``"interrupted"``), no temporary file keeps a final name, and a re-run into
the same folder succeeds. Completeness is checked independently of the writer: the CSV is
parsed and its rows must be the time grid the config implies.
"""

from __future__ import annotations

import json
import os
import random
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim.results.files import read_csv
from cosim.results.outdir import LOCK_NAME, read_state, read_summary
from tests.cosim.conftest import write

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _config(tmp_path: Path, fmus, stop: float, step: float, interval: float | None = None) -> Path:
    outputs = f"\n[outputs]\ninterval = {interval}\n" if interval else ""
    plots = '\n[[plots]]\nfile = "y.png"\ny = ["ramp.y"]\n' if interval is None else ""
    return write(
        tmp_path / "ramp.toml",
        f"""
[simulation]
stop = {stop}
step = {step}
[instances.ramp]
fmu = "{fmus["Ramp"]}"
[instances.ramp.parameters]
slope = 2.0
{outputs}{plots}""",
    )


def _start(cfg: Path, out: Path, tmp: Path, *args: str, preexec=None) -> subprocess.Popen:
    tmp.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmp)}
    return subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", str(cfg), "--out", str(out), *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=preexec,
    )


def _finish(p: subprocess.Popen, timeout: float = 120) -> tuple[int, str]:
    _, err = p.communicate(timeout=timeout)
    return p.returncode, err


def _wait_for(cond, timeout: float = 60.0, every: float = 0.005) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out waiting")
        time.sleep(every)


def _running(out: Path, pid: int) -> bool:
    s = read_summary(out)
    return bool(s and s.get("status") == "running" and s.get("pid") == pid)


def _temp_files(out: Path) -> list[Path]:
    return [p for p in out.rglob(".*.tmp-*")]


def _assert_complete(out: Path, stop: float, step: float, every: int = 1) -> None:
    """A complete run: status ok and the CSV/NPZ hold the whole time grid, y = 2 t."""
    s = read_summary(out)
    assert s["status"] == "ok" and s["final_time"] == stop
    for name in s["files"]:
        assert (out / name).is_file(), name
    names, _, t, data = read_csv(out / "results.csv")
    n = round(stop / step) // every
    assert len(t) == n + 1 and t[-1] == stop
    assert np.allclose(t, np.arange(n + 1) * step * every, rtol=0, atol=1e-9)
    assert np.allclose(data[:, names.index("ramp.y")], 2 * t, rtol=1e-12, atol=1e-12)
    z = np.load(out / "results.npz")
    assert np.array_equal(z["data"], data) and np.array_equal(z["time"], t)


def _assert_marked_or_complete(out: Path, pid: int, stop: float, step: float) -> str:
    state = read_state(out)
    if state == "ok":
        _assert_complete(out, stop, step)
        return state
    assert state == "killed", state
    s = read_summary(out)
    assert s["pid"] == pid and s["status"] == "running"
    # a data file under its final name is complete even though the run is not
    if (out / "results.csv").exists():
        _, _, t, _ = read_csv(out / "results.csv")
        assert t[-1] == stop
    return state


def _robocosim_temp(tmp: Path) -> list[str]:
    return sorted(p.name for p in tmp.iterdir() if p.name.startswith("robocosim-"))


def test_kill_9_during_the_run_and_a_rerun(tmp_path, fmus):
    stop, step = 1000.0, 0.001  # ~1e6 steps: far longer than the kills below
    cfg = _config(tmp_path, fmus, stop, step, interval=1.0)
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    short = ["--stop-time", "2.0"]
    rc, err = _finish(_start(cfg, out, tmp, *short))
    assert rc == 0, err
    assert read_state(out) == "ok"
    rng = random.Random(20261216)
    left: list[str] = []
    for delay in (rng.uniform(0.3, 0.9) for _ in range(3)):
        p = _start(cfg, out, tmp)
        _wait_for(lambda p=p: _running(out, p.pid))
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
        assert read_state(out) == "killed"
        assert read_summary(out)["pid"] == p.pid
        # the previous complete run's results are gone, not passed off as this run's
        assert not (out / "results.csv").exists() and not (out / "results.npz").exists()
        lock = json.loads((out / LOCK_NAME).read_text())
        assert lock["pid"] == p.pid  # a stale lock stays behind ...
        left += [name for name in _robocosim_temp(tmp) if f"_{p.pid}_" in name]
    assert left  # ... and so do the extraction folders of killed runs
    rc, err = _finish(_start(cfg, out, tmp, *short))  # ... and neither blocks the next run
    assert rc == 0, err
    _assert_complete(out, 2.0, step, every=1000)
    assert not (out / LOCK_NAME).exists() and not _temp_files(out)
    assert _robocosim_temp(tmp) == []  # killed runs' extraction folders were removed


def test_kill_9_while_the_results_are_written(tmp_path, fmus):
    stop, step = 20.0, 0.001  # 20001 rows and a plot of them: the writing takes a while
    cfg = _config(tmp_path, fmus, stop, step)
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    rng = random.Random(7)
    states = []
    for delay in (rng.uniform(0.0, 0.5) for _ in range(3)):
        p = _start(cfg, out, tmp)
        _wait_for(lambda p=p: _running(out, p.pid))
        _wait_for(lambda p=p: bool(_temp_files(out)) or p.poll() is not None, every=0.001)
        time.sleep(delay)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
        states.append(_assert_marked_or_complete(out, p.pid, stop, step))
        for f in out.iterdir():  # nothing half-written under a final name
            assert f.name.startswith(".") or f.name in (
                "summary.json",
                "results.csv",
                "results.npz",
                "y.png",
            ), f.name
    assert "killed" in states  # at least one kill landed inside the writing
    rc, err = _finish(_start(cfg, out, tmp))
    assert rc == 0, err
    _assert_complete(out, stop, step)
    assert not _temp_files(out)  # the killed writers' temporary files were removed


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_the_run_at_a_macro_step_and_writes_what_it_has(tmp_path, fmus, sig, code):
    stop, step = 100_000.0, 0.001  # far longer than the test waits (~1 µs per compiled step)
    cfg = _config(tmp_path, fmus, stop, step, interval=0.1)
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    p = _start(cfg, out, tmp)
    _wait_for(lambda: _running(out, p.pid))
    time.sleep(0.8)
    p.send_signal(sig)
    rc, err = _finish(p, timeout=60)
    assert rc == code, err
    s = read_summary(out)
    assert s["status"] == "interrupted" and s["signal"] == signal.Signals(sig).name
    assert 0 <= s["final_time"] < stop and s["interrupted_at"] == s["final_time"]
    assert f"interrupted by {signal.Signals(sig).name} at t = " in err
    assert "fmi2Fatal" not in err and "Traceback" not in err
    names, _, t, data = read_csv(out / "results.csv")
    # every sample up to the stop, on the output grid, with the ramp's values
    assert len(t) >= 1 and t[-1] <= s["final_time"] < t[-1] + 0.1 + 1e-9
    assert np.allclose(t, np.arange(len(t)) * 0.1, atol=1e-9)
    assert np.allclose(data[:, names.index("ramp.y")], 2 * t, rtol=1e-12, atol=1e-12)
    assert _robocosim_temp(tmp) == []  # extraction folders removed
    assert not (out / LOCK_NAME).exists()


def test_a_full_disk_marks_the_run_failed_and_a_rerun_succeeds(tmp_path, fmus):
    # results.csv ~ 700 kB (shortest round-trip numbers); the largest extracted file ~ 350 kB
    stop, step = 40.0, 0.001
    cfg = _config(tmp_path, fmus, stop, step, interval=step)
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    limit = 450_000

    def small_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    rc, err = _finish(_start(cfg, out, tmp, preexec=small_disk))
    assert rc == 1, err
    assert f"cannot write the results in {out}" in err and "File too large" in err
    assert "Traceback" not in err
    s = read_summary(out)
    assert s["status"] == "failed" and "File too large" in s["error"]
    assert not (out / "results.csv").exists() and not _temp_files(out)
    rc, err = _finish(_start(cfg, out, tmp))
    assert rc == 0, err
    _assert_complete(out, stop, step)


def test_a_second_run_into_a_busy_folder_exits_2_naming_the_holder(tmp_path, fmus):
    cfg = _config(tmp_path, fmus, 100_000.0, 0.001, interval=1.0)
    out, tmp = tmp_path / "out", tmp_path / "tmp"
    first = _start(cfg, out, tmp)
    _wait_for(lambda: _running(out, first.pid))
    rc, err = _finish(_start(cfg, out, tmp, "--stop-time", "1.0"))
    assert rc == 2
    assert f"output folder {out} is in use by another run (pid {first.pid} on host" in err
    assert _running(out, first.pid)  # the second run touched nothing
    first.send_signal(signal.SIGTERM)
    assert _finish(first)[0] == 143
    assert read_state(out) == "interrupted"
