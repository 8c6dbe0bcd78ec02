r"""Compare two results files signal by signal: ``robocosim compare RESULTS REFERENCE``.

Files: our results CSV or NPZ (:mod:`cosim.results`), or any CSV whose first column is the time
(``time``, ``Time`` or ``time [s]``: fmpy's ``write_csv``, other tools' exports); Boolean cells
may be ``true``/``false``. Signals are matched by name (units in brackets are not part of it).
A reference written for one FMU (fmpy's ``f[1]``) names no instance: ``--prefix human.``
prepends one to every reference name; without it, a reference name the results have under
exactly one instance (``human.f[1]``) is matched with that signal, and the output says so.

**Time grid.** Every signal is compared at the reference's time points inside the time span both
files cover. A result sample at exactly that time is used as is (the last one when a time
repeats, as at an event or a termination); otherwise the result is interpolated linearly between
its samples. If the results do not cover the reference's span, that is a difference too.

**Modes.** Default: a value agrees when ``|y - y_ref| <= atol + rtol * |y_ref|``; the worst
point is the one exceeding its tolerance the most. ``tube``: the FMI cross-check's tube around
the reference (``fmpy.util.validate_signal``, a band ``dx`` samples wide and ``dy`` times the
signal's range high, on a resampled grid); a signal agrees when no result sample leaves it.
String columns must be equal at every compared point.

Exit codes: 0 every selected signal agrees, 1 any differs (each named with its worst time and
both values), 2 bad input (unreadable file, no time column, a pattern that selects nothing).
``--junit FILE`` writes one JUnit test case per signal (a CI system shows them as tests).

Examples
--------
Two tiny CSVs in a temporary folder. The results are sampled at 0.4 s, the reference at 0.5 s:
at t = 1 s the results are interpolated between (0.8, 0.8) and (1.2, 1.2001), which gives
0.8 + 0.4001 / 2 = 1.00005, 5e-5 from the reference's 1.0.

>>> import tempfile
>>> from pathlib import Path
>>> from cosim.results.compare import compare_files
>>> with tempfile.TemporaryDirectory() as tmp:
...     ref = Path(tmp, "ref.csv")
...     _ = ref.write_text("time,q [rad],mode\n0,0,idle\n0.5,0.5,run\n1,1,run\n")
...     res = Path(tmp, "res.csv")
...     _ = res.write_text("time [s],q [rad],mode\n0,0,idle\n0.4,0.4,run\n0.8,0.8,run\n"
...                        "1.2,1.2001,run\n")
...     for rtol in (1e-6, 1e-4):
...         for o in compare_files(res, ref, rtol=rtol):
...             print(o.ok, o.message)
False q: differs most at t = 1 s: 1.00005 vs reference 1.0 (|difference| 5e-05 > atol 1e-12 +
rtol 1e-06 * |reference|; 1 of 3 points differ)
True mode: equal at 3 points
True q: agrees at 3 points
True mode: equal at 3 points
"""

from __future__ import annotations

import argparse
import fnmatch
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np


class CompareInputError(Exception):
    """A file cannot be compared (exit 2): unreadable, no time column, no matching signal."""


@dataclass
class Signals:
    """A results file: times (s), one column per name; String columns in ``text``.

    Parameters
    ----------
    path : Path
        The file read (named in messages).
    names : list of str
        Signal names, without units.
    times : numpy.ndarray
        Sample times [s], shape (n,), non-decreasing.
    data : numpy.ndarray
        Values, shape (n, len(names)), float64 (NaN in String columns).
    text : dict of int to list of str
        The String columns' cells by column index (default none).
    """

    path: Path
    names: list[str]
    times: np.ndarray
    data: np.ndarray
    text: dict[int, list[str]] = field(default_factory=dict)

    def index(self, name: str) -> int:
        """The column index of signal ``name``.

        Parameters
        ----------
        name : str
            The signal's name.

        Returns
        -------
        column : int
            Its index in :attr:`names` and the columns of :attr:`data`.

        Raises
        ------
        ValueError
            When the file has no such signal.
        """
        return self.names.index(name)


