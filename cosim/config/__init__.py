"""Where the master reads configs (imports :mod:`cosim.common` and :mod:`cosim.fmi`).

- :mod:`cosim.config.schema`: the TOML config read into dataclasses (``docs/config.md``);
- :mod:`cosim.config.ssp`: SSP 1.0 import and export;
- :mod:`cosim.config.graph`: the system graph (feedthrough, orders, algebraic loops);
- :mod:`cosim.config.inputs`: input signals from CSV files;
- :mod:`cosim.config.probe`: the FMUs loaded without simulating (``robocosim validate``);
- :mod:`cosim.config.validate`: a config checked against its FMUs into a runnable System.

The names of :mod:`cosim.config.schema` are importable from here too (``from cosim.config
import load_config``), imported on first use.
"""

from __future__ import annotations

from cosim.common.lazy import reexport

__getattr__ = reexport("cosim.config", "cosim.config.schema")
