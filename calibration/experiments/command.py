"""What every experiment does at its end: write ``report.md``, and its command line.

An experiment module has ``run(out, **options) -> Path`` (it writes its figures into ``out``,
then :func:`write_report`) and ``main = ExperimentCommand(run, __doc__, "out/<name>", {...})``,
its command line with the integer options of ``run`` and their defaults.

Examples
--------
>>> import tempfile
>>> def run(out, size=3):
...     return write_report(out, ["# Report", "", f"size {size}"])
>>> main = ExperimentCommand(run, "A toy experiment.", "out/toy", {"size": 3})
>>> main
ExperimentCommand(default_out='out/toy', options={'size': 3})
>>> with tempfile.TemporaryDirectory() as tmp:
...     main(["--out", tmp, "--size", "4"])
# Report
<BLANKLINE>
size 4
<BLANKLINE>
0
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path


def write_report(out: Path, lines: list[str]) -> Path:
    """Write ``lines`` as ``out/report.md`` (one per line, a newline at the end).

    Parameters
    ----------
    out : pathlib.Path
        The experiment's output folder (it exists: the figures are written there first).
    lines : list of str
        The Markdown lines.

    Returns
    -------
    pathlib.Path
        ``out/report.md``.
    """
    path = Path(out) / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


@dataclass(frozen=True)
class ExperimentCommand:
    """An experiment's command line: ``--out DIR`` and one ``--NAME N`` per integer option.

    Calling it with the arguments (``None``: ``sys.argv[1:]``) runs the experiment, prints
    the report and returns 0.

    Parameters
    ----------
    run : callable
        ``run(out, **options)``, returning the path of the report it wrote.
    description : str
        The experiment's module docstring (its first line is the ``--help`` description).
    default_out : str
        The default ``--out`` folder.
    options : dict of str to int, optional
        Option name -> default, passed to ``run`` as integers; default none.
    """

    run: Callable[..., Path] = field(repr=False)
    description: str = field(repr=False)
    default_out: str
    options: dict[str, int] = field(default_factory=dict)

    def __call__(self, argv: list[str] | None = None) -> int:
        """Run the experiment with the options of ``argv``; print its report; return 0."""
        parser = argparse.ArgumentParser(description=self.description.splitlines()[0])
        parser.add_argument("--out", default=self.default_out, help="output folder")
        for name, default in self.options.items():
            parser.add_argument(f"--{name}", type=int, default=default, help=f"default {default}")
        args = parser.parse_args(argv)
        options = {name: getattr(args, name) for name in self.options}
        print(self.run(Path(args.out), **options).read_text())
        return 0
