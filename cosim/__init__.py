"""robocosim's co-simulation master (FMI 2.0 co-simulation FMUs through fmpy).

Modules, in the order data flows: :mod:`cosim.config` (TOML -> dataclasses; schema in
docs/config.md), :mod:`cosim.ssp` / :mod:`cosim.ssp_export` (SSP import / export),
:mod:`cosim.validate` (checks against the FMUs -> a runnable System), :mod:`cosim.graph`
(feedthrough graph, orders, algebraic loops),
:mod:`cosim.execution` (instances and the FMI call sequence), :mod:`cosim.master` (Jacobi /
Gauss-Seidel, multi-rate, loops), :mod:`cosim.observers` (recording, progress, summary),
:mod:`cosim.results` (CSV, npz, JSON, PNG), :mod:`cosim.cli` (the ``robocosim`` command).
:mod:`cosim.mock` has mock components for tests.
"""
