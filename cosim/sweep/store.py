"""The sweep's output directory: one atomic directory per run, and the summary table.

Layout of ``DIR``::

    sweep.toml            copy of the sweep file
    runs/<id>/run.json    the resolved run (kind, swept parameters, all settings)
    runs/<id>/status.json status "ok" / "failed", error, metrics, worker, wall time
    runs/<id>/...         the run's own files (results.csv, calibrated robot, ...)
    runs/.tmp/            runs being written (removed when the sweep starts)
    summary.csv           one row per run of the sweep, in sweep order
    summary.parquet       the same, when pyarrow is importable
    plots/*.png           each metric against each swept parameter

A run is written into ``runs/.tmp/<id>-<random>/`` and then renamed to ``runs/<id>`` with
:func:`os.replace`, which is atomic on one filesystem and fails if ``runs/<id>`` already exists
and is not empty: a run directory is complete or absent, and a second attempt at the same run
(a task retried after its worker died after the rename) can never overwrite or mix with the
first: it is discarded and the existing result stands.

Examples
--------
A run committed twice: the second attempt finds the first one's directory and is discarded.

>>> import tempfile
>>> from pathlib import Path
>>> out = Path(tempfile.mkdtemp())
>>> first = new_temp_dir(out, "r1")
>>> write_json(first / STATUS, {"id": "r1", "index": 0, "status": "ok", "params": {"a": 1},
...                             "metrics": {"m": 0.5}})
>>> commit(first, out, "r1")
True
>>> again = new_temp_dir(out, "r1")
>>> write_json(again / STATUS, {"id": "r1", "status": "failed"})
>>> commit(again, out, "r1"), again.exists(), read_status(out, "r1")["status"]
(False, False, 'ok')
>>> columns, rows = summary_rows([read_status(out, "r1")], ["a"])
>>> columns
['id', 'index', 'status', 'a', 'm', 'worker_pid', 'error']
"""

from __future__ import annotations

import csv
import errno
import json
import math
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

STATUS = "status.json"
FIXED_COLUMNS = ("id", "index", "status")
TAIL_COLUMNS = ("worker_pid", "error")


def runs_dir(out: Path) -> Path:
    """The folder of the run directories.

    Parameters
    ----------
    out : Path
        The sweep's output directory.

    Returns
    -------
    Path
        ``out/runs``.
    """
    return Path(out) / "runs"


def run_dir(out: Path, run_id: str) -> Path:
    """The directory of one finished run.

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    run_id : str
        The run's id (:func:`cosim.sweep.spec.run_id`).

    Returns
    -------
    Path
        ``out/runs/<run_id>``.
    """
    return runs_dir(out) / run_id


def read_status(out: Path, run_id: str) -> dict[str, Any] | None:
    """The status of a finished run.

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    run_id : str
        The run's id.

    Returns
    -------
    dict or None
        The run's ``status.json`` (keys ``id``, ``index``, ``status``, ``params``, ``error``,
        ``metrics``, ...), or None when the run has not finished (no run directory).
    """
    path = run_dir(out, run_id) / STATUS
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None


