"""The help of every robocosim command line: each option's default shown after its help.

``robocosim …`` (:mod:`cosim.cli`, with the subcommands of its plug-ins) and
``python -m calibration.cli`` build their parsers from :class:`HelpParser`, so ``--help`` of a
command and of each subcommand prints "(default: ...)" after every option whose default says
something. It lives in ``plant/``, the bottom layer, so that every package's command line may
use it.

Examples
--------
>>> parser = HelpParser(prog="demo")
>>> sub = parser.add_subparsers(dest="command")
>>> run = sub.add_parser("run", help="run it")
>>> _ = run.add_argument("--step", type=float, default=0.01, help="macro step [s]")
>>> _ = run.add_argument("--out", default=None, help="output folder (none: no files)")
>>> _ = run.add_argument("--quiet", action="store_true", help="print nothing")
>>> text = " ".join(run.format_help().split())
>>> "macro step [s] (default: 0.01)" in text, "(default: None)" in text, "(default: False)" in text
(True, False, False)
"""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` with "(default: ...)" after each option whose default says something.

    Defaults of ``None`` (the option is unset unless given) and ``False`` (a flag) are left
    out; such options state their behaviour when absent in their own help text.

    Parameters
    ----------
    prog : str
        The program name in the usage line.
    indent_increment : int, default 2
        Indentation per nesting level [characters].
    max_help_position : int, default 24
        Column where option help starts at most [characters].
    width : int, optional
        Line width [characters]; None takes the terminal's width minus 2.
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


class HelpParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose help, and that of every subparser it makes, uses
    :class:`HelpFormatter` unless told otherwise (subparsers are made of the parser's own
    class).

    Parameters
    ----------
    *args, **kwargs
        As :class:`argparse.ArgumentParser`; ``formatter_class`` defaults to
        :class:`HelpFormatter`.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
