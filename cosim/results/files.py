"""Writing a run's results: CSV (header with units), .npz, a JSON summary and PNG plots.

CSV: the first column is ``time [s]``; the others are ``inst.var [unit]`` (``inst.var`` when the
FMU gives no unit), one row per output point. Real numbers are written in their shortest
round-trip form (Python's ``repr``: ``0.1``, ``1e-05``), so reading them back gives the same
doubles; Integer and Enumeration values as integers, Boolean as ``0``/``1``, String as text
(quoted by the ``csv`` module's rules when needed).
NPZ: arrays ``time`` (s), ``data`` (samples x variables, float64; String columns NaN),
``names``, ``units``, ``types`` (FMI type per column) and, when there are String columns,
``text`` (samples x String columns) with ``text_columns`` (their column indices).
Summary JSON: status, error, who ended the run early (``terminated_by``), algorithm, times,
macro and FMU steps (loop iterations included), wall time (s) and the real-time factor
(simulated / wall time).
Summary JSON also lists ``files`` (every file written before it, relative to the output
folder).

Every file is written under a temporary name and renamed into place, the summary last
(:mod:`cosim.results.outdir`), so a reader never sees a half-written file under its final name.

Examples
--------
A mock clock whose output is ``t + h`` at the end of each step, run for three 0.1 s steps and
written into a temporary folder. The time column comes from the master's integer counter
(``0.3`` exactly), the clock's own sum ``0.2 + 0.1`` is ``0.30000000000000004``, and both read
back bit for bit:

>>> import json, tempfile
>>> from pathlib import Path
>>> from cosim.engine.master import run
>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.results import read_csv, write_results
>>> parts = {"clock": MockComponent("Clock", outputs={"t": 0.0}, units={"t": "s"},
...                                 step=lambda t, h, v: v.update(t=t + h))}
>>> system = mock_system(parts, [], stop=0.3, step=0.1)
>>> result = run(system, parts)
>>> with tempfile.TemporaryDirectory() as tmp:
...     files = write_results(result, system.config, Path(tmp))
...     print(files["csv"].read_text(), end="")
...     names, units, times, data = read_csv(files["csv"])
...     summary = json.loads(files["summary"].read_text())
time [s],clock.t [s]
0.0,0.0
0.1,0.1
0.2,0.2
0.3,0.30000000000000004
>>> names, units, bool(times[-1] == 0.3), bool(data[-1, 0] == 0.2 + 0.1)
(['clock.t'], ['s'], True, True)
>>> summary["status"], summary["files"], summary["macro_steps"]
('ok', ['results.csv', 'results.npz'], 3)
"""

from __future__ import annotations

import contextlib
import csv
from pathlib import Path
from typing import Any

import numpy as np

from cosim.fmi.names import split_header
from cosim.results.outdir import atomic_path, inside, write_json
from plant.extras import require_extra


