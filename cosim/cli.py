r"""The ``robocosim`` command line.

Synopsis::

    robocosim run CONFIG [--stop-time T] [--step H] [--out DIR] [--set inst.var=value ...]
                  [--junit FILE] [--call-timeout S] [--in-process]
    robocosim validate CONFIG
    robocosim export CONFIG OUT.ssp|OUT.ssd
    robocosim compare RESULTS REFERENCE [--rtol R] [--atol A] [--signals PATTERN ...]
                  [--junit FILE] [--prefix INSTANCE.] [--tube]

CONFIG is a TOML config (docs/config.md) or an SSP file (.ssp / .ssd). Exit codes: 0 ok,
1 the run failed (results up to the failure are still written) or a check / comparison found
a difference, 2 bad input (config errors, missing files, bad options, an output folder that
cannot be written or is in use by another run), 130 / 143 the run was stopped by SIGINT /
SIGTERM (results up to that time are written). User errors print a message naming the file and
key, never a traceback. What is on disk after each outcome: docs/failure-modes.md.

Subcommands from other packages (the plug-in hook): for each module in :data:`PLUGINS` that can
be imported, ``register(subparsers)`` is called with the ``argparse`` subparsers object; each
subparser it adds must ``set_defaults(func=handler)`` where ``handler(args) -> int`` returns the
exit code. Modules that are not there yet are skipped silently. A handler may raise
:class:`cosim.common.problems.ConfigError` (exit 2) or :class:`UserError` (exit 2) with a message.

Examples
--------
:func:`main` returns the exit code (messages go to stderr): a file compared with itself agrees
(0); a config that does not exist is bad input (2), and the output folder that would have held
its results is not left behind.

>>> import tempfile
>>> from pathlib import Path
>>> from cosim.cli import main
>>> with tempfile.TemporaryDirectory() as tmp:
...     ref = Path(tmp, "ref.csv")
...     _ = ref.write_text("time,y\n0,0\n1,1\n")
...     print(main(["compare", str(ref), str(ref)]))
...     out = Path(tmp, "out")
...     print(main(["run", str(Path(tmp, "missing.toml")), "--out", str(out)]), out.exists())
ref.csv vs ref.csv: 1 of 1 signal(s) agree
0
2 False
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from pathlib import Path

from cosim.common.problems import ConfigError, SimulationError, UserError
from cosim.results.files import results_written
from plant.cli_help import HelpParser
from plant.extras import MissingExtraError

#: The exit code when stdout's reader has gone: 128 + SIGPIPE, what a shell reports for a
#: command that SIGPIPE ended.
SIGPIPE_EXIT = 141
PLUGINS = ("fmus.cli", "calibration.cli", "cosim.sweep.cli", "cosim.examples")
log = logging.getLogger("cosim")


class _Parser(HelpParser):
    """The robocosim parser: bad options raise :class:`UserError` (exit 2, no traceback), and
    every parser, subcommands included, uses :class:`plant.cli_help.HelpFormatter` unless told
    otherwise (:class:`plant.cli_help.HelpParser`)."""

    def error(self, message: str):  # argparse exits 2 on its own; keep its usage line
        self.print_usage(sys.stderr)
        raise UserError(f"{self.prog}: {message}")


def _print_problems(err: ConfigError) -> None:
    print(str(err), file=sys.stderr)


def cmd_validate(args: argparse.Namespace) -> int:
    """``robocosim validate``: check a config against its FMUs and probe them; nothing runs.

    Prints the warnings (stderr), then the instances, scalar connections, steps, algorithm,
    the Gauss-Seidel order, every algebraic loop that will be iterated and, per connection,
    whether its input derivatives are passed (:mod:`cosim.engine.derivatives`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``config``).

    Returns
    -------
    code : int
        0 (a config with errors raises instead).

    Raises
    ------
    ConfigError
        When the config has errors or an FMU refuses to load or initialise (exit 2).
    """
    from cosim.config.validate import load_and_validate

    system = load_and_validate(args.config, probe=True)
    for w in system.warnings:
        print(str(w), file=sys.stderr)
    g = system.graph
    print(
        f"{Path(args.config).name}: OK: {len(system.instances)} instance(s), "
        f"{len(system.links)} scalar connection(s), {system.n_steps} step(s) of "
        f"{system.config.simulation.step:g} s, algorithm {system.config.simulation.algorithm}"
    )
    order = [[system.names[i] for i in u] for u in g.gs_units]
    print(f"  Gauss-Seidel order: {order}")
    for lp in g.loops:
        print(f"  algebraic loop (iterated): {lp.describe(system.names)}")
    from cosim.engine.derivatives import report

    for line in report(system):
        print(f"  input derivatives: {line}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """Run a config into its output folder (exit codes: module doc and docs/failure-modes.md).

    The folder is checked and locked before any FMU is read, marked ``"running"`` just before
    the run and written atomically after it (:mod:`cosim.results.outdir`); SIGINT / SIGTERM stop the
    run at the next macro step (:mod:`cosim.engine.signals`). The config, ``--out`` and ``--junit``
    are made absolute first, so an FMU that changes the working directory cannot move them.
    The FMUs run in a child process this one supervises (:mod:`cosim.supervisor`), unless
    ``--in-process``.

    The output folder is ``--out``, by default ``out/<config stem>``; folders created for a run
    that did not start are removed again.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``config``, ``stop_time``, ``step``, ``out``, ``set``,
        ``junit``, ``call_timeout``, ``in_process``).

    Returns
    -------
    code : int
        0 ok (and every check holds), 1 the run failed, its results could not be written or
        a check fails, 130 / 143 stopped by SIGINT / SIGTERM.

    Raises
    ------
    ConfigError
        When the config has errors (exit 2).
    UserError
        When the output folder cannot be used (exit 2).
    """
    from cosim.engine.signals import stop_on_signals
    from cosim.results.outdir import OutputDirError, RunLock, mark_running, prepare, remove_created

    config = Path(args.config).absolute()
    out = (Path(args.out) if args.out else Path("out") / Path(args.config).stem).absolute()
    if getattr(args, "junit", None):
        args.junit = str(Path(args.junit).absolute())
    timeout = getattr(args, "call_timeout", None)
    if timeout is not None and not (timeout > 0 and timeout < float("inf")):
        raise UserError(f"robocosim run: --call-timeout {timeout}: expected a positive number")
    with stop_on_signals() as stop:
        try:
            created = prepare(out)
            lock = RunLock(out).acquire()
        except OutputDirError as e:
            raise UserError(f"robocosim run: {e}") from None
        started: list[bool] = []

        def mark() -> None:
            mark_running(out)
            started.append(True)

        try:
            return _run_locked(args, config, out, stop, mark, lock)
        finally:
            lock.release()
            if not started:  # nothing ran: leave no empty folders behind
                remove_created(created)


def _run_locked(args: argparse.Namespace, config: Path, out: Path, stop, mark, lock) -> int:
    from cosim import supervisor
    from cosim.config.validate import load_and_validate

    system = load_and_validate(
        config, stop_time=args.stop_time, step=args.step, sets=args.set or []
    )
    for w in system.warnings:
        print(str(w), file=sys.stderr)
    if stop.signum:
        print(f"robocosim: {stop.name} before the run started; nothing written", file=sys.stderr)
        return stop.exit_code
    try:
        mark()
    except OSError as e:
        raise UserError(f"robocosim run: output folder {out}: cannot write there: {e}") from None
    if getattr(args, "in_process", False) or not supervisor.available():
        return _run_and_write(args, system, config, out, stop)
    _extract_first(system)
    tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
    limit = getattr(args, "call_timeout", None) or system.config.simulation.call_timeout
    return supervisor.supervise(
        system,
        out,
        lambda progress, rows: _run_and_write(
            args, system, config, out, stop, progress=progress, store=rows, tty=tty
        ),
        call_timeout=limit,
        close_in_child=(lock.fd,) if lock.fd is not None else (),
    )


def _error_estimate(args: argparse.Namespace, system, config: Path, result) -> dict:
    """``--error-estimate``: run the system again at h/2 (same stop, overrides and outputs)
    and return the Richardson estimate of ``result``'s step-size error
    (:mod:`cosim.results.error_estimate`), or ``{"error": why}`` when that run failed."""
    from cosim.config.validate import load_and_validate
    from cosim.engine.master import Master
    from cosim.results.error_estimate import assumed_order, richardson

    half = load_and_validate(
        config,
        stop_time=args.stop_time,
        step=system.config.simulation.step / 2,
        sets=args.set or [],
    )
    fine = Master(half).run()
    if fine.error is not None:
        return {"error": f"the run at h/2 failed: {fine.error}"}
    estimate = richardson(result.times, result.data, fine.times, fine.data, result.names,
                          assumed_order(system))  # fmt: skip
    estimate["step"] = system.config.simulation.step
    return estimate


def _extract_first(system) -> None:
    """Extract the FMUs in this process (the child finds them extracted), so that the
    temporary folders are this process's, removed when it exits whatever the child does."""
    from cosim.fmi.loader import extracted

    for r in system.instances:
        try:
            extracted(r.config.fmu)
        except Exception:  # the child reports it as it always has
            log.debug("extracting %s failed", r.config.fmu, exc_info=True)


