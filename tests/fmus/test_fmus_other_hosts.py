"""The Python FMUs in hosts that are not the test process: a C host (tests/fmus/exit_host.c,
libpython preloaded, as any non-Python FMI host must) that instantiates, steps, terminates,
frees and exits — its exit status must be 0 (the interpreter is finalised at process exit,
after CasADi's C++ library has gone: a CasADi object left alive then crashes the host); the
same host with a Python that lacks casadi (a logged fmi2Fatal naming it, a NULL instance and
no crash); and a fresh Python process that runs ``fmpy.simulate_fmu`` twice on every FMU (each
run extracts the FMU to a new temporary folder and deletes it afterwards)."""

from __future__ import annotations

import concurrent.futures
import json
import os
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

from tests.fmus.fmu_helpers import Extracted, compile_exit_host

pytestmark = pytest.mark.fmu

NAMES = ("Human", "RobotPlant", "ImpedanceController", "TrajectoryController", "JointDisturbance")


def _libpython() -> Path:
    lib = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    if not lib.is_file():
        pytest.skip(f"no shared libpython at {lib} (a static Python cannot host pythonfmu)")
    return lib


def _site_packages() -> str:
    return sysconfig.get_paths()["purelib"]


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return compile_exit_host(tmp_path_factory.mktemp("host") / "exit_host")


@pytest.fixture(scope="module")
def extracted(built_fmus):
    found = {n: Extracted(built_fmus[n]) for n in NAMES if n in built_fmus}
    yield found
    for ex in found.values():
        ex.cleanup()


def _env(pythonpath: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONHOME", "LD_LIBRARY_PATH")}
    env["LD_PRELOAD"] = str(_libpython())
    env["PYTHONPATH"] = pythonpath
    env["PYTHONNOUSERSITE"] = "1"
    return env


def _run(host: Path, ex: Extracted, env, steps: int = 3) -> subprocess.CompletedProcess:
    args = [str(host), ex.dir, ex.md.coSimulation.modelIdentifier, ex.md.guid, str(steps), "0.01"]
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)


def _assert_clean_exits(host: Path, ex: Extracted, runs: int) -> None:
    env = _env(_site_packages())
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        procs = list(pool.map(lambda _: _run(host, ex, env), range(runs)))
    codes = [p.returncode for p in procs]
    bad = [p for p in procs if p.returncode != 0]
    # 139 (SIGSEGV at interpreter finalisation) when a CasADi object outlives the instances
    assert not bad, (
        f"{len(bad)} of {runs} exits not clean ({sorted(set(codes))}): " + bad[0].stderr[-2000:]
    )


@pytest.mark.parametrize("name", NAMES)
def test_c_host_exits_cleanly(host, extracted, name):
    _assert_clean_exits(host, extracted[name], runs=2)


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_c_host_exits_cleanly_50_times(host, extracted, name):
    _assert_clean_exits(host, extracted[name], runs=50)


def _python_without_casadi(tmp_path: Path) -> str:
    """A PYTHONPATH with numpy only (linked from this environment)."""
    base = sys._base_executable  # the interpreter the venv was made from
    probe = subprocess.run([base, "-s", "-c", "import casadi"], capture_output=True)
    if probe.returncode == 0:
        pytest.skip("the base interpreter has casadi itself")
    folder = tmp_path / "numpy_only"
    folder.mkdir()
    site = Path(_site_packages())
    for entry in site.iterdir():
        if entry.name.split("-")[0] in ("numpy", "numpy.libs"):
            (folder / entry.name).symlink_to(entry)
    return str(folder)


@pytest.mark.parametrize("name", ["Human", "ImpedanceController"])
def test_host_without_casadi_gets_a_logged_fatal(host, extracted, name, tmp_path):
    proc = _run(host, extracted[name], _env(_python_without_casadi(tmp_path)))
    assert proc.returncode == 1, proc.stderr[-2000:]  # instantiate NULL; not 134/139
    assert "fmi2Instantiate returned NULL" in proc.stderr
    fatal = [line for line in proc.stderr.splitlines() if "(status 4)" in line]
    assert fatal, proc.stderr[-2000:]
    assert "cannot import casadi" in proc.stderr


_TWICE = textwrap.dedent(
    """
    import json, sys
    import fmpy
    out = {}
    for fmu in sys.argv[1:]:
        runs = []
        for _ in range(2):
            r = fmpy.simulate_fmu(fmu, stop_time=0.03, output_interval=0.01)
            runs.append([list(map(float, row)) for row in r])
        out[fmu] = runs
    print("RESULT", json.dumps(out))
    """
)


def test_fmpy_simulates_every_fmu_twice_in_one_process(built_fmus, tmp_path):
    fmus = [str(built_fmus[n]) for n in NAMES if n in built_fmus]
    # a fresh interpreter whose first import of the project comes from an FMU's resources
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [sys.executable, "-c", _TWICE, *fmus],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    results = json.loads(line[len("RESULT ") :])
    for fmu, (first, second) in results.items():
        assert len(first) == 4 and first[-1][0] == pytest.approx(0.03), fmu
        assert second == first, fmu  # state left by the first run must not stop it at t = 0
        assert any(v != 0.0 for v in first[-1][1:]), fmu


def _result(host: Path, ex: Extracted, outs: list[str], steps: int, mode: str) -> list[float]:
    args = [str(host), ex.dir, ex.md.coSimulation.modelIdentifier, ex.md.guid, str(steps)]
    args += ["0.01", mode, ",".join(str(ex.vr[n]) for n in outs)]
    proc = subprocess.run(args, capture_output=True, text=True, env=_env(_site_packages()))
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")][-1]
    return [float(v) for v in line.split()[1:]]


@pytest.mark.parametrize("name", ["Human", "JointDisturbance"])
def test_accumulated_time_gives_the_numbers_of_counted_time(host, extracted, name):
    """Over 5.2 s a host adding ``t += 0.01`` passes times that differ from ``k * 0.01`` in the
    last bits; the shells step their components from the time rounded to whole steps, so the
    outputs are identical."""
    ex = extracted[name]
    outs = [v.name for v in ex.md.modelVariables if v.causality == "output"]
    counted = _result(host, ex, outs, 520, "count")
    assert _result(host, ex, outs, 520, "sum") == counted
    assert any(v != 0.0 for v in counted)


def test_host_freeing_a_failed_instance_without_terminate_exits_cleanly(host, extracted):
    """The IOIC with no inputs cannot learn: its step at the end of the learning window (4 s) is
    rejected (fmi2Error); the host then frees it without fmi2Terminate and exits with 1, not
    with a signal (the status layer terminates the instance, releasing its CasADi objects)."""
    proc = _run(host, extracted["ImpedanceController"], _env(_site_packages()), steps=450)
    assert "rank condition" in proc.stderr, proc.stderr[-2000:]
    assert "fmi2DoStep returned status 3" in proc.stderr
    assert proc.returncode == 1, proc.stderr[-2000:]