@dataclass
class Outcome:
    """One signal's comparison: ``ok``, and when not, the message naming the worst point.

    Parameters
    ----------
    signal : str
        The signal's name (a check's ``key signal`` for :mod:`cosim.results.checks`).
    ok : bool
        Whether it agrees.
    message : str
        One line, starting with the signal's name: agreement, or the worst point with both
        values and the tolerance.
    worst_time : float, optional
        The time of the worst point [s]; None when it agrees or has no single worst point.
    value : float or str, optional
        The result's value there.
    reference : float or str, optional
        The reference's value there.
    matched : str, optional
        The results' signal it was compared with when that is not ``signal`` itself (the
        reference's name without an instance, :func:`match_names`); None otherwise.
    """

    signal: str
    ok: bool
    message: str
    worst_time: float | None = None
    value: float | str | None = None
    reference: float | str | None = None
    matched: str | None = None


def load(path: str | Path) -> Signals:
    """Read a results CSV or NPZ (see the module docstring); CompareInputError if it cannot.

    Parameters
    ----------
    path : str or Path
        A ``.npz`` written by :mod:`cosim.results`, or a CSV whose first column is the time.

    Returns
    -------
    signals : Signals
        The file's signals; ``true``/``false`` text columns become Booleans 1.0/0.0.

    Raises
    ------
    CompareInputError
        When the file is missing or unreadable, or a CSV's first column is not the time.
    """
    path = Path(path)
    if not path.is_file():
        raise CompareInputError(f"{path}: no such file")
    if path.suffix.lower() == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                names = [str(n) for n in z["names"]]
                times, data = np.asarray(z["time"], float), np.asarray(z["data"], float)
                text = {}
                if "text" in z:
                    for j, c in enumerate(z["text_columns"].tolist()):
                        text[c] = [str(x) for x in z["text"][:, j]]
        except (OSError, KeyError, ValueError) as e:
            raise CompareInputError(f"{path.name}: not a results .npz ({e})") from e
        return Signals(path, names, times, data.reshape(len(times), len(names)), text)
    from cosim.results.files import read_csv_text

    try:
        names, _units, times, data, text = read_csv_text(path)
    except (OSError, UnicodeDecodeError) as e:
        raise CompareInputError(f"{path.name}: {e}") from e
    except ValueError as e:  # its message names the file
        raise CompareInputError(str(e)) from e
    with path.open(encoding="utf-8") as f:
        first = f.readline().split(",")[0].strip().strip('"').lower()
    if not first.startswith("time"):
        raise CompareInputError(f"{path.name}: the first column must be the time, got {first!r}")
    for j, cells in list(text.items()):  # true/false columns are Booleans
        low = [c.strip().lower() for c in cells]
        if all(c in ("true", "false") for c in low):
            data[:, j] = [1.0 if c == "true" else 0.0 for c in low]
            del text[j]
    return Signals(path, names, times, data, text)


