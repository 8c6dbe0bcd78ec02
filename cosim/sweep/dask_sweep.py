"""Parameter sweeps and Monte Carlo on Dask: many co-simulations, HRI runs or calibrations.

``run_sweep(spec, out)`` runs every run of a :class:`cosim.sweep.spec.SweepSpec` on a Dask
cluster: a ``distributed.LocalCluster`` of ``workers`` processes (one thread each) by default,
or the cluster at ``scheduler`` (``distributed.Client(address)``); ``client=`` reuses a client.

- One Dask task per run, keyed by the run id. The task (:func:`execute`) first looks for a
  finished ``runs/<id>``; otherwise it runs into a temporary directory and renames it into place
  (:mod:`cosim.sweep.store`), so each run is written once, completely, or not at all.
- Resumable: runs whose directory exists are not submitted again (failed ones neither, unless
  ``retry_failed``). A run that fails is recorded (status "failed", the error) and the sweep
  goes on. A worker that dies mid-run: the scheduler gives its task to another worker (up to
  ``allowed_failures`` deaths per task for a local cluster, the scheduler's
  ``distributed.scheduler.allowed-failures`` otherwise); a run that kills every worker it
  lands on is recorded as failed with the KilledWorker error.
- FMUs are extracted once per worker process: :class:`FmuCache` (a ``WorkerPlugin``) extracts
  the base config's FMUs into the per-process cache of :func:`cosim.fmi.loader.extracted` when
  a worker starts, and every run on that worker uses that extraction.
- The output directory must be visible at the same path to the client and every worker (a
  local disk for a LocalCluster, a shared filesystem for a cluster).

Then ``summary.csv`` (and ``summary.parquet`` with pyarrow) and one PNG per metric and swept
parameter are written from every run's ``status.json``.

Examples
--------
The progress bar counts the statuses it is given (the rate depends on the machine):

>>> import io
>>> stream = io.StringIO()
>>> bar = Progress(2, stream=stream, enabled=True)
>>> bar.update({"status": "ok"})
>>> bar.update({"status": "failed"})
>>> print(stream.getvalue().split("\\r")[-1])
[##############################] 2/2 runs, 1 failed, ... runs/s
>>> report = SweepReport(Path("out"), total=2, submitted=2, skipped=0,
...                      statuses=[{"status": "ok"}, {"status": "failed"}])
>>> report.ok, report.failed
(1, 1)
"""

from __future__ import annotations

import hashlib
import os
import shutil
import socket
import sys
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from cosim.sweep import store
from cosim.sweep.spec import RunSpec, SweepSpec
from plant.extras import require_extra

ALLOWED_FAILURES = 6
LOST_WORKER_TIMEOUT = "600s"  # how long a local cluster waits for a killed worker to come back


# ---- the task, on a worker ---------------------------------------------------------------------
def execute(run: dict[str, Any], out: str) -> dict[str, Any]:
    """Run one sweep run on this worker and record it under ``out/runs/<id>`` (the Dask task).

    A run already finished (its directory exists) is not run again. The run is written into a
    temporary directory and renamed into place (:func:`cosim.sweep.store.commit`); when
    another attempt got there first, that attempt's status stands.

    Parameters
    ----------
    run : dict
        The resolved run (:meth:`cosim.sweep.spec.RunSpec.to_dict`).
    out : str
        The sweep's output directory, at the same path on the client and every worker.

    Returns
    -------
    dict
        The run's status: ``status`` "ok" or "failed", ``error`` (None or ``"Type: message"``;
        the traceback goes to ``error.txt``), ``metrics`` (``wall_time_s`` [s] among them),
        ``info``, ``wall_time_s`` [s], ``finished_at`` [s since the epoch], ``worker`` (pid,
        host). A failing run is a status, not an exception.
    """
    from cosim.sweep.runs import RUNNERS

    out_dir = Path(out)
    done = store.read_status(out_dir, run["id"])
    if done is not None:
        return done
    tmp = store.new_temp_dir(out_dir, run["id"])
    store.write_json(tmp / "run.json", run)
    t0 = time.perf_counter()
    status: dict[str, Any] = {"id": run["id"], "index": run["index"], "params": run["params"]}
    try:
        metrics, info = RUNNERS[run["kind"]](run, tmp)
        status.update(status="ok", error=None, metrics=metrics, info=info)
    except Exception as e:  # any failure of the run itself is its result
        status.update(status="failed", error=f"{type(e).__name__}: {e}", metrics={}, info={})
        (tmp / "error.txt").write_text(traceback.format_exc(), encoding="utf-8")
    status["wall_time_s"] = time.perf_counter() - t0
    status["finished_at"] = time.time()  # s since the epoch
    status["worker"] = {"pid": os.getpid(), "host": socket.gethostname()}
    status["metrics"]["wall_time_s"] = status["wall_time_s"]
    store.write_json(tmp / store.STATUS, status)
    if not store.commit(tmp, out_dir, run["id"]):
        return store.read_status(out_dir, run["id"]) or status
    return status


