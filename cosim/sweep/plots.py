"""PNG plots of a sweep: every metric against every swept parameter (successful runs only).

One file per (metric, parameter): ``plots/<metric>_vs_<parameter>.png``. A numeric parameter is
the x axis; a non-numeric one (a string, a list) is placed at equally spaced ticks labelled with
its values. When another swept parameter takes at most 8 values, the points are grouped by it
(one colour each, a line through the mean at each x), so grid sweeps read as families of
curves and replicates (random seeds) as scatter around them. Log x axis for a positive
parameter spanning a decade or more.
"""

from __future__ import annotations

import json
import math
import re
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


def _means(pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Mean y at each distinct x, in x order (the line through replicated runs)."""
    by_x: dict[float, list[float]] = {}
    for x, y in pts:
        by_x.setdefault(x, []).append(y)
    return [(x, sum(v) / len(v)) for x, v in sorted(by_x.items())]


def plot_metrics(folder: Path, statuses: list[dict[str, Any]], swept: list[str]) -> list[Path]:
    """Write the plots into ``folder``; returns the files written."""
    ok = [s for s in statuses if s.get("status") == "ok"]
    if not ok or not swept:
        return []
    require_extra("plots", "matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics: list[str] = []
    for s in ok:
        metrics += [k for k in s["metrics"] if k not in metrics]
    folder.mkdir(parents=True, exist_ok=True)
    written = []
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
        for metric in metrics:
            fig, ax = plt.subplots(figsize=(6.4, 4.2))
            series: dict[str, list[tuple[float, float]]] = {}
            for s, x in zip(ok, xs, strict=True):
                y = s["metrics"].get(metric)
                if y is None or (isinstance(y, float) and math.isnan(y)):
                    continue
                xv = float(x) if numeric else float(ticks.index(_label(x)))
                key = _label(s["params"][group]) if group else ""
                series.setdefault(key, []).append((xv, float(y)))
            if not series:
                plt.close(fig)
                continue
            for k, (key, pts) in enumerate(sorted(series.items())):
                color = f"C{k % 10}"
                ax.plot(
                    [p[0] for p in pts],
                    [p[1] for p in pts],
                    "o",
                    color=color,
                    ms=4,
                    alpha=0.6,
                    label=f"{group} = {key}" if group else None,
                )
                means = _means(pts)
                if len(means) > 1:
                    ax.plot(*zip(*means, strict=True), "-", color=color, lw=1.2)
            if numeric and min(xs) > 0 and max(xs) >= 10 * min(xs):
                ax.set_xscale("log")
            if ticks:
                ax.set_xticks(range(len(ticks)), ticks, rotation=20, fontsize="small")
            ax.set_xlabel(param)
            ax.set_ylabel(metric)
            ax.set_title(f"{metric} vs {param} ({sum(map(len, series.values()))} runs)")
            ax.grid(True, alpha=0.3)
            if group:
                ax.legend(fontsize="small")
            fig.tight_layout()
            path = folder / f"{_safe(metric)}_vs_{_safe(param)}.png"
            fig.savefig(path, dpi=90)
            plt.close(fig)
            written.append(path)
    return written