def _sample(t: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """y(t) at the times ``at``: exact samples where they exist (last one at a repeated time),
    linear interpolation between samples elsewhere."""
    tol = 1e-12 * np.maximum(1.0, np.abs(at))
    k = np.searchsorted(t, at + tol, side="right") - 1
    k = np.clip(k, 0, len(t) - 1)
    exact = np.abs(t[k] - at) <= tol
    out = np.interp(at, t, y)
    out[exact] = y[k[exact]]
    return out


def _grid(res: Signals, ref: Signals) -> tuple[np.ndarray, str | None]:
    if len(res.times) == 0 or len(ref.times) == 0:
        return np.zeros(0), "no samples to compare"
    lo, hi = max(res.times[0], ref.times[0]), min(res.times[-1], ref.times[-1])
    tol = 1e-9 * max(1.0, abs(ref.times[-1]))
    note = None
    if res.times[0] > ref.times[0] + tol or res.times[-1] < ref.times[-1] - tol:
        note = (
            f"the results cover {res.times[0]:g}..{res.times[-1]:g} s, the reference "
            f"{ref.times[0]:g}..{ref.times[-1]:g} s"
        )
    mask = (ref.times >= lo - tol) & (ref.times <= hi + tol)
    return ref.times[mask], note


def compare_signal(
    res: Signals,
    ref: Signals,
    name: str,
    rtol: float = 1e-6,
    atol: float = 1e-12,
    tube: bool = False,
    res_name: str | None = None,
) -> Outcome:
    """Compare one signal of ``res`` against ``ref`` (see the module docstring).

    Parameters
    ----------
    res : Signals
        The results.
    ref : Signals
        The reference; its time points inside the common span are compared.
    name : str
        The signal, present in ``ref``.
    rtol : float, default 1e-6
        Relative tolerance [-].
    atol : float, default 1e-12
        Absolute tolerance, in the signal's own unit.
    tube : bool, default False
        Compare with the FMI cross-check's tube (``fmpy.util.validate_signal``) instead of
        ``rtol``/``atol``.
    res_name : str, optional
        The results' signal to compare with (default None: ``name``).

    Returns
    -------
    outcome : Outcome
        ``ok`` when every compared point agrees; else the worst point. A signal missing in
        ``res``, results that do not cover the reference's span, or text against numbers
        do not agree. With ``res_name``, ``matched`` is set to it.

    Raises
    ------
    ValueError
        When ``ref`` has no signal ``name``.
    """
    if res_name is not None and res_name != name:
        renamed = Signals(res.path, [name if n == res_name else n for n in res.names],
                          res.times, res.data, res.text)  # fmt: skip
        outcome = compare_signal(renamed, ref, name, rtol, atol, tube)
        outcome.matched = res_name
        return outcome
    if name not in res.names:
        return Outcome(name, False, f"{name}: missing in {res.path.name}")
    i, j = res.index(name), ref.index(name)
    at, note = _grid(res, ref)
    if note is not None:
        return Outcome(name, False, f"{name}: {note}")
    if j in ref.text or i in res.text:
        a = res.text.get(i)
        b = ref.text.get(j)
        if a is None or b is None:
            return Outcome(name, False, f"{name}: text in one file, numbers in the other")
        ka = np.clip(np.searchsorted(res.times, at + 1e-12, side="right") - 1, 0, None)
        kb = np.clip(np.searchsorted(ref.times, at + 1e-12, side="right") - 1, 0, None)
        for t, x, y in zip(at, ka, kb, strict=True):
            if a[x] != b[y]:
                return Outcome(
                    name, False, f"{name}: at t = {t:.12g} s: {a[x]!r} != {b[y]!r}", t, a[x], b[y]
                )
        return Outcome(name, True, f"{name}: equal at {len(at)} points")
    y_ref = _sample(ref.times, ref.data[:, j], at)
    y = _sample(res.times, res.data[:, i], at)
    if tube:
        from fmpy.util import validate_signal

        t_band, y_min, y_max, i_out = validate_signal(
            res.times, res.data[:, i], ref.times, ref.data[:, j]
        )
        if np.any(i_out):
            k = int(np.argmax(i_out))
            t = float(res.times[k])
            yr = float(_sample(ref.times, ref.data[:, j], np.array([t]))[0])
            return Outcome(
                name, False,
                f"{name}: leaves the reference's tube at t = {t:.12g} s: {float(res.data[k, i])!r} "
                f"(reference {yr!r}; {int(np.sum(i_out))} samples outside)",
                t, float(res.data[k, i]), yr,
            )  # fmt: skip
        return Outcome(name, True, f"{name}: inside the tube at every sample")
    bad_ref = ~np.isfinite(y_ref)
    nan_mismatch = np.isnan(y) != np.isnan(y_ref)
    excess = np.abs(y - y_ref) - (atol + rtol * np.abs(y_ref))
    excess = np.where(bad_ref & ~nan_mismatch, -np.inf, excess)
    excess = np.where(nan_mismatch, np.inf, excess)
    if len(at) == 0:
        return Outcome(name, False, f"{name}: no common time points")
    k = int(np.argmax(excess))
    if excess[k] > 0 or (not math.isfinite(excess[k]) and excess[k] > 0):
        return Outcome(
            name, False,
            f"{name}: differs most at t = {at[k]:.12g} s: {float(y[k])!r} vs reference "
            f"{float(y_ref[k])!r} "
            f"(|difference| {abs(y[k] - y_ref[k]):.3g} > atol {atol:g} + rtol {rtol:g} * "
            f"|reference|; {int(np.sum(excess > 0))} of {len(at)} points differ)",
            float(at[k]), float(y[k]), float(y_ref[k]),
        )  # fmt: skip
    return Outcome(name, True, f"{name}: agrees at {len(at)} points")


def select(ref: Signals, patterns: list[str] | None) -> list[str]:
    """The reference's signals matching any pattern (``fnmatch``; all when none).

    Parameters
    ----------
    ref : Signals
        The reference file.
    patterns : list of str or None
        Glob patterns (``"plant.q[[]*"`` matches brackets literally) or exact names; None or
        empty selects every signal.

    Returns
    -------
    names : list of str
        The matching names, in pattern order, each once.

    Raises
    ------
    CompareInputError
        When a pattern matches nothing.
    """
    if not patterns:
        return list(ref.names)
    chosen = []
    for pat in patterns:
        hit = [n for n in ref.names if fnmatch.fnmatchcase(n, pat) or n == pat]
        if not hit:
            raise CompareInputError(f"--signals {pat!r}: no signal of {ref.path.name} matches")
        chosen += [n for n in hit if n not in chosen]
    return chosen


def write_junit(path: str | Path, suite: str, outcomes: list[Outcome]) -> Path:
    """A JUnit XML report: one test case per outcome, failures carrying their message.

    Parameters
    ----------
    path : str or Path
        The XML file (its folder is created).
    suite : str
        The test suite's name and every case's class name (``"robocosim.compare"``).
    outcomes : list of Outcome
        One test case each, named by the outcome's signal.

    Returns
    -------
    path : Path
        The file written.
    """
    path = Path(path)
    root = ET.Element(
        "testsuite",
        name=suite,
        tests=str(len(outcomes)),
        failures=str(sum(not o.ok for o in outcomes)),
        errors="0",
    )
    for o in outcomes:
        case = ET.SubElement(root, "testcase", classname=suite, name=o.signal)
        if not o.ok:
            ET.SubElement(case, "failure", message=o.message).text = o.message
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def match_names(res: Signals, names: list[str]) -> dict[str, str | list[str]]:
    """The results' signal for each reference name that the results do not have.

    A reference written by another tool names an instance's variable without the instance
    (fmpy: ``f[1]``, ours: ``human.f[1]``). Such a name is matched with the one results signal
    ``<instance>.<name>``; when several instances have it, it stays unmatched.

    Parameters
    ----------
    res : Signals
        The results.
    names : list of str
        The reference's selected signal names.

    Returns
    -------
    matches : dict
        Reference name to the results' name (a str) when exactly one results signal is
        ``<instance>.<name>``, or to the candidates (a list) when there are several; names
        the results have, or that match nothing, are left out.

    Examples
    --------
    >>> res = Signals(Path("res.csv"), ["human.f[1]", "plant.x[1]", "ntsm.x[1]"],
    ...               np.zeros(1), np.zeros((1, 3)))
    >>> match_names(res, ["f[1]", "x[1]", "plant.x[1]", "q[1]"])
    {'f[1]': 'human.f[1]', 'x[1]': ['plant.x[1]', 'ntsm.x[1]']}
    """
    have = set(res.names)
    out: dict[str, str | list[str]] = {}
    for name in names:
        if name in have:
            continue
        found = [n for n in res.names if n.partition(".")[2] == name]
        if len(found) == 1:
            out[name] = found[0]
        elif found:
            out[name] = found
    return out


def compare_files(
    results: str | Path,
    reference: str | Path,
    rtol: float = 1e-6,
    atol: float = 1e-12,
    signals: list[str] | None = None,
    tube: bool = False,
    prefix: str = "",
) -> list[Outcome]:
    """Compare every selected signal of two files (CompareInputError for bad input).

    Parameters
    ----------
    results : str or Path
        The results file (CSV or NPZ).
    reference : str or Path
        The reference file (CSV or NPZ).
    rtol : float, default 1e-6
        Relative tolerance [-].
    atol : float, default 1e-12
        Absolute tolerance, in each signal's own unit.
    signals : list of str, optional
        Glob patterns selecting the reference's signals (:func:`select`); None for all.
    tube : bool, default False
        Use the FMI cross-check's tube instead of ``rtol``/``atol``.
    prefix : str, default ""
        Prepended to every signal name of the reference (``"human."``: fmpy's ``f[1]`` of
        the Human FMU is our ``human.f[1]``); ``signals`` patterns match the prefixed names.

    Returns
    -------
    outcomes : list of Outcome
        One per selected signal; a reference name the results have only with an instance in
        front is compared with that signal (:func:`match_names`, ``Outcome.matched``), an
        ambiguous one is missing with the candidates named.

    Raises
    ------
    CompareInputError
        When a file cannot be read or a pattern selects nothing.
    """
    res, ref = load(results), load(reference)
    if prefix:
        ref.names = [prefix + n for n in ref.names]
    chosen = select(ref, signals)
    matches = match_names(res, chosen)
    outcomes = []
    for name in chosen:
        match = matches.get(name)
        if isinstance(match, list):
            outcomes.append(Outcome(name, False, (
                f"{name}: missing in {res.path.name}; {len(match)} instances have it "
                f"({', '.join(match)}): give --prefix INSTANCE."
            )))  # fmt: skip
        else:
            outcomes.append(compare_signal(res, ref, name, rtol, atol, tube, match))
    return outcomes


def cmd_compare(args: argparse.Namespace) -> int:
    """``robocosim compare``: compare, print the differences, write ``--junit``.

    Each differing signal is printed to stderr as ``DIFFERS <message>``, then one line
    ``RESULTS vs REFERENCE: N of M signal(s) agree``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``results``, ``reference``, ``rtol``, ``atol``,
        ``signals``, ``junit``, ``tube``).

    Returns
    -------
    code : int
        0 when every selected signal agrees, 1 when any differs.

    Raises
    ------
    UserError
        For bad input (a negative tolerance, an unreadable file, a pattern that selects
        nothing): the command line exits with 2.
    """
    from cosim.common.problems import UserError

    for name in ("rtol", "atol"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            raise UserError(f"robocosim compare: --{name}: expected a number >= 0, got {v}")
    prefix = getattr(args, "prefix", None) or ""
    if prefix and not prefix.endswith("."):
        raise UserError(f"robocosim compare: --prefix: expected INSTANCE. (with the dot), got "
                        f"{prefix!r}")  # fmt: skip
    try:
        outcomes = compare_files(
            args.results, args.reference, args.rtol, args.atol, args.signals, args.tube, prefix
        )
    except CompareInputError as e:
        raise UserError(f"robocosim compare: {e}") from None
    if args.junit:
        write_junit(args.junit, "robocosim.compare", outcomes)
    matched = [o for o in outcomes if o.matched]
    if matched:
        pairs = ", ".join(f"{o.signal} as {o.matched}" for o in matched[:3])
        more = f" and {len(matched) - 3} more" if len(matched) > 3 else ""
        print(f"{len(matched)} reference signal(s) matched by name without an instance: "
              f"{pairs}{more} (--prefix INSTANCE. names them exactly)")  # fmt: skip
    bad = [o for o in outcomes if not o.ok]
    for o in bad:
        print(f"DIFFERS {o.message}", file=sys.stderr)
    print(
        f"{Path(args.results).name} vs {Path(args.reference).name}: "
        f"{len(outcomes) - len(bad)} of {len(outcomes)} signal(s) agree"
    )
    return 1 if bad else 0


def register(sub) -> None:
    """Add ``compare`` to the ``robocosim`` subcommands.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers of the ``robocosim`` parser.
    """
    p = sub.add_parser(
        "compare",
        help="compare two results files (CI)",
        description="Compare each signal of RESULTS with REFERENCE at the reference's times: "
        "|y - y_ref| <= atol + rtol * |y_ref| (or the FMI cross-check's tube with --tube); "
        "exit 1 when a signal differs.",
    )
    p.add_argument("results", help="results .csv or .npz")
    p.add_argument("reference", help="reference .csv or .npz (any CSV with a time column)")
    p.add_argument(
        "--rtol", type=float, default=1e-6, help="relative tolerance, dimensionless"
    )
    p.add_argument(
        "--atol", type=float, default=1e-12,
        help="absolute tolerance, in each signal's own unit",
    )
    p.add_argument(
        "--signals", nargs="+", metavar="PATTERN",
        help="signals to compare, glob patterns (default: every signal of the reference)",
    )
    p.add_argument(
        "--junit", metavar="FILE", help="write a JUnit XML report to FILE (default: no XML)"
    )
    p.add_argument(
        "--prefix", metavar="INSTANCE.",
        help="prepend INSTANCE. to the reference's signal names (fmpy's result of one FMU: "
        "f[1] -> human.f[1]); without it, a name the results have under exactly one "
        "instance is matched with that one",
    )
    p.add_argument(
        "--tube", action="store_true",
        help="compare with the FMI cross-check's tube (fmpy validate_signal) instead of "
        "rtol / atol",
    )
    p.set_defaults(func=cmd_compare)