# ---- worker-local FMU cache --------------------------------------------------------------------
try:
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover - distributed is a dependency
    WorkerPlugin = object  # type: ignore[misc,assignment]


class FmuCache(WorkerPlugin):
    """A Dask worker plugin that extracts the given FMUs once when a worker starts.

    The extraction goes into the per-process cache of :func:`cosim.fmi.loader.extracted`, so
    every run on that worker reuses it; a restarted worker extracts again. The plugin's name
    is derived from the FMU list, so registering the same list twice is one plugin.

    Parameters
    ----------
    fmus : list of str
        Paths of the FMUs (duplicates are dropped; a path that is not a file is skipped).
    """

    def __init__(self, fmus: list[str]):
        self.fmus = sorted(set(fmus))
        digest = hashlib.sha256("\n".join(self.fmus).encode()).hexdigest()[:12]
        self.name = f"robocosim-fmu-cache-{digest}"

    def setup(self, worker: Any) -> None:
        """Extract the FMUs in this worker process (called by Dask when the worker starts).

        Parameters
        ----------
        worker : distributed.Worker
            The worker (unused: the cache is per process).
        """
        from cosim.fmi.loader import extracted

        for f in self.fmus:
            if Path(f).is_file():
                extracted(Path(f))


def worker_fmu_dirs() -> dict[str, str]:
    """The FMU extractions of this process, for tests and diagnostics.

    Returns
    -------
    dict of str to str
        FMU path -> its extraction directory.
    """
    from cosim.engine import execution

    return {k[0]: v for k, v in execution._EXTRACTED.items()}


# ---- progress ----------------------------------------------------------------------------------
class Progress:
    """A one-line progress bar: runs done, failed, runs per second.

    Parameters
    ----------
    total : int
        The number of runs the bar counts up to.
    stream : TextIO, optional
        Where the bar is written (default: stderr).
    enabled : bool, optional
        Draw the bar; None (default): when ``stream`` is a terminal.
    """

    def __init__(self, total: int, stream: TextIO | None = None, enabled: bool | None = None):
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.t0 = time.perf_counter()

    def update(self, status: dict[str, Any]) -> None:
        """Count one finished run and redraw the bar (a newline after the last run).

        Parameters
        ----------
        status : dict
            The run's status; any ``status`` other than "ok" counts as failed.
        """
        self.done += 1
        self.failed += status.get("status") != "ok"
        if not self.enabled:
            return
        width = 30
        fill = int(width * self.done / max(1, self.total))
        rate = self.done / max(1e-9, time.perf_counter() - self.t0)
        self.stream.write(
            f"\r[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} runs, "
            f"{self.failed} failed, {rate:.2f} runs/s"
        )
        if self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


