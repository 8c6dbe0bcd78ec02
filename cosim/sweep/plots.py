"""PNG plots of a sweep: every metric against every swept parameter (successful runs only).

One file per (metric, parameter): ``plots/<metric>_vs_<parameter>.png``. A numeric parameter is
the x axis; a non-numeric one (a string, a list) is placed at equally spaced ticks labelled with
its values. When another swept parameter takes at most 8 values, the points are grouped by it
(one colour each, a line through the mean at each x), so grid sweeps read as families of
curves and replicates (random seeds) as scatter around them. Log x axis for a positive
parameter spanning a decade or more.

:func:`panels` works out what each plot shows (no matplotlib needed); :func:`plot_metrics`
draws them.

Examples
--------
A 2 x 2 grid of a stiffness and a seed: the plot against ``K_c`` has one series per seed, the
plot against ``seed`` one per stiffness; a failed run is left out, and ``K_c`` spanning a decade
gets a log axis.

>>> statuses = [
...     {"status": "ok", "params": {"K_c": k, "seed": s}, "metrics": {"peak_force": k / 100 + s}}
...     for k in (100, 1000) for s in (0, 1)
... ] + [{"status": "failed", "params": {"K_c": 500, "seed": 0}, "metrics": {}}]
>>> first = panels(statuses, ["K_c", "seed"])[0]
>>> first.file, first.group, first.log_x
('peak_force_vs_K_c.png', 'seed', True)
>>> first.series
{'0': [(100.0, 1.0), (1000.0, 10.0)], '1': [(100.0, 2.0), (1000.0, 11.0)]}
>>> means([(1.0, 2.0), (1.0, 4.0), (0.0, 1.0)])
[(0.0, 1.0), (1.0, 3.0)]
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plant.extras import require_extra

MAX_GROUPS = 8


def _numeric(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _label(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def means(pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The mean y at each distinct x: the line through replicated runs.

    Parameters
    ----------
    pts : list of tuple of float
        ``(x, y)`` points, in any order.

    Returns
    -------
    list of tuple of float
        ``(x, mean of the y at x)``, in increasing x.
    """
    by_x: dict[float, list[float]] = {}
    for x, y in pts:
        by_x.setdefault(x, []).append(y)
    return [(x, sum(v) / len(v)) for x, v in sorted(by_x.items())]


@dataclass
class Panel:
    """What one plot shows: one metric against one swept parameter.

    Parameters
    ----------
    metric : str
        The metric (y axis), in its own unit.
    param : str
        The swept parameter (x axis).
    group : str or None, optional
        The other swept parameter whose values make the series (one colour each); None: one
        series.
    series : dict of str to list, optional
        Group value (its label; ``""`` without a group) -> ``(x, y)`` points, runs in sweep
        order; a run without the metric, or with NaN, is left out.
    ticks : list of str, optional
        The labels of a non-numeric parameter, whose values are placed at x = 0, 1, ...; empty
        for a numeric one.
    log_x : bool, optional
        A log x axis: a positive numeric parameter spanning a decade or more.
    """

    metric: str
    param: str
    group: str | None = None
    series: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    ticks: list[str] = field(default_factory=list)
    log_x: bool = False

    @property
    def file(self) -> str:
        """The PNG's file name.

        Returns
        -------
        str
            ``<metric>_vs_<param>.png``, other characters than letters, digits, ``_.-``
            replaced by ``_``.
        """
        return f"{_safe(self.metric)}_vs_{_safe(self.param)}.png"

    @property
    def runs(self) -> int:
        """How many runs the plot shows.

        Returns
        -------
        int
            The number of points over every series.
        """
        return sum(map(len, self.series.values()))


def panels(statuses: list[dict[str, Any]], swept: list[str]) -> list[Panel]:
    """Every plot of a sweep: each metric against each swept parameter (successful runs).

    Parameters
    ----------
    statuses : list of dict
        Every run's status (``status``, ``params``, ``metrics``), in sweep order.
    swept : list of str
        The swept parameters.

    Returns
    -------
    list of Panel
        Parameter by parameter, metrics in order of first appearance; a metric that no
        successful run has a value of has no panel. Empty when no run succeeded or nothing
        is swept.
    """
    ok = [s for s in statuses if s.get("status") == "ok"]
    if not ok or not swept:
        return []
    metrics: list[str] = []
    for s in ok:
        metrics += [k for k in s["metrics"] if k not in metrics]
    found = []
    for param in swept:
        xs = [s["params"][param] for s in ok]
        numeric = all(_numeric(x) for x in xs)
        ticks = sorted({_label(x) for x in xs}) if not numeric else []
        others = [
            q
            for q in swept
            if q != param and len({_label(s["params"][q]) for s in ok}) <= MAX_GROUPS
        ]
        group = others[0] if others else None
        log_x = numeric and min(xs) > 0 and max(xs) >= 10 * min(xs)
        for metric in metrics:
            series: dict[str, list[tuple[float, float]]] = {}
            for s, x in zip(ok, xs, strict=True):
                y = s["metrics"].get(metric)
                if y is None or (isinstance(y, float) and math.isnan(y)):
                    continue
                xv = float(x) if numeric else float(ticks.index(_label(x)))
                key = _label(s["params"][group]) if group else ""
                series.setdefault(key, []).append((xv, float(y)))
            if series:
                found.append(Panel(metric, param, group, series, ticks, bool(log_x)))
    return found


def plot_metrics(folder: Path, statuses: list[dict[str, Any]], swept: list[str]) -> list[Path]:
    """Draw every :func:`panels` plot as a PNG into ``folder``.

    Parameters
    ----------
    folder : Path
        Where the PNGs go (created when there is something to plot).
    statuses : list of dict
        Every run's status, in sweep order.
    swept : list of str
        The swept parameters.

    Returns
    -------
    list of Path
        The files written, ``<metric>_vs_<parameter>.png``.

    Raises
    ------
    plant.extras.MissingExtraError
        When there is something to plot and matplotlib (``robocosim[plots]``) is missing.
    """
    todo = panels(statuses, swept)
    if not todo:
        return []
    require_extra("plots", "matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for panel in todo:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for k, (key, pts) in enumerate(sorted(panel.series.items())):
            color = f"C{k % 10}"
            ax.plot(
                [p[0] for p in pts],
                [p[1] for p in pts],
                "o",
                color=color,
                ms=4,
                alpha=0.6,
                label=f"{panel.group} = {key}" if panel.group else None,
            )
            line = means(pts)
            if len(line) > 1:
                ax.plot(*zip(*line, strict=True), "-", color=color, lw=1.2)
        if panel.log_x:
            ax.set_xscale("log")
        if panel.ticks:
            ax.set_xticks(range(len(panel.ticks)), panel.ticks, rotation=20, fontsize="small")
        ax.set_xlabel(panel.param)
        ax.set_ylabel(panel.metric)
        ax.set_title(f"{panel.metric} vs {panel.param} ({panel.runs} runs)")
        ax.grid(True, alpha=0.3)
        if panel.group:
            ax.legend(fontsize="small")
        fig.tight_layout()
        path = folder / panel.file
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written