def _run_and_write(
    args: argparse.Namespace,
    system,
    config: Path,
    out: Path,
    stop,
    progress=None,
    store=None,
    tty: bool | None = None,
) -> int:
    from cosim.engine.master import Master
    from cosim.engine.observers import ProgressBar
    from cosim.engine.signals import RunInterruptedError
    from cosim.results.files import write_results

    bar = ProgressBar()
    if tty is not None:
        bar.enabled = tty
    result = Master(system, observers=[bar], progress=progress, store=store).run()
    s = result.summary
    estimate = None
    if getattr(args, "error_estimate", False) and result.error is None:
        estimate = _error_estimate(args, system, config, result)
        s["error_estimate"] = estimate
    if progress is not None:
        progress.enter("writing")
    if isinstance(result.error, RunInterruptedError):
        s.update(status="interrupted", signal=stop.name, interrupted_at=s.get("final_time"))
    try:
        files = write_results(result, system.config, out)
    except OSError as e:
        print(f"robocosim: cannot write the results in {out}: {e}", file=sys.stderr)
        return 1
    if isinstance(result.error, RunInterruptedError):
        print(f"robocosim: {result.error}; results up to it in {out}", file=sys.stderr)
        return stop.exit_code
    if result.error is not None:
        print(f"robocosim: run failed: {result.error}", file=sys.stderr)
        if getattr(args, "junit", None):  # CI shows the failed run as a failed test
            from cosim.results.checks import write_failed_run

            write_failed_run(args.junit, f"run failed: {result.error}")
        print(results_written(len(result.times), s.get("final_time"), files), file=sys.stderr)
        return stop.exit_code or 1
    rtf = s.get("real_time_factor")
    print(
        f"{config.name}: {s['macro_steps']} steps to t = {s['final_time']:g} s in "
        f"{s['wall_time_s']:.3f} s wall ({rtf:.3g}x real time); results in {out}"
    )
    if result.terminated:
        print(
            f"  ended at t = {result.terminated['time']:g} s by instance "
            f"'{result.terminated['instance']}' (it asked to terminate: fmi2Terminated)"
        )
    if estimate is not None and "error" in estimate:
        print(f"robocosim: --error-estimate: {estimate['error']}", file=sys.stderr)
        return 1
    if estimate is not None:
        from cosim.results.error_estimate import lines

        print("\n".join(lines(estimate, system.config.simulation.step)))
    if system.config.checks or getattr(args, "junit", None):  # --junit: always a file
        from cosim.results.checks import run_checks

        code = run_checks(system.config, result, out, getattr(args, "junit", None))
        return stop.exit_code or code
    return stop.exit_code