# ---- the sweep, on the client ------------------------------------------------------------------
@dataclass
class SweepReport:
    """What :func:`run_sweep` did.

    Parameters
    ----------
    out : Path
        The output directory, absolute.
    total : int
        The sweep's number of runs.
    submitted : int
        Runs given to the cluster this time.
    skipped : int
        Runs already finished in ``out`` (not run again).
    statuses : list of dict, optional
        Every run's status, in sweep order.
    files : dict of str to Path, optional
        The summary tables written (``"csv"``, ``"parquet"``).
    plots : list of Path, optional
        The PNGs written.
    dashboard : str or None, optional
        The Dask dashboard's address, None when nothing was submitted or there is none.
    wall_time_s : float, optional
        The sweep's wall time [s].
    """

    out: Path
    total: int
    submitted: int
    skipped: int
    statuses: list[dict[str, Any]] = field(default_factory=list)
    files: dict[str, Path] = field(default_factory=dict)
    plots: list[Path] = field(default_factory=list)
    dashboard: str | None = None
    wall_time_s: float = 0.0

    @property
    def ok(self) -> int:
        """The number of successful runs.

        Returns
        -------
        int
            Statuses with ``status`` "ok".
        """
        return sum(s["status"] == "ok" for s in self.statuses)

    @property
    def failed(self) -> int:
        """The number of failed runs.

        Returns
        -------
        int
            Statuses with any other ``status`` (a run that recorded no result among them).
        """
        return sum(s["status"] != "ok" for s in self.statuses)


def preflight(spec: SweepSpec) -> list[str]:
    """Check on the client what can be checked before any run.

    For co-simulations: the first run's config against its FMUs, and that each metric's
    variables are recorded; the other kinds have nothing to check here.

    Parameters
    ----------
    spec : cosim.sweep.spec.SweepSpec
        The sweep.

    Returns
    -------
    list of str
        The co-simulation's FMU paths, sorted (for :class:`FmuCache`); empty for other kinds.

    Raises
    ------
    cosim.common.problems.ConfigError
        Naming the config and key when it does not fit its FMUs, or the sweep file and
        ``metrics.<name>.of`` when a metric's variable is not recorded.
    """
    if spec.kind != "cosim":
        return []
    from cosim.common.problems import Problems
    from cosim.sweep.runs import load_cosim_system, signal

    runs = spec.runs()
    system = load_cosim_system(runs[0].to_dict())
    recorded = [f"{system.names[i]}.{port.name}" for i, port in system.recorded]
    p = Problems(spec.path.name)
    import numpy as np

    empty = np.zeros((0, len(recorded)))
    for m in spec.metrics:
        for ref in m.of:
            if signal(recorded, empty, ref) is None:
                p.error(
                    f"metrics.{m.name}.of",
                    f"'{ref}' is not recorded by the config "
                    f"{spec.config_path.name} (outputs.variables)",
                )
    p.raise_if_errors()
    return sorted({str(r.config.fmu) for r in system.instances})


