"""Config problems: one message per mistake, each naming the file and the key.

A :class:`Problem` is an error or a warning found while loading or validating a config. Loading
and validation collect every problem first and raise one :class:`ConfigError` listing them all,
so a user fixes a config in one round trip. Messages read
``hri.toml: connections[3]: 'plant.q[7]': FMU RobotPlant has no variable 'q[7]' (...)``.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem in a config: ``file: key: message``; severity is "error" or "warning"."""

    file: str
    key: str
    message: str
    severity: str = "error"

    def __str__(self) -> str:
        where = f"{self.file}: {self.key}" if self.key else self.file
        prefix = "warning: " if self.severity == "warning" else ""
        return f"{prefix}{where}: {self.message}"


class ConfigError(Exception):
    """The config has errors; ``problems`` lists every one (and any warnings found with them)."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        errors = [p for p in self.problems if p.severity == "error"]
        lines = [str(p) for p in errors] + [str(p) for p in self.problems if p.severity != "error"]
        head = f"{len(errors)} error(s) in the config:"
        super().__init__(head + "\n" + "\n".join("  " + line for line in lines))


class SimulationError(Exception):
    """A run failed: the message names the instance, the FMI call, the time and the FMU's log."""


def suggest(word: str, choices: Iterable[str]) -> str:
    """A ``" (did you mean 'x'?)"`` hint, or "" when nothing is close."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


class Problems:
    """Collector used while loading/validating one config file."""

    def __init__(self, file: str):
        self.file = file
        self.items: list[Problem] = []

    def error(self, key: str, message: str) -> None:
        self.items.append(Problem(self.file, key, message, "error"))

    def warning(self, key: str, message: str) -> None:
        self.items.append(Problem(self.file, key, message, "warning"))

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.items if p.severity == "error"]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.items if p.severity == "warning"]

    def raise_if_errors(self) -> None:
        if self.errors:
            raise ConfigError(self.items)
