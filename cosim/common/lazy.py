"""A package's names taken from one of its modules on first use (PEP 562 ``__getattr__``)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def reexport(package: str, source: str) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package`` that imports ``source`` on the first lookup.

    Parameters
    ----------
    package : str
        The dotted name of the package whose ``__getattr__`` this becomes.
    source : str
        The dotted name of the module whose public names the package offers.

    Returns
    -------
    callable
        ``__getattr__(name)``: the value of ``source.name``, cached in the package's globals;
        ``AttributeError`` naming the package for a name ``source`` lacks and for dunders.

    Examples
    --------
    >>> from cosim.config import load_config
    >>> load_config.__module__
    'cosim.config.schema'
    """

    def lookup(name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        try:
            value = getattr(importlib.import_module(source), name)
        except AttributeError:
            raise AttributeError(f"module '{package}' has no attribute '{name}'") from None
        vars(importlib.import_module(package))[name] = value
        return value

    return lookup
