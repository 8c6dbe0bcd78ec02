"""Config problems: one message per mistake, each naming the file and the key.

A :class:`Problem` is an error or a warning found while loading or validating a config. Loading
and validation collect every problem first and raise one :class:`ConfigError` listing them all,
so a user fixes a config in one round trip. Messages read
``hri.toml: connections[3]: 'plant.q[7]': FMU RobotPlant has no variable 'q[7]' (...)``.

Examples
--------
>>> from cosim.common.problems import ConfigError, Problems
>>> p = Problems("hri.toml")
>>> p.warning("simulation.step", "0.3 s does not divide the interval")
>>> p.error("connections[3]", "'plant.q[7]': FMU RobotPlant has no variable 'q[7]'")
>>> try:
...     p.raise_if_errors()
... except ConfigError as e:
...     print(e)
1 error(s) in the config:
  hri.toml: connections[3]: 'plant.q[7]': FMU RobotPlant has no variable 'q[7]'
  warning: hri.toml: simulation.step: 0.3 s does not divide the interval
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem in a config, printed as ``file: key: message``.

    Parameters
    ----------
    file : str
        The config file the problem is in, as the user named it (``"hri.toml"``).
    key : str
        The dotted key of the offending entry (``"connections[3]"``); "" for the file as a whole,
        which prints as ``file: message``.
    message : str
        What is wrong and what was expected.
    severity : str, default "error"
        ``"error"`` (the config cannot run) or ``"warning"`` (printed with a ``warning:``
        prefix; the config still runs).
    """

    file: str
    key: str
    message: str
    severity: str = "error"

    def __str__(self) -> str:
        where = f"{self.file}: {self.key}" if self.key else self.file
        prefix = "warning: " if self.severity == "warning" else ""
        return f"{prefix}{where}: {self.message}"


class ConfigError(Exception):
    """The config has errors; ``problems`` lists every one (and any warnings found with them).

    The message is ``"N error(s) in the config:"`` followed by one indented line per problem,
    errors first, then warnings.

    Parameters
    ----------
    problems : list of Problem
        Every problem found, errors and warnings, kept as the ``problems`` attribute.
    """

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        errors = [p for p in self.problems if p.severity == "error"]
        lines = [str(p) for p in errors] + [str(p) for p in self.problems if p.severity != "error"]
        head = f"{len(errors)} error(s) in the config:"
        super().__init__(head + "\n" + "\n".join("  " + line for line in lines))


class SimulationError(Exception):
    """A run failed: the message names the instance, the FMI call, the time and the FMU's log."""


def suggest(word: str, choices: Iterable[str]) -> str:
    """A ``" (did you mean 'x'?)"`` hint, or "" when nothing is close.

    Parameters
    ----------
    word : str
        The name the user wrote.
    choices : iterable of str
        The names that exist.

    Returns
    -------
    hint : str
        ``" (did you mean 'x'?)"`` with the closest choice (``difflib``), or ``""``.

    Examples
    --------
    >>> suggest("stpe", ["step", "start"])
    " (did you mean 'step'?)"
    >>> suggest("zzz", ["step"])
    ''
    """
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


class Problems:
    """Collector used while loading/validating one config file.

    Parameters
    ----------
    file : str
        The config file every collected :class:`Problem` names.
    """

    def __init__(self, file: str):
        self.file = file
        self.items: list[Problem] = []

    def error(self, key: str, message: str) -> None:
        """Collect an error.

        Parameters
        ----------
        key : str
            The dotted key of the offending entry ("" for the whole file).
        message : str
            What is wrong and what was expected.
        """
        self.items.append(Problem(self.file, key, message, "error"))

    def warning(self, key: str, message: str) -> None:
        """Collect a warning (reported, does not stop the run).

        Parameters
        ----------
        key : str
            The dotted key of the entry concerned ("" for the whole file).
        message : str
            What looks wrong.
        """
        self.items.append(Problem(self.file, key, message, "warning"))

    @property
    def errors(self) -> list[Problem]:
        """The collected problems of severity "error", in the order found."""
        return [p for p in self.items if p.severity == "error"]

    @property
    def warnings(self) -> list[Problem]:
        """The collected problems of severity "warning", in the order found."""
        return [p for p in self.items if p.severity == "warning"]

    def raise_if_errors(self) -> None:
        """Raise one :class:`ConfigError` with every problem if any is an error.

        Raises
        ------
        ConfigError
            When at least one error was collected (warnings alone do not raise).
        """
        if self.errors:
            raise ConfigError(self.items)


class UserError(Exception):
    """A user mistake outside a config (bad path, bad option): exit 2 with this message."""
