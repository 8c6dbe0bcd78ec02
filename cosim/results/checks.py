"""``[[checks]]`` of a config, evaluated by ``robocosim run`` after the run.

Each check names one recorded signal and either a reference results file (compared as by
``robocosim compare`` with the check's ``rtol``/``atol``) or bounds, all that are given must
hold:

- ``max_abs``: ``max |y| <= max_abs`` over the run;
- ``final``: ``|y(t_end) - final| <= tolerance`` (default 1e-9);
- ``rms``: ``sqrt(mean(y^2)) <= rms`` over the recorded samples.

The outcome is printed, written as JUnit XML to ``OUT/checks.xml`` (and to ``--junit FILE``),
and sets the exit code: 0 every check holds, 1 any fails. A check whose signal is not recorded
or whose reference cannot be read is reported as a failure with the reason.

Examples
--------
Two bound checks on a recorded ramp ``y = t`` (plain namespaces stand in for the loaded
config and the run's result):

>>> from types import SimpleNamespace as NS
>>> import numpy as np
>>> from cosim.results.checks import evaluate
>>> t = np.linspace(0.0, 1.0, 11)
>>> result = NS(names=["y"], times=t, data=t[:, None], text={}, column=lambda n: t)
>>> check = dict(signal="y", reference=None, rtol=0.0, atol=0.0, tolerance=1e-9, rms=None)
>>> config = NS(checks=[NS(key="checks[0]", max_abs=1.0, final=1.0, **check),
...                     NS(key="checks[1]", max_abs=0.5, final=None, **check)])
>>> for o in evaluate(config, result):
...     print(o.ok, o.message)
True checks[0] y: holds
False checks[1] y: max |y| = 1.0 at t = 1 s exceeds max_abs 0.5
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from cosim.results.compare import (
    CompareInputError,
    Outcome,
    Signals,
    compare_signal,
    load,
    write_junit,
)


def evaluate(config: Any, result: Any) -> list[Outcome]:
    """One Outcome per ``[[checks]]`` entry (named ``key: signal``).

    Parameters
    ----------
    config : Config
        The loaded config; its ``checks`` are evaluated in order.
    result : RunResult
        The run's recorded signals (``names``, ``times`` [s], ``data``, ``text``, ``column``).

    Returns
    -------
    outcomes : list of Outcome
        One per check, ``ok`` when every given bound (and the reference comparison) holds; the
        message says which bound failed, with the value and the time [s].
    """
    types = getattr(result, "types", None) or []
    text = {  # the texts of String and Binary columns (64-bit integers are compared as numbers)
        c: v for c, v in result.text.items() if c >= len(types) or types[c] in ("String", "Binary")
    }
    res = Signals(Path("results"), list(result.names), result.times, result.data, text)
    outcomes = []
    for c in config.checks:
        label = f"{c.key} {c.signal}"
        if c.signal not in result.names:
            outcomes.append(Outcome(label, False, f"{label}: '{c.signal}' is not recorded"))
            continue
        y = result.column(c.signal)
        problems = []
        if c.reference is not None:
            try:
                o = compare_signal(res, load(c.reference), c.signal, c.rtol, c.atol)
            except (CompareInputError, ValueError) as e:
                o = Outcome(label, False, str(e))
            if not o.ok:
                problems.append(o.message)
        if len(y) == 0:
            problems.append("no samples")
        else:
            if c.max_abs is not None:
                k = int(np.argmax(np.abs(y)))
                if not abs(y[k]) <= c.max_abs:
                    problems.append(
                        f"max |y| = {float(abs(y[k]))!r} at t = {result.times[k]:.12g} s exceeds "
                        f"max_abs {c.max_abs!r}"
                    )
            if c.final is not None and not abs(y[-1] - c.final) <= c.tolerance:
                problems.append(
                    f"final value {float(y[-1])!r} at t = {result.times[-1]:.12g} s, expected "
                    f"{c.final!r} +- {c.tolerance:g}"
                )
            if c.rms is not None:
                rms = float(np.sqrt(np.mean(np.square(y))))
                if not rms <= c.rms:
                    problems.append(f"rms {rms!r} exceeds {c.rms!r}")
        ok = not problems
        outcomes.append(Outcome(label, ok, f"{label}: " + ("holds" if ok else "; ".join(problems))))
    return outcomes


def run_checks(config: Any, result: Any, out_dir: Path, junit: str | None = None) -> int:
    """Evaluate, print, write JUnit XML; the exit code (0 all hold, 1 any fails).

    Passing checks print to stdout as ``ok      <message>``, failing ones to stderr as
    ``FAILED  <message>``, then a ``checks: N of M hold`` line.

    Parameters
    ----------
    config : Config
        The loaded config with its ``checks``.
    result : RunResult
        The run's recorded signals.
    out_dir : Path
        The run's output folder; ``checks.xml`` (JUnit XML) is written there.
    junit : str, optional
        A further path for the JUnit XML (``--junit FILE``); None writes only ``checks.xml``.

    Returns
    -------
    code : int
        0 when every check holds, 1 when any fails.
    """
    outcomes = evaluate(config, result)
    write_junit(Path(out_dir) / "checks.xml", "robocosim.checks", outcomes)
    if junit:
        write_junit(junit, "robocosim.checks", outcomes)
    for o in outcomes:
        print(
            ("ok      " if o.ok else "FAILED  ") + o.message,
            file=sys.stderr if not o.ok else sys.stdout,
        )
    bad = sum(not o.ok for o in outcomes)
    if outcomes:
        print(f"checks: {len(outcomes) - bad} of {len(outcomes)} hold")
    else:
        print(f"checks: none in the config (an empty JUnit suite in {junit or 'checks.xml'})")
    return 1 if bad else 0


def write_failed_run(path: str | Path, message: str) -> Path:
    """A JUnit XML report of a run that failed: one failed test case ``run``.

    Parameters
    ----------
    path : str or Path
        The XML file (its folder is created).
    message : str
        What failed (``"run failed: ..."``).

    Returns
    -------
    path : Path
        The file written.
    """
    return write_junit(path, "robocosim.checks", [Outcome("run", False, message)])
