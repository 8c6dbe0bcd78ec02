"""Where the master writes results (imports the rooms below: common, fmi, config, engine).

- :mod:`cosim.results.files`: CSV, npz, JSON summary and PNG plots of a run;
- :mod:`cosim.results.outdir`: the output folder (checked, locked, written atomically);
- :mod:`cosim.results.compare`: two results files compared signal by signal;
- :mod:`cosim.results.checks`: a config's ``[[checks]]`` evaluated after a run;
- :mod:`cosim.results.error_estimate`: a Richardson estimate of the step error.

The names of :mod:`cosim.results.files` are importable from here too (``from cosim.results
import write_results``), imported on first use.
"""

from __future__ import annotations

from cosim.common.lazy import reexport

__getattr__ = reexport("cosim.results", "cosim.results.files")
