"""Shell over a step-wise component of :mod:`controllers.components` (the HRI contract).

The component (``inputs`` / ``outputs`` dicts of arrays, ``do_step(t, h)``, ``get_state()`` /
``set_state()``) is the same object the monolithic reference simulation uses, so the FMU computes
exactly the same numbers. The shell builds it from the parameters at initialisation
(:meth:`ComponentShell.make_component`, whose ``ValueError`` messages name the parameter), copies
inputs in before and outputs out after each step, and stores ``component.get_state()`` as its
internal FMU state.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fmus.shell import Shell


class ComponentShell(Shell):
    """Base of the shells that wrap a ``controllers`` component 1:1 (same port names)."""

    component: Any = None

    def make_component(self) -> Any:  # pragma: no cover - abstract
        """Build the component from ``self.values`` (ValueError naming a bad parameter)."""
        raise NotImplementedError

    def extra_checks(self) -> list[str]:
        """Checks of parameters the component does not validate itself."""
        return []

    def check_parameters(self) -> list[str]:
        problems = self.extra_checks()
        if problems:
            return problems
        try:
            self._candidate = self.make_component()
        except (ValueError, TypeError, KeyError, OSError) as exc:
            return [str(exc)]
        return []

    def initialize(self) -> None:
        self.component = self._candidate
        self._built_with = self._parameters_copy()
        self._copy_outputs()

    def _copy_outputs(self) -> None:
        for name, arr in self.component.outputs.items():
            self.values[name][:] = arr

    def step(self, t: float, h: float) -> None:
        c = self.component
        for name, arr in c.inputs.items():
            arr[:] = self.values[name]
        c.do_step(t, h)
        self._copy_outputs()

    def internal_state(self) -> dict[str, Any]:
        return {} if self.component is None else self.component.get_state()

    def set_internal_state(self, state: dict[str, Any]) -> None:
        if not state:
            return
        # Parameters are restored before this call; constructor-time parameters live inside the
        # component, so rebuild it when they differ from those it was built with.
        params = self._parameters_copy()
        built = getattr(self, "_built_with", None)
        if (
            self.component is None
            or built is None
            or any(not np.array_equal(a, b) for a, b in zip(params, built, strict=True))
        ):
            self.component = self.make_component()
            self._built_with = params
        self.component.set_state(state)
