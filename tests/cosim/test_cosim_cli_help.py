"""``robocosim --help`` and ``robocosim COMMAND --help`` describe every option with its default.

The parser is the one :func:`cosim.cli.main` uses (:func:`cosim.cli.build_parser`, plug-ins
included). Each action's help block, as argparse formats it, must be part of the command's
``--help`` text and must state the action's real default (read from the parser, not written
here), so an option added without help, a subparser without the project's formatter or a help
text that names a stale default fails.
"""

from __future__ import annotations

import argparse
import re

import pytest

from cosim.cli import build_parser, main

#: Every subcommand of robocosim, those of the plug-ins (PLUGINS) included: a plug-in that fails
#: to import would drop its commands silently, so they are listed here.
COMMANDS = (
    "run", "validate", "export", "compare", "inspect", "build-fmus",
    "calibrate", "simulate-measurements", "select-poses", "sweep", "examples",
)

#: A float option's help names its unit: [m], [rad], [px], "in s", a range, or dimensionless.
UNIT = re.compile(r"\[(m|mm|rad|px|s)[],]|\bin (s|m|rad)\b|\[0, 1\)|dimensionless|unit\b")


def flat(text: str) -> str:
    """``text`` with every run of white space as one blank (help lines wrap anywhere)."""
    return " ".join(text.split())


def bare(text: str) -> str:
    """``text`` without white space: argparse also wraps after a hyphen ("comma-separated")."""
    return "".join(text.split())


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def shown_default(action: argparse.Action) -> bool:
    """Whether ``--help`` must print the default: it says something (not unset, not a flag)."""
    if action.default in (None, False, argparse.SUPPRESS):
        return False
    return bool(action.option_strings) or action.nargs in ("?", "*")


@pytest.fixture(scope="module")
def parser():
    return build_parser()


def test_every_command_is_there(parser):
    assert set(subcommands(parser)) == set(COMMANDS)


def test_every_command_has_a_summary_and_a_description(parser):
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    summaries = {a.dest: a.help for a in sub._choices_actions}
    assert sub.help
    for name, p in subcommands(parser).items():
        assert summaries.get(name), f"robocosim {name}: no help= in add_parser"
        assert p.description and p.description.strip(), f"robocosim {name}: no description"


@pytest.mark.parametrize("command", (None, *COMMANDS))
def test_every_option_has_help_and_shows_its_default(parser, command):
    p = parser if command is None else subcommands(parser)[command]
    assert issubclass(p.formatter_class, argparse.ArgumentDefaultsHelpFormatter), command
    page = bare(p.format_help())
    assert "default:None" not in page and "default:False" not in page, page
    for action in p._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        assert action.help and action.help.strip(), f"robocosim {command} {name}: no help"
        block = bare(p._get_formatter()._format_action(action))
        assert block in page, f"robocosim {command} {name}: help block not in --help"
        if shown_default(action):
            default = bare(f"(default: {action.default})")
            assert default in block, f"robocosim {command} {name}: {block}"
        if action.type is float:
            assert UNIT.search(action.help), f"robocosim {command} {name}: no unit in {block}"


@pytest.mark.parametrize(
    ("command", "shown"),
    [
        ("compare", ["--rtol RTOL relative tolerance, dimensionless (default: 1e-06)"]),
        ("calibrate", ["(default: lm)", "[m]; weights the residuals (default: 5e-05)"]),
        ("simulate-measurements", ["number of measured poses (default: 50)", "(default: tracker)"]),
        ("build-fmus", ["output folder (default: build/fmus)"]),
    ],
)
def test_main_prints_the_defaults_and_exits_0(command, shown, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    out = flat(capsys.readouterr().out)
    for text in shown:
        assert text in out
