"""``python -m calibration.cli … --help`` shows every default, with the formatter of ``robocosim``.

The defaults are read from the parser's own actions (not written here), so an option whose
default the help does not show, or a standalone parser without the shared formatter, fails.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from calibration.cli import build_parser
from plant.cli_help import HelpFormatter

ROOT = Path(__file__).resolve().parents[2]


def bare(text: str) -> str:
    """``text`` without white space (argparse wraps help lines anywhere)."""
    return "".join(text.split())


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_every_subcommand_shows_the_defaults_of_its_options():
    commands = subcommands(build_parser())
    assert set(commands) == {"calibrate", "simulate-measurements", "select-poses"}
    shown = 0
    for name, parser in commands.items():
        assert parser.formatter_class is HelpFormatter, name
        page = bare(parser.format_help())
        for action in parser._actions:
            if action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
                continue
            assert bare(f"(default: {action.default})") in page, (name, action.dest)
            shown += 1
        assert "default:None" not in page and "default:False" not in page, name
    assert shown >= 10


def test_the_standalone_command_prints_them():
    done = subprocess.run(
        [sys.executable, "-m", "calibration.cli", "calibrate", "--help"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    out = " ".join(done.stdout.split())
    assert "usage: python -m calibration.cli calibrate" in out
    assert "(default: lm)" in out and "[m]; weights the residuals (default: 5e-05)" in out
