"""Optional dependencies: which ``robocosim[...]`` extra brings which third-party module.

The core install is what the FMUs and the co-simulation master need. Stereo-camera measurements
(OpenCV), parameter sweeps (Dask) and plots (matplotlib) are extras; a command that needs one
calls :func:`require_extra` (or holds a :func:`lazy_extra` module) so that a missing extra is a
clear message naming what to install, not a traceback. This module lives in ``plant/``, the
bottom layer, so every package may use it.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType
from typing import Any

#: Extra -> the modules it installs (``pyproject.toml``, ``[project.optional-dependencies]``).
EXTRAS: dict[str, tuple[str, ...]] = {
    "calibration": ("cv2",),
    "sweep": ("dask", "distributed", "bokeh"),
    "plots": ("matplotlib",),
}


class MissingExtraError(ImportError):
    """A module of an optional extra is not installed; the message says what to install.

    The command line reports it without a traceback and exits with status 2 (bad input: the
    environment lacks what the command was asked to do).
    """


def _message(extra: str, module: str) -> str:
    return (
        f"{module} is not installed: it comes with robocosim's '{extra}' extra; install it with "
        f"pip install 'robocosim[{extra}]' (or 'robocosim[all]'; `make setup` installs all)"
    )


def require_extra(extra: str, *modules: str) -> None:
    """Raise :class:`MissingExtraError` unless every one of ``modules`` can be imported.

    Call it on the line before the import it guards. Nothing is imported here (only looked up),
    so it costs microseconds when the modules are present.

    Parameters
    ----------
    extra : str
        The extra that installs the modules, a key of :data:`EXTRAS`.
    *modules : str
        Dotted module names; only the top-level package of each is looked up.

    Raises
    ------
    MissingExtraError
        When one of ``modules`` is not installed (the message names ``extra``).
    ValueError
        When ``extra`` is not a key of :data:`EXTRAS`.

    Examples
    --------
    >>> require_extra("plots", "json")  # present: returns None
    >>> require_extra("sweep", "no_such_module_xyz")
    Traceback (most recent call last):
    ...
    plant.extras.MissingExtraError: no_such_module_xyz is not installed: it comes with \
robocosim's 'sweep' extra; install it with pip install 'robocosim[sweep]' (or \
'robocosim[all]'; `make setup` installs all)
    """
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; expected one of {sorted(EXTRAS)}")
    for module in modules:
        top = module.partition(".")[0]
        if importlib.util.find_spec(top) is None:
            raise MissingExtraError(_message(extra, top), name=top)


class _LazyModule(ModuleType):
    """A module imported on first attribute access (or :class:`MissingExtraError` then)."""

    def __init__(self, extra: str, module: str):
        super().__init__(module)
        self.__dict__["_extra"] = extra
        self.__dict__["_module"] = None

    def _load(self) -> ModuleType:
        if self.__dict__["_module"] is None:
            require_extra(self.__dict__["_extra"], self.__name__)
            if self.__name__ == "matplotlib.pyplot":
                import matplotlib

                matplotlib.use("Agg")  # files only: never open a window or need a display
            self.__dict__["_module"] = importlib.import_module(self.__name__)
        return self.__dict__["_module"]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._load(), name)


def lazy_extra(extra: str, module: str) -> ModuleType:
    """``module`` of ``extra``, imported when first used, for a module-level import.

    A module that names an optional dependency at its top (``cv2 = lazy_extra("calibration",
    "cv2")``) then imports without the extra; only the functions that use it raise
    :class:`MissingExtraError`. ``matplotlib.pyplot`` is imported with the non-interactive
    ``Agg`` backend.

    Parameters
    ----------
    extra : str
        The extra that installs ``module``, a key of :data:`EXTRAS`.
    module : str
        Dotted name of the module to import on first use.

    Returns
    -------
    types.ModuleType
        A stand-in whose attributes are those of ``module``; the first attribute access imports
        it or raises :class:`MissingExtraError`.

    Raises
    ------
    ValueError
        When ``extra`` is not a key of :data:`EXTRAS`.

    Examples
    --------
    >>> json = lazy_extra("plots", "json")
    >>> json.dumps([1, 2])
    '[1, 2]'
    """
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; expected one of {sorted(EXTRAS)}")
    return _LazyModule(extra, module)