def _json_default(o: Any) -> Any:
    try:
        import numpy as np

        if isinstance(o, np.generic):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as indented JSON.

    NaN and infinities are written as JSON's common extension (``NaN``, ``Infinity``), which
    :func:`json.loads` reads back; numpy scalars and arrays and paths are converted.

    Parameters
    ----------
    path : Path
        The file to write.
    data : Any
        JSON-serialisable data (numpy values and :class:`~pathlib.Path` included).

    Raises
    ------
    TypeError
        When ``data`` holds a value of another type.
    """
    path.write_text(json.dumps(data, indent=2, default=_json_default) + "\n", encoding="utf-8")


def new_temp_dir(out: Path, run_id: str) -> Path:
    """A new, empty directory for one attempt at a run, under ``runs/.tmp/``.

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    run_id : str
        The run's id; a random suffix keeps two attempts at the same run apart.

    Returns
    -------
    Path
        ``out/runs/.tmp/<run_id>-<random>``, created.
    """
    tmp = runs_dir(out) / ".tmp" / f"{run_id}-{uuid.uuid4().hex[:12]}"
    tmp.mkdir(parents=True)
    return tmp


def commit(tmp: Path, out: Path, run_id: str) -> bool:
    """Rename ``tmp`` to ``runs/<id>`` atomically.

    Parameters
    ----------
    tmp : Path
        The attempt's directory (:func:`new_temp_dir`), complete.
    out : Path
        The sweep's output directory.
    run_id : str
        The run's id.

    Returns
    -------
    bool
        True when ``tmp`` became ``runs/<run_id>``; False when another attempt at the same run
        got there first (then ``tmp`` is removed and the existing result stands).

    Raises
    ------
    OSError
        When the rename fails for another reason (e.g. ``tmp`` on another filesystem).
    """
    final = run_dir(out, run_id)
    try:
        os.replace(tmp, final)
        return True
    except OSError as e:
        if e.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.EISDIR) and final.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
            return False
        raise


def clear_temp(out: Path) -> None:
    """Remove the runs left half-written by an interrupted sweep (``runs/.tmp/``).

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    """
    shutil.rmtree(runs_dir(out) / ".tmp", ignore_errors=True)


def discard(out: Path, run_id: str) -> None:
    """Remove a finished run (``--retry-failed``).

    The run directory is renamed into ``runs/.tmp/`` first, so it vanishes at once and a
    half-deleted run is never seen as finished.

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    run_id : str
        The run's id; a run that has no directory is left alone.
    """
    final = run_dir(out, run_id)
    if final.is_dir():
        trash = runs_dir(out) / ".tmp" / f"discard-{run_id}-{uuid.uuid4().hex[:8]}"
        trash.parent.mkdir(parents=True, exist_ok=True)
        os.replace(final, trash)
        shutil.rmtree(trash, ignore_errors=True)


def write_failed_status(out: Path, run: dict[str, Any], error: str) -> dict[str, Any]:
    """Record a run that could not be run at all (e.g. it killed every worker it ran on).

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    run : dict
        The resolved run (:meth:`cosim.sweep.spec.RunSpec.to_dict`).
    error : str
        Why it failed, e.g. ``"KilledWorker: ..."``.

    Returns
    -------
    dict
        The status recorded: ``status`` "failed", this ``error``, no metrics; or the status of
        an attempt that finished first.
    """
    status = {
        "id": run["id"],
        "index": run["index"],
        "status": "failed",
        "error": error,
        "params": run["params"],
        "metrics": {},
        "wall_time_s": None,
        "worker": None,
    }
    tmp = new_temp_dir(out, run["id"])
    write_json(tmp / "run.json", run)
    write_json(tmp / STATUS, status)
    if not commit(tmp, out, run["id"]):
        return read_status(out, run["id"]) or status
    return status


# ---- the summary table -------------------------------------------------------------------------
def summary_rows(statuses: list[dict[str, Any]], swept: list[str]) -> tuple[list[str], list]:
    """The summary table of a sweep, one row per run.

    Parameters
    ----------
    statuses : list of dict
        Every run's status, in sweep order.
    swept : list of str
        The swept parameters (:attr:`cosim.sweep.spec.SweepSpec.swept`).

    Returns
    -------
    columns : list of str
        ``id``, ``index``, ``status``, the swept parameters, every metric that some run has (in
        order of first appearance; the wall time among them), ``worker_pid``, ``error``.
    rows : list of dict
        Column -> value per run; a metric that a run does not have is NaN, a list parameter
        is its JSON text.
    """
    metric_names: list[str] = []
    for s in statuses:
        for k in s.get("metrics") or {}:
            if k not in metric_names:
                metric_names.append(k)
    columns = [*FIXED_COLUMNS, *swept, *metric_names, *TAIL_COLUMNS]
    rows = []
    for s in statuses:
        m = s.get("metrics") or {}
        worker = s.get("worker") or {}
        row = {"id": s["id"], "index": s["index"], "status": s["status"]}
        row.update({k: _cell(s["params"].get(k)) for k in swept})
        row.update({k: _float(m.get(k)) for k in metric_names})
        row["worker_pid"] = worker.get("pid")
        row["error"] = (s.get("error") or "").strip()
        rows.append(row)
    return columns, rows


def _float(v: Any) -> float:
    return float("nan") if v is None else float(v)


def _cell(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, list) else v


def write_summary(out: Path, statuses: list[dict[str, Any]], swept: list[str]) -> dict[str, Path]:
    """Write ``summary.csv`` (and ``summary.parquet`` if pyarrow is importable).

    Parameters
    ----------
    out : Path
        The sweep's output directory.
    statuses : list of dict
        Every run's status, in sweep order.
    swept : list of str
        The swept parameters.

    Returns
    -------
    dict of str to Path
        ``"csv"`` and, with pyarrow, ``"parquet"`` -> the file written.
    """
    columns, rows = summary_rows(statuses, swept)
    files = {}
    path = Path(out) / "summary.csv"
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for row in rows:
            w.writerow({k: _csv_cell(row[k]) for k in columns})
    files["csv"] = path
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return files
    table = pa.table({k: _arrow_column([r[k] for r in rows]) for k in columns})
    pq.write_table(table, Path(out) / "summary.parquet")
    files["parquet"] = Path(out) / "summary.parquet"
    return files


def _csv_cell(v: Any) -> Any:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return "" if v is None else v


def _arrow_column(values: list[Any]) -> list[Any]:
    """Columns of mixed Python types (a parameter that is sometimes a string) as strings."""
    kinds = {type(v) for v in values if v is not None}
    if len(kinds) > 1 and not kinds <= {int, float}:
        return [None if v is None else str(v) for v in values]
    if kinds == {int, float}:
        return [None if v is None else float(v) for v in values]
    return values
