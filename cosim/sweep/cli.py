"""``robocosim sweep``: the CLI hook of :mod:`cosim.sweep` (``register(subparsers)``).

    robocosim sweep SWEEP.toml [--scheduler ADDRESS] [--workers N] [--out DIR] [--retry-failed]
                               [--progress | --no-progress]

Exit codes: 0 every run ok, 1 some run failed (each is recorded with its error), 2 bad input
(the sweep file, its base config, options; the message names the file and key).

Examples
--------
The subcommand and its options, on a parser of its own:

>>> import argparse
>>> parser = argparse.ArgumentParser(prog="robocosim")
>>> register(parser.add_subparsers())
>>> args = parser.parse_args(["sweep", "study.toml", "--workers", "2", "--no-progress"])
>>> args.sweep, args.workers, args.scheduler, args.progress, args.func is run_sweep_command
('study.toml', 2, None, False, True)
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``robocosim sweep`` to the command line (the hook of :data:`cosim.cli.PLUGINS`).

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``robocosim`` parser's subparsers.
    """
    p = subparsers.add_parser(
        "sweep",
        help="run a parameter sweep / Monte Carlo study on Dask",
        description="Run every run of a sweep file (docs/sweeps.md) on a local Dask cluster "
        "or on the cluster at --scheduler; finished runs are skipped.",
    )
    p.add_argument("sweep", help="sweep TOML file")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler address, e.g. tcp://host:8786 (default: a LocalCluster)",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="LocalCluster worker processes (default: the number of CPUs)",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default: out/sweeps/STEM)")
    p.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="progress bar on stderr (default: when stderr is a terminal)",
    )
    p.set_defaults(func=run_sweep_command)


def run_sweep_command(args: argparse.Namespace) -> int:
    """Run ``robocosim sweep`` and print what it did.

    Prints the counts, the summary files and the plots on stdout, and each failed run with the
    first line of its error on stderr.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of :func:`register` (and ``verbose`` of ``robocosim``).

    Returns
    -------
    int
        0 when every run is ok, 1 when some run failed.

    Raises
    ------
    cosim.common.problems.UserError
        For a missing sweep file, ``--workers`` below 1 or given with ``--scheduler``, or a
        scheduler that cannot be reached (exit 2).
    cosim.common.problems.ConfigError
        For a bad sweep file or base config (exit 2).
    """
    from cosim.common.problems import UserError
    from cosim.sweep import run_sweep
    from cosim.sweep.spec import load_sweep

    path = Path(args.sweep)
    if not path.is_file():
        raise UserError(f"robocosim sweep: {path}: no such sweep file")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"robocosim sweep: option --workers: expected N >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise UserError(
            "robocosim sweep: --workers is for the local cluster; the cluster at "
            "--scheduler has its own workers"
        )
    spec = load_sweep(path)
    if not args.verbose:  # Dask's INFO chatter; the dashboard address is printed below
        for name in ("distributed", "bokeh", "tornado"):
            logging.getLogger(name).setLevel(logging.ERROR)
    out = Path(args.out) if args.out else Path("out") / "sweeps" / path.stem
    try:
        report = run_sweep(
            spec,
            out,
            scheduler=args.scheduler,
            workers=args.workers,
            retry_failed=args.retry_failed,
            progress=args.progress,
        )
    except OSError as e:
        msg = str(e).lower()
        if args.scheduler and ("connect" in msg or "timed out" in msg):
            raise UserError(f"robocosim sweep: --scheduler {args.scheduler}: {e}") from e
        raise
    print(
        f"{path.name}: {report.total} run(s): {report.submitted} run now, {report.skipped} "
        f"already done; {report.ok} ok, {report.failed} failed; {report.wall_time_s:.1f} s"
    )
    print(
        f"summary: {report.files['csv']}"
        + (f", {report.files['parquet']}" if "parquet" in report.files else "")
    )
    if report.plots:
        print(f"plots: {len(report.plots)} PNG in {report.plots[0].parent}")
    for s in report.statuses:
        if s["status"] != "ok":
            first = (s.get("error") or "").strip().splitlines()[:1]
            print(
                f"  failed run {s['id']} {s['params']}: {first[0] if first else ''}",
                file=sys.stderr,
            )
    return 0 if report.failed == 0 else 1