def cmd_export(args: argparse.Namespace) -> int:
    """``robocosim export``: validate a config and write it as an ``.ssp`` or ``.ssd``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``config``, ``target``).

    Returns
    -------
    code : int
        0 when written.

    Raises
    ------
    UserError
        When the target is neither ``.ssp`` nor ``.ssd`` (exit 2).
    ConfigError
        When the config has errors (exit 2).
    """
    from cosim.config.ssp_export import export_ssd, export_ssp
    from cosim.config.validate import load_and_validate

    target = Path(args.target)
    if target.suffix.lower() not in (".ssp", ".ssd"):
        raise UserError(f"robocosim export: {target.name}: expected a .ssp or .ssd file name")
    system = load_and_validate(args.config)
    (export_ssp if target.suffix.lower() == ".ssp" else export_ssd)(system, target)
    print(f"{Path(args.config).name}: exported to {target}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``robocosim`` parser: run, validate, export, compare and the plug-ins' subcommands.

    A plug-in module that cannot be imported for another reason than its own absence is
    reported with a warning on stderr and skipped.

    Returns
    -------
    parser : argparse.ArgumentParser
        The parser; bad options raise :class:`UserError` instead of exiting.
    """
    parser = _Parser(
        prog="robocosim",
        description="Robot co-simulation with FMI 2.0. `robocosim COMMAND --help` lists the "
        "options of a command. Exit codes: 0 ok, 1 the run failed or a check differs, 2 bad "
        "input, 130 / 143 stopped by SIGINT / SIGTERM.",
    )
    parser.add_argument(
        "-v", "--verbose", action="store_true", help="log FMU messages (default: errors only)"
    )
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=_Parser, help="the subcommand to run"
    )
    p = sub.add_parser(
        "run",
        help="run a co-simulation config",
        description="Run a config, write its results to the output folder and evaluate "
        "its [[checks]]; results up to a failure or a stop signal are written too.",
    )
    p.add_argument("config", help="TOML config, .ssp or .ssd")
    p.add_argument(
        "--stop-time",
        type=float,
        metavar="T",
        help="stop time in s (default: the config's simulation.stop)",
    )
    p.add_argument(
        "--step",
        type=float,
        metavar="H",
        help="macro step in s (default: the config's simulation.step)",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default: out/CONFIG_STEM)")
    p.add_argument(
        "--set",
        action="append",
        metavar="INST.VAR=VALUE",
        help="set a parameter or start value, in the variable's unit (repeatable; default: "
        "the config's values)",
    )
    p.add_argument(
        "--junit",
        metavar="FILE",
        help="write the [[checks]] results as JUnit XML to FILE (an empty suite when the "
        "config has none; one failed test case when the run fails) (default: no XML)",
    )
    p.add_argument(
        "--call-timeout",
        type=float,
        metavar="S",
        help="wall time one FMI call may take, in s: a longer call ends the run (exit 1) "
        "(default: the config's simulation.call_timeout, else no limit)",
    )
    p.add_argument(
        "--error-estimate",
        action="store_true",
        help="also run at half the step and report, per recorded signal, the Richardson "
        "estimate of the step-size error (max, time of max, RMS) on the console and in "
        "summary.json",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="run the FMUs in this process, not in a supervised child (for debuggers); an "
        "FMU that crashes then takes the run with it, and --call-timeout is not enforced",
    )
    p.set_defaults(func=cmd_run)
    p = sub.add_parser(
        "validate",
        help="check a config against its FMUs",
        description="Load a config, check it against the FMUs' model descriptions and probe "
        "their instantiation, then print the instances, connections, steps and Gauss-Seidel "
        "order; nothing is simulated or written.",
    )
    p.add_argument("config", help="TOML config, .ssp or .ssd")
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser(
        "export",
        help="write a config as SSP (.ssp archive or .ssd)",
        description="Validate a config and write it as an SSP 1.0 system: an .ssp archive "
        "with the FMUs inside or an .ssd file that references them.",
    )
    p.add_argument("config", help="TOML config, .ssp or .ssd")
    p.add_argument("target", help="OUT.ssp (with the FMUs) or OUT.ssd (referencing them)")
    p.set_defaults(func=cmd_export)
    from cosim.results.compare import register as register_compare

    register_compare(sub)
    for name in PLUGINS:
        try:
            module = importlib.import_module(name)
        except ImportError as e:
            if e.name is not None and name.startswith(e.name):
                continue  # that package has no CLI yet
            print(f"robocosim: warning: subcommands of {name} unavailable: {e}", file=sys.stderr)
            continue
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``robocosim`` console script; returns the exit code.

    Errors are printed without a traceback: config errors, user errors, a missing extra and
    other OS errors give 2, a failed run (or Ctrl-C outside a run) 1 (the codes of the module
    docstring). Output into a pipe whose reader has gone (``| head``) ends the command
    quietly with :data:`SIGPIPE_EXIT`, as a command killed by SIGPIPE.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; None (default) reads ``sys.argv``.

    Returns
    -------
    code : int
        The exit code.
    """
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    cosim_log = logging.getLogger("cosim")
    level = cosim_log.level
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not args.verbose:
            cosim_log.setLevel(logging.ERROR)
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's last flush
        return code
    except ConfigError as e:
        _print_problems(e)
        return 2
    except (UserError, MissingExtraError) as e:
        print(str(e), file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"robocosim: run failed: {e}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader left (`robocosim inspect ... | head`): end quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's last flush goes nowhere
        return SIGPIPE_EXIT
    except OSError as e:
        print(f"robocosim: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("robocosim: interrupted", file=sys.stderr)
        return 1
    finally:
        cosim_log.setLevel(level)


def console() -> None:
    """The ``robocosim`` console script: :func:`main`, then the process ends with its code.

    Python's exit handlers run (temporary folders are removed), output is flushed, and the
    process ends with ``os._exit``: a library an FMU left loaded cannot crash the interpreter's
    teardown after every file has been written.
    """
    code = main()
    import atexit
    import contextlib
    import os

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):  # a closed pipe: nothing more can be said there
            stream.flush()
    atexit._run_exitfuncs()
    logging.shutdown()
    os._exit(code)


if __name__ == "__main__":
    console()