def _local_cluster(workers: int, dashboard_address: str | None):
    require_extra("sweep", "dask", "distributed")
    import dask
    from distributed import LocalCluster

    # Read by the cluster whenever a worker dies, so it is set for the process, not just here:
    # a nanny whose worker is not back within this timeout is closed for good, and a sweep
    # whose runs kill workers again and again would be left with no workers and hang.
    dask.config.set({"distributed.deploy.lost-worker-timeout": LOST_WORKER_TIMEOUT})
    with (
        dask.config.set(
            {
                "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                "distributed.scheduler.worker-saturation": 1.0,
            }
        ),
        warnings.catch_warnings(),
    ):
        # a busy dashboard port moves to a free one; the address used is printed
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=dashboard_address,
            silence_logs=50,
        )


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    retry_failed: bool = False,
    progress: Progress | bool | None = None,
    dashboard_address: str | None = ":8787",
    plots: bool = True,
    log: TextIO | None = None,
) -> SweepReport:
    """Run every run of ``spec`` into ``out`` on Dask (see the module docstring).

    Parameters
    ----------
    spec : cosim.sweep.spec.SweepSpec
        The sweep (:func:`cosim.sweep.spec.load_sweep`).
    out : str or Path
        The output directory (layout in :mod:`cosim.sweep.store`); runs finished in it are
        not run again.
    scheduler : str, optional
        Address of a running Dask scheduler, e.g. ``tcp://host:8786``; None (default): a
        ``LocalCluster`` of its own.
    workers : int, optional
        The local cluster's worker processes, one thread each (default: the number of CPUs).
    client : distributed.Client, optional
        A client to use (then ``scheduler`` and ``workers`` are not used, and the client is
        left open).
    retry_failed : bool, optional
        Run the runs recorded as failed again (default: keep them).
    progress : Progress or bool, optional
        A bar to update, True / False to draw one or not; None (default): a bar when stderr
        is a terminal.
    dashboard_address : str or None, optional
        The local cluster's dashboard address (``":8787"``; a busy port moves to a free one),
        None for none.
    plots : bool, optional
        Write the PNGs (default); the summary table is always written.
    log : TextIO, optional
        Receives the cluster's and the dashboard's address (default: stderr).

    Returns
    -------
    SweepReport
        Every run's status, the files written, the counts and the wall time.

    Raises
    ------
    cosim.common.problems.ConfigError
        When :func:`preflight` finds a problem (before any run).
    OSError
        When the scheduler at ``scheduler`` cannot be reached.
    plant.extras.MissingExtraError
        When Dask (``robocosim[sweep]``) is not installed.
    """
    t0 = time.perf_counter()
    log = log or sys.stderr
    out = Path(out).resolve()
    (out / "runs").mkdir(parents=True, exist_ok=True)
    store.clear_temp(out)
    shutil.copyfile(spec.path, out / "sweep.toml")
    fmus = preflight(spec)
    runs: list[RunSpec] = spec.runs()
    todo = []
    for r in runs:
        st = store.read_status(out, r.id)
        if st is not None and retry_failed and st["status"] != "ok":
            store.discard(out, r.id)
            st = None
        if st is None:
            todo.append(r)
    report = SweepReport(out, len(runs), len(todo), len(runs) - len(todo))
    if todo:
        report.dashboard = _submit_all(
            spec, out, todo, fmus, scheduler, workers, client, progress, dashboard_address, log
        )
    report.statuses = [store.read_status(out, r.id) or _missing(r) for r in runs]
    report.files = store.write_summary(out, report.statuses, spec.swept)
    from cosim.sweep.plots import plot_metrics

    if plots:
        report.plots = plot_metrics(out / "plots", report.statuses, spec.swept)
    report.wall_time_s = time.perf_counter() - t0
    return report


def _missing(r: RunSpec) -> dict[str, Any]:
    return {
        "id": r.id,
        "index": r.index,
        "status": "failed",
        "params": r.params,
        "error": "no result was recorded",
        "metrics": {},
    }


def _submit_all(spec, out, todo, fmus, scheduler, workers, client, progress, dash, log):
    require_extra("sweep", "distributed")
    from distributed import Client, as_completed

    cluster = None
    own_client = client is None
    if client is None:
        if scheduler:
            client = Client(scheduler, timeout="10s")
        else:
            cluster = _local_cluster(workers or os.cpu_count() or 1, dash)
            client = Client(cluster)
    try:
        link = _dashboard(client)
        print(
            f"dask: {len(client.scheduler_info()['workers'])} worker(s), "
            f"scheduler {client.scheduler.address}, dashboard {link or 'not available'}",
            file=log,
        )
        if fmus:
            client.register_plugin(FmuCache(fmus))
        bar = (
            progress
            if isinstance(progress, Progress)
            else Progress(len(todo), enabled=progress if isinstance(progress, bool) else None)
        )
        # task keys: the run id and the output directory (two sweeps sharing a cluster and a
        # run but not an output directory must not share the task)
        where = hashlib.sha256(str(out).encode()).hexdigest()[:8]
        futures = {
            client.submit(
                execute,
                r.to_dict(),
                str(out),
                key=f"robocosim-run-{r.id}-{where}",
                pure=False,
                retries=1,
            ): r
            for r in todo
        }
        for fut in as_completed(futures):
            r = futures[fut]
            try:
                status = fut.result()
            except Exception as e:  # KilledWorker, lost connection, ...: record, go on
                status = store.write_failed_status(out, r.to_dict(), f"{type(e).__name__}: {e}")
            bar.update(status)
            fut.release()
        return link
    finally:
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()


def _dashboard(client: Any) -> str | None:
    try:
        return client.dashboard_link
    except Exception:  # no bokeh, or the scheduler serves no dashboard
        return None
