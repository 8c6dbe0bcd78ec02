"""What every room of the master shares, importing no other room.

- :mod:`cosim.common.problems`: config problems and the errors of the master
  (:class:`~cosim.common.problems.ConfigError`, :class:`~cosim.common.problems.SimulationError`,
  :class:`~cosim.common.problems.UserError`);
- :mod:`cosim.common.clib`: the master's C library (``kernel.c``: the stepping kernel, the FMU
  log formatter, the floating-point environment guard);
- :mod:`cosim.common.processes`: whether a process is alive.
"""
