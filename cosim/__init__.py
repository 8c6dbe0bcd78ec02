"""robocosim's co-simulation master (FMI 2.0 and 3.0 co-simulation FMUs through fmpy).

The master lives in rooms, each importing only the rooms below it (``tests/test_layering.py``
holds the rule; ``docs/architecture.md`` draws it):

- :mod:`cosim.common`: what every room shares: the errors (:class:`ConfigError`,
  :class:`SimulationError`, :class:`UserError`), the master's C library (``kernel.c``) and
  process checks;
- :mod:`cosim.fmi`: one FMU: its archive, its description (ports, types), its live instance
  (FMI 2.0 and 3.0), variable names, the value buffers' types;
- :mod:`cosim.config`: where the master reads configs: TOML and SSP, the system graph,
  validation against the FMUs, input files, the probe behind ``robocosim validate``;
- :mod:`cosim.engine`: where it steps: instances and the FMI call sequence, the Jacobi /
  Gauss-Seidel loop, the compiled kernel, observers, input derivatives, signals;
- :mod:`cosim.results`: where it writes results: result files, the output folder, compare,
  checks, the step-error estimate;
- on top: :mod:`cosim.cli` (the ``robocosim`` command), :mod:`cosim.supervisor` (a run in a
  child process), :mod:`cosim.sweep`, :mod:`cosim.demo`, :mod:`cosim.examples`,
  :mod:`cosim.hri_configs`.

The programmatic API is importable from here (imported on first use, so ``import cosim`` stays
cheap): :func:`load_and_validate` (config file -> a validated ``System``), :func:`run`
(``System`` -> ``RunResult``), :func:`write_results`, and :func:`load_config`.

Examples
--------
>>> import cosim
>>> cosim.run.__module__, cosim.load_config.__module__
('cosim.engine.master', 'cosim.config.schema')
"""

from __future__ import annotations

import importlib
from typing import Any

#: Public name -> the module that defines it.
_SOURCES = {
    "load_config": "cosim.config.schema",
    "load_and_validate": "cosim.config.validate",
    "validate": "cosim.config.validate",
    "System": "cosim.config.validate",
    "run": "cosim.engine.master",
    "Master": "cosim.engine.master",
    "RunResult": "cosim.engine.master",
    "write_results": "cosim.results.files",
    "ConfigError": "cosim.common.problems",
    "SimulationError": "cosim.common.problems",
    "UserError": "cosim.common.problems",
}

def __getattr__(name: str) -> Any:
    if name not in _SOURCES:
        raise AttributeError(f"module 'cosim' has no attribute '{name}'")
    value = getattr(importlib.import_module(_SOURCES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_SOURCES))
