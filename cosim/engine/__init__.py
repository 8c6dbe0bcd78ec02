"""Where the master steps (imports :mod:`cosim.common`, :mod:`cosim.fmi`, :mod:`cosim.config`).

- :mod:`cosim.engine.execution`: the live instances of a System and the FMI call sequence;
- :mod:`cosim.engine.master`: the fixed-step Jacobi / Gauss-Seidel loop (``run``);
- :mod:`cosim.engine.kernel`: blocks of macro steps run in C;
- :mod:`cosim.engine.observers`: recording, progress, summary;
- :mod:`cosim.engine.derivatives`: input derivatives across connections;
- :mod:`cosim.engine.progress`: what a run shares with its supervising process;
- :mod:`cosim.engine.signals`: stopping cleanly on SIGINT / SIGTERM;
- :mod:`cosim.engine.mock`: Python components for tests.
"""
