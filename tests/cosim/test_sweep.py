"""Sweeps on a real 2-worker Dask LocalCluster (processes): calibration, HRI and co-simulation
runs; worker processes killed mid-run by the FMU they run; resuming; a failing run recorded."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.sweep.dask_sweep import _local_cluster, run_sweep, worker_fmu_dirs
from cosim.sweep.spec import load_sweep

pytestmark = pytest.mark.slow

CRASHER = '''
"""Test FMU: y = slope * t + offset. On its first doStep it kills its own process (os._exit,
as a segfaulting native FMU would) unless its marker file exists (every time with ``always``);
the marker records the pid."""

import os

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String


class Crasher(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.slope = 1.0
        self.offset = 0.0
        self.marker_dir = ""
        self.always = False
        self.y = 0.0
        for name in ("slope", "offset"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(String("marker_dir", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.tunable))
        self.register_variable(Boolean("always", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.offset

    def do_step(self, current_time, step_size):
        if self.marker_dir:
            marker = os.path.join(self.marker_dir, f"crash_{self.slope!r}_{self.offset!r}")
            if self.always or not os.path.exists(marker):
                with open(marker, "w") as f:
                    f.write(str(os.getpid()))
                os._exit(17)
        self.y = self.slope * (current_time + step_size) + self.offset
        return True
'''

STOP, STEP, TAU = 1.0, 0.1, 0.5


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    cluster = _local_cluster(2, ":0")
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def crash_system(tmp_path_factory, fmus):
    from pythonfmu.builder import FmuBuilder

    from tests.cosim.conftest import patch_model_description

    d = tmp_path_factory.mktemp("sweep_fmus")
    (d / "Crasher.py").write_text(CRASHER, encoding="utf-8")
    fmu = Path(FmuBuilder.build_FMU(d / "Crasher.py", dest=d))
    patch_model_description(fmu, True)
    cfg = d / "crash.toml"
    cfg.write_text(
        f'connections = ["crash.y -> lag.u[1]"]\n'
        f"[simulation]\nstop = {STOP}\nstep = {STEP}\n"
        f'[instances.crash]\nfmu = "{fmu.as_posix()}"\n'
        f'[instances.lag]\nfmu = "{fmus["Lag"].as_posix()}"\n'
        f"[instances.lag.parameters]\ntau = [{TAU}, 1.0]\n",
        encoding="utf-8",
    )
    return cfg, fmu


def _sweep(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _lag_final(slope: float, offset: float) -> float:
    """Jacobi: the lag holds the crasher's output at t_k over [t_k, t_k + h] (exact ZOH)."""
    x, a = 0.0, math.exp(-STEP / TAU)
    n = round(STOP / STEP)
    for k in range(n):
        u = offset if k == 0 else slope * k * STEP + offset
        x = u + (x - u) * a
    return x


def test_calibration_sweep_records_failures_and_resumes(tmp_path, client):
    path = _sweep(
        tmp_path / "cal.toml",
        """
[sweep]
kind = "calibration"
[base]
holdout = 0.3
seed = 4
[grid]
poses = [3, 24]          # 3 poses (2 for training) cannot identify the model: a failing run
sigma = [1e-5, 1e-4]
""",
    )
    out = tmp_path / "out"
    spec = load_sweep(path)
    rep = run_sweep(spec, out, client=client, progress=False)
    assert (rep.total, rep.submitted, rep.skipped, rep.ok, rep.failed) == (4, 4, 0, 2, 2)
    for st in rep.statuses:
        run = out / "runs" / st["id"]
        assert (run / "run.json").is_file()
        if st["params"]["poses"] == 3:
            assert st["status"] == "failed" and "UnidentifiableError" in st["error"]
            assert (run / "error.txt").is_file()
            continue
        assert st["status"] == "ok"
        m, sigma = st["metrics"], st["params"]["sigma"]
        # the correct error model leaves the tracker noise: held-out RMS per axis ~ sigma,
        # far below the uncalibrated error (mm)
        assert 0.6 * sigma < m["holdout_rms"] < 2.0 * sigma
        assert m["holdout_rms_before"] > 1e-3
        assert m["n_identified"] == 19  # the LDPSO-BT paper's DH set-up: 19 of 24 identifiable
        assert (run / "kr5_arc_calibrated.toml").is_file()
    assert not list((out / "runs" / ".tmp").iterdir())
    with (out / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["id"] for r in rows] == [r.id for r in spec.runs()]
    assert {r["status"] for r in rows if r["poses"] == "3"} == {"failed"}
    import pyarrow.parquet as pq

    table = pq.read_table(out / "summary.parquet").to_pylist()
    assert [t["holdout_rms"] for t in table] == pytest.approx(
        [float(r["holdout_rms"]) for r in rows], nan_ok=True
    )
    assert [t["status"] for t in table] == [r["status"] for r in rows]
    png = out / "plots" / "holdout_rms_vs_sigma.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # the second invocation runs nothing and leaves every result as it was
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/status.json")}
    again = run_sweep(load_sweep(path), out, client=client, progress=False, plots=False)
    assert (again.submitted, again.skipped, again.failed) == (0, 4, 2)
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/status.json")} == mtimes
    # --retry-failed runs the failed ones again (they fail again: same data, same error)
    retry = run_sweep(
        load_sweep(path), out, client=client, progress=False, retry_failed=True, plots=False
    )
    assert (retry.submitted, retry.ok, retry.failed) == (2, 2, 2)