def _header(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _column_text(values: np.ndarray, typ: str) -> list[str]:
    if typ not in ("Real", "Float64", "Float32"):
        return [str(v) for v in values.astype(np.int64).tolist()]
    return [repr(v) for v in values.tolist()]


def write_csv(
    path: Path,
    names: list[str],
    units: list[str],
    times: np.ndarray,
    data: np.ndarray,
    types: list[str] | None = None,
    text: dict[int, list[str]] | None = None,
) -> None:
    """Write ``time`` and the recorded columns to ``path`` (formats: module docstring).

    Parameters
    ----------
    path : Path
        The CSV file (written directly: :func:`write_results` passes a temporary name).
    names : list of str
        Column names, ``"inst.var"``.
    units : list of str
        Their units ("" for none: the header is then the bare name).
    times : numpy.ndarray
        Sample times [s], shape (n,).
    data : numpy.ndarray
        Values, shape (n, len(names)).
    types : list of str, optional
        Each column's FMI type; None (default) treats all as Real.
    text : dict of int to list of str, optional
        The cells of String columns by column index.
    """
    types = types or ["Real"] * len(names)
    text = text or {}
    head = [_header("time", "s")] + [_header(n, u) for n, u in zip(names, units, strict=True)]
    cols = [_column_text(np.asarray(times, dtype=float), "Real")]
    for j, typ in enumerate(types):
        exact = typ in ("String", "Binary") or j in text
        cols.append(list(text.get(j, [])) if exact else _column_text(data[:, j], typ))
    with Path(path).open("w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(head)
        w.writerows(zip(*cols, strict=True))


def read_csv(path: Path) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """Read a results CSV back: (names, units, times, data) without the time column.

    Columns that are not numbers (String) come back as NaN; :func:`read_csv_text` has them.

    Parameters
    ----------
    path : Path
        A CSV with a header row, the time in the first column.

    Returns
    -------
    names : list of str
        Column names without units.
    units : list of str
        Units from the headers' brackets ("" where none).
    times : numpy.ndarray
        The first column [s], shape (n,).
    data : numpy.ndarray
        The other columns, shape (n, len(names)).

    Raises
    ------
    ValueError
        When the file is empty, a row has the wrong number of fields, or a time is not a
        number; the message names the file (and the line).
    """
    names, units, times, data, _ = read_csv_text(path)
    return names, units, times, data


def read_csv_text(path: Path) -> tuple[list[str], list[str], np.ndarray, np.ndarray, dict]:
    """(names, units, times, data, text): ``text[j]`` are the cells of non-numeric column j.

    Parameters
    ----------
    path : Path
        A CSV with a header row, the time in the first column.

    Returns
    -------
    names : list of str
        Column names without units.
    units : list of str
        Units from the headers' brackets ("" where none).
    times : numpy.ndarray
        The first column [s], shape (n,).
    data : numpy.ndarray
        The other columns, shape (n, len(names)); NaN in non-numeric columns.
    text : dict of int to list of str
        The cells of each non-numeric column, by its index in ``names``.

    Raises
    ------
    ValueError
        When the file is empty, a row has the wrong number of fields, or a time is not a
        number; the message names the file (and the line).
    """
    path = Path(path)
    with path.open(encoding="utf-8", newline="") as f:
        rows = [r for r in csv.reader(f) if r]
    if not rows:
        raise ValueError(f"{path.name}: empty file")
    parsed = [split_header(h) for h in rows[0]]
    body = rows[1:]
    width = len(parsed)
    for j, r in enumerate(body):
        if len(r) != width:
            raise ValueError(f"{path.name}: line {j + 2} has {len(r)} fields, expected {width}")
    table = np.full((len(body), width), np.nan)
    text: dict[int, list[str]] = {}
    for c in range(width):
        cells = [r[c] for r in body]
        try:
            table[:, c] = [float(x) for x in cells] if cells else []
        except ValueError:
            if c == 0:
                raise ValueError(f"{path.name}: the time column has a non-number") from None
            text[c - 1] = cells
    names = [n for n, _ in parsed[1:]]
    units = [u or "" for _, u in parsed[1:]]
    return names, units, table[:, 0], table[:, 1:], text


def write_npz(
    path: Path,
    names: list[str],
    units: list[str],
    times: np.ndarray,
    data: np.ndarray,
    types: list[str] | None = None,
    text: dict[int, list[str]] | None = None,
) -> None:
    """Write the arrays of the module docstring's NPZ format to ``path`` (``numpy.savez``).

    Parameters
    ----------
    path : Path
        The ``.npz`` file.
    names : list of str
        Column names, ``"inst.var"``.
    units : list of str
        Their units ("" for none).
    times : numpy.ndarray
        Sample times [s], shape (n,).
    data : numpy.ndarray
        Values, shape (n, len(names)), float64 (String columns NaN).
    types : list of str, optional
        Each column's FMI type; None (default) writes Real for all.
    text : dict of int to list of str, optional
        The cells of String columns by column index (written as ``text`` and
        ``text_columns``).
    """
    extra = {}
    if text:
        cols = sorted(text)
        extra["text"] = np.array([text[c] for c in cols], dtype=str).T.reshape(len(times), -1)
        extra["text_columns"] = np.array(cols, dtype=int)
    np.savez(
        path,
        time=times,
        data=data,
        names=np.array(names),
        units=np.array(units),
        types=np.array(types or ["Real"] * len(names)),
        **extra,
    )


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    """Write the summary JSON atomically (:func:`cosim.results.outdir.write_json`).

    Parameters
    ----------
    path : Path
        The JSON file (``summary.json``).
    summary : dict
        The run summary with ``warnings``, ``results`` and ``files`` added.
    """
    write_json(path, summary)


def write_plots(
    out_dir: Path,
    plots: list,
    names: list[str],
    units: list[str],
    times: np.ndarray,
    data: np.ndarray,
    types: list[str] | None = None,
) -> list[Path]:
    """One PNG per ``[[plots]]`` entry; a vector name plots all its elements.

    Integer, Enumeration and Boolean signals are drawn as steps (held until the next sample);
    String columns and columns without a finite value are left out.

    Parameters
    ----------
    out_dir : Path
        The output folder; each plot's file is relative to it.
    plots : list of PlotConfig
        The ``[[plots]]`` entries.
    names : list of str
        Column names.
    units : list of str
        Their units.
    times : numpy.ndarray
        Sample times [s], shape (n,).
    data : numpy.ndarray
        Values, shape (n, len(names)).
    types : list of str, optional
        Each column's FMI type; None draws every signal as a line.

    Returns
    -------
    written : list of Path
        The PNG files, in the order of ``plots``.

    Raises
    ------
    MissingExtraError
        When matplotlib (the ``plots`` extra) is not installed; the message says what to
        install.
    """
    require_extra("plots", "matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    numeric = np.isfinite(data).any(axis=0) if data.size else np.zeros(len(names), bool)
    for plot in plots:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for ref in plot.y:
            cols = [
                j
                for j, n in enumerate(names)
                if (n == ref or (n.startswith(ref + "[") and n.endswith("]"))) and numeric[j]
            ]
            for j in cols:  # Integer, Enumeration and Boolean values are drawn as steps
                step = types is not None and types[j] not in ("Real", "Float64", "Float32")
                ax.plot(
                    times, data[:, j], label=names[j], drawstyle="steps-post" if step else "default"
                )
        ax.set_xlabel("time [s]")
        ax.set_ylabel(plot.ylabel)
        ax.set_title(plot.title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        fig.tight_layout()
        target = inside(out_dir, plot.file)
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            with atomic_path(target) as tmp:
                fig.savefig(tmp, dpi=100, format="png")
        finally:
            plt.close(fig)
        written.append(target)
    return written


def write_results(result: Any, config: Any, out_dir: Path) -> dict[str, Path]:
    """Write CSV, NPZ, plots and then the summary JSON of ``result`` (a RunResult) under
    ``out_dir``, each atomically.

    Called also after a failed run: the rows recorded up to the failure are written. When a
    data file cannot be written (disk full, ...), the summary records ``"status": "failed"``
    with the reason, and the OSError is raised.

    Parameters
    ----------
    result : RunResult
        The run's result (:class:`cosim.engine.master.RunResult`).
    config : Config
        The config: ``outputs.file`` names the CSV (the NPZ beside it), ``plots`` the PNGs.
    out_dir : Path
        The output folder (created if missing).

    Returns
    -------
    files : dict of str to Path
        ``"csv"``, ``"npz"``, ``"plot0"``, ``"plot1"``, ... and ``"summary"``.

    Raises
    ------
    OSError
        When a data file cannot be written (after the summary has recorded it).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    types, text = getattr(result, "types", None), getattr(result, "text", None)
    csv = inside(out_dir, config.outputs.file)
    npz = csv.with_suffix(".npz")
    summary = out_dir / "summary.json"
    files = {"csv": csv, "npz": npz}
    info = {**result.summary, "warnings": result.warnings, "results": csv.name}
    try:
        csv.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(csv) as tmp:
            write_csv(tmp, result.names, result.units, result.times, result.data, types, text)
        with atomic_path(npz) as tmp:
            write_npz(tmp, result.names, result.units, result.times, result.data, types, text)
        if config.plots and len(result.times):
            for k, p in enumerate(
                write_plots(
                    out_dir,
                    config.plots,
                    result.names,
                    result.units,
                    result.times,
                    result.data,
                    types,
                )
            ):
                files[f"plot{k}"] = p
    except OSError as e:
        info.update(status="failed", error=f"cannot write the results: {e}")
        info["files"] = [_rel(p, out_dir) for p in files.values() if p.is_file()]
        with contextlib.suppress(OSError):
            write_summary(summary, info)
        raise
    info["files"] = [_rel(p, out_dir) for p in files.values()]
    write_summary(summary, info)
    files["summary"] = summary
    return files


def _rel(p: Path, out_dir: Path) -> str:
    return p.relative_to(out_dir).as_posix()


def results_written(rows: int, final_time: float | None, files: dict[str, Path]) -> str:
    """The line saying what a failed run left: its rows up to a time, or none.

    Parameters
    ----------
    rows : int
        Result rows written.
    final_time : float or None
        The time the run reached [s].
    files : dict of str to Path
        What :func:`cosim.results.write_results` wrote (``"csv"``).

    Returns
    -------
    line : str
        For example ``"results up to t = 0.5 s written to out/results.csv"``.
    """
    if not rows:
        return f"no result rows (the failure came first); summary in {files['csv'].parent}"
    return f"results up to t = {final_time} s written to {files['csv']}"
