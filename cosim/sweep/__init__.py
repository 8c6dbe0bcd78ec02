"""Parameter sweeps and Monte Carlo studies on Dask: many co-simulations, HRI runs or calibrations.

A sweep file (``docs/sweeps.md``) names a run kind, a base run, a grid and/or seeded random
samples of parameters; :func:`load_sweep` reads and checks it, :func:`run_sweep` runs every run
on a Dask cluster into an output directory, resumably, and writes the summary table and plots.
``robocosim sweep`` is the command line of the same (:mod:`cosim.sweep.cli`).

The package, one job a module:

- :mod:`cosim.sweep.spec`: the sweep file's schema, its checks, the grid x random expansion
  into runs and their ids.
- :mod:`cosim.sweep.runs`: what one run of each kind does and the metrics it returns.
- :mod:`cosim.sweep.store`: the output directory (one atomic directory per run, the summary).
- :mod:`cosim.sweep.dask_sweep`: the Dask side (cluster, one task per run, FMU cache, progress).
- :mod:`cosim.sweep.plots`: every metric against every swept parameter, as PNG.
- :mod:`cosim.sweep.cli`: ``robocosim sweep``.

The names below are imported on first use, so ``import cosim.sweep`` (and the command line,
which imports :mod:`cosim.sweep.cli`) does not import Dask.
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module of the package that defines it.
_SOURCES = {
    "load_sweep": "cosim.sweep.spec",
    "Metric": "cosim.sweep.spec",
    "RunSpec": "cosim.sweep.spec",
    "SweepSpec": "cosim.sweep.spec",
    "run_sweep": "cosim.sweep.dask_sweep",
    "SweepReport": "cosim.sweep.dask_sweep",
    "Progress": "cosim.sweep.dask_sweep",
}

__all__ = sorted(_SOURCES)


def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module 'cosim.sweep' has no attribute '{name}'")
    value = getattr(importlib.import_module(_SOURCES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_SOURCES))