def test_killed_workers_lose_no_run_and_fmus_are_extracted_once_per_worker(
    tmp_path, client, crash_system
):
    cfg, fmu = crash_system
    markers = tmp_path / "markers"
    markers.mkdir()
    path = _sweep(
        tmp_path / "crash.toml",
        f"""
[sweep]
kind = "cosim"
[base]
config = "{cfg.as_posix()}"
"crash.marker_dir" = "{markers.as_posix()}"
[grid]
"crash.slope" = [1.0, 2.0]
"crash.offset" = [0.0, 0.5]
[metrics]
y_end = {{ of = "crash.y", stat = "final" }}
lag_end = {{ of = "lag.y[1]", stat = "final" }}
""",
    )
    rep = run_sweep(load_sweep(path), tmp_path / "out", client=client, progress=False)
    assert (rep.total, rep.ok, rep.failed) == (4, 4, 0)
    for st in rep.statuses:
        slope, offset = st["params"]["crash.slope"], st["params"]["crash.offset"]
        marker = markers / f"crash_{slope!r}_{offset!r}"
        # every run killed the worker of its first attempt and finished on another process
        assert int(marker.read_text()) != st["worker"]["pid"]
        assert st["metrics"]["y_end"] == pytest.approx(slope * STOP + offset, abs=1e-12)
        assert st["metrics"]["lag_end"] == pytest.approx(_lag_final(slope, offset), rel=1e-12)
        assert (tmp_path / "out" / "runs" / st["id"] / "results.csv").is_file()

    # a run that kills every worker it lands on ends as failed, and the sweep still finishes
    path3 = _sweep(
        tmp_path / "deadly.toml",
        f"""
[sweep]
kind = "cosim"
[base]
config = "{cfg.as_posix()}"
"crash.marker_dir" = "{markers.as_posix()}"
"crash.always" = true
"crash.slope" = 9.0
[grid]
"crash.offset" = [0.0]
""",
    )
    deadly = run_sweep(
        load_sweep(path3), tmp_path / "out3", client=client, progress=False, plots=False
    )
    (st,) = deadly.statuses
    assert st["status"] == "failed" and "KilledWorker" in st["error"]
    assert (tmp_path / "out3" / "runs" / st["id"] / "status.json").is_file()

    # restarted workers got the FMU cache plugin too: the FMU is extracted in each of them
    assert all(str(fmu) in dirs for dirs in client.run(worker_fmu_dirs).values())
    # without crashes: runs on the same worker use the same extraction directory
    path2 = _sweep(
        tmp_path / "calm.toml",
        f"""
[sweep]
kind = "cosim"
[base]
config = "{cfg.as_posix()}"
[grid]
"crash.slope" = [3.0, 4.0, 5.0, 6.0]
[metrics]
y_end = {{ of = "crash.y", stat = "final" }}
""",
    )
    calm = run_sweep(
        load_sweep(path2), tmp_path / "out2", client=client, progress=False, plots=False
    )
    assert calm.ok == 4
    by_pid: dict[int, set[str]] = {}
    for st in calm.statuses:
        by_pid.setdefault(st["worker"]["pid"], set()).add(st["info"]["fmu_dirs"]["crash"])
    runs_per_pid = [sum(s["worker"]["pid"] == pid for s in calm.statuses) for pid in by_pid]
    assert len(by_pid) <= 2 and max(runs_per_pid) >= 2  # 4 runs on at most 2 processes
    assert all(len(dirs) == 1 for dirs in by_pid.values())


def test_hri_sweep_learns_the_lqr_impedance_of_each_human(tmp_path, client):
    import control

    from controllers.ioic import AxisParameters, impedance_from_gain

    path = _sweep(
        tmp_path / "hri.toml",
        """
[sweep]
kind = "hri"
[base]
stop_time = 6.0
[grid]
K_c = [300.0, 500.0]
""",
    )
    rep = run_sweep(load_sweep(path), tmp_path / "out", client=client, progress=False)
    assert rep.ok == 2, [s.get("error") for s in rep.statuses]
    K_d = []
    for st in rep.statuses:
        ax = AxisParameters(K_c=st["params"]["K_c"])
        A, B = ax.matrices()
        K, _, _ = control.lqr(A, B, ax.Q, np.array([[ax.R]]))  # the optimum, independently
        M_opt, B_opt, K_opt = (float(np.ravel(v)[0]) for v in impedance_from_gain(K))
        m = st["metrics"]
        assert m["K_d"] == pytest.approx(K_opt, rel=0.15)
        assert m["M_d"] == pytest.approx(M_opt, rel=0.15)
        assert m["lqr_gain_error"] < 0.15
        assert 0 < m["tracking_rms"] < 0.02 and m["peak_force"] > 0
        K_d.append((K_opt, m["K_d"]))
    assert K_d[1][0] > K_d[0][0] and K_d[1][1] > K_d[0][1]  # a stiffer human, a stiffer K_d


def test_cli_sweep_on_its_own_local_cluster_and_on_a_given_scheduler(tmp_path, client, capsys):
    path = _sweep(
        tmp_path / "cli.toml",
        """
[sweep]
kind = "calibration"
[grid]
poses = [16]
[random]
count = 2
seed = 9
[random.parameters]
sigma = { loguniform = [1e-6, 1e-5] }
""",
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--workers", "2", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "2 run(s): 2 run now, 0 already done; 2 ok, 0 failed" in cap.out
    assert "dask: 2 worker(s)" in cap.err and "dashboard" in cap.err
    assert "Traceback" not in cap.err
    addr = client.scheduler.address
    assert main(["sweep", str(path), "--scheduler", addr, "--out", str(out)]) == 0
    assert "0 run now, 2 already done" in capsys.readouterr().out
    assert main(["sweep", str(path), "--scheduler", addr, "--workers", "2"]) == 2
