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
    return Path(out) / "runs"


def run_dir(out: Path, run_id: str) -> Path:
    return runs_dir(out) / run_id


def read_status(out: Path, run_id: str) -> dict[str, Any] | None:
    """The status of a finished run, or None if it has not finished (no directory)."""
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
    # NaN/inf are kept as JSON's common extension (read back by json.loads)
    path.write_text(json.dumps(data, indent=2, default=_json_default) + "\n", encoding="utf-8")


def new_temp_dir(out: Path, run_id: str) -> Path:
    tmp = runs_dir(out) / ".tmp" / f"{run_id}-{uuid.uuid4().hex[:12]}"
    tmp.mkdir(parents=True)
    return tmp


def commit(tmp: Path, out: Path, run_id: str) -> bool:
    """Rename ``tmp`` to ``runs/<id>`` atomically. False (and ``tmp`` removed) if another
    attempt of the same run got there first."""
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
    """Remove runs left half-written by an earlier, interrupted sweep."""
    shutil.rmtree(runs_dir(out) / ".tmp", ignore_errors=True)


def discard(out: Path, run_id: str) -> None:
    """Remove a finished run (``--retry-failed``): renamed away first, so it vanishes at once."""
    final = run_dir(out, run_id)
    if final.is_dir():
        trash = runs_dir(out) / ".tmp" / f"discard-{run_id}-{uuid.uuid4().hex[:8]}"
        trash.parent.mkdir(parents=True, exist_ok=True)
        os.replace(final, trash)
        shutil.rmtree(trash, ignore_errors=True)


def write_failed_status(out: Path, run: dict[str, Any], error: str) -> dict[str, Any]:
    """Record a run that could not be run at all (e.g. it killed every worker it ran on)."""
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
    """Columns and rows: id, index, status, the swept parameters, every metric (wall time
    among them), worker pid, error (metrics a run does not have are NaN)."""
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
    """Write ``summary.csv`` (and ``summary.parquet`` if pyarrow is importable)."""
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
