"""Shell over a step-wise block (:class:`plant.blocks.SampleHoldBlock`, the HRI contract).

The block (``inputs`` / ``outputs`` dicts of arrays, ``do_step(t, h)``, ``get_state()`` /
``set_state()``: :mod:`plant.blocks`, ``controllers.components``, ``controllers.trajectory``)
is the same object the monolithic reference simulation uses, so the FMU computes exactly the
same numbers; the FMU's input and output ports carry the block's port names
(:func:`fmus.ports.signal_ports`). The shell builds it from the parameters at initialisation
(:meth:`ComponentShell.make_component`, whose ``ValueError`` messages name the parameter), copies
inputs in before and outputs out after each step, and stores ``component.get_state()`` as its
internal FMU state.

Examples
--------
The copy plan merges adjacent ports into one slice copy:

>>> import numpy as np
>>> from fmus.component_shell import _copy_plan
>>> src = np.arange(5.0)
>>> dst = np.zeros(5)
>>> plan = _copy_plan({"a": dst[:2], "b": dst[2:]}, {"a": src[:2], "b": src[2:]})
>>> len(plan)
1
>>> for d, s in plan:
...     d[:] = s
>>> dst.tolist()
[0.0, 1.0, 2.0, 3.0, 4.0]
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fmus.shell import Shell


def _copy_plan(dst: dict[str, Any], src: dict[str, Any]) -> list[tuple[Any, Any]]:
    """``(destination view, source view)`` pairs copying every port of ``src`` that ``dst``
    has (the component's ports), adjacent ports of both sides merged into one pair."""
    names = [n for n in src if n in dst]
    if not names:
        return []

    def base(a):
        return a if a.base is None else a.base

    def offset(a):
        start = a.__array_interface__["data"][0] - base(a).__array_interface__["data"][0]
        return start // a.itemsize

    runs: list[list] = []  # [dst base, dst offset, src base, src offset, length]
    for n in names:
        d, s = dst[n], src[n]
        run = [base(d), offset(d), base(s), offset(s), d.size]
        if runs:
            last = runs[-1]
            if (
                last[0] is run[0]
                and last[2] is run[2]
                and last[1] + last[4] == run[1]
                and last[3] + last[4] == run[3]
            ):
                last[4] += run[4]
                continue
        runs.append(run)
    return [(db[do : do + m], sb[so : so + m]) for db, do, sb, so, m in runs]


class ComponentShell(Shell):
    """Base of the shells that wrap a step-wise block 1:1 (same port names).

    A subclass sets ``spec`` and implements :meth:`make_component` (and, for parameters the
    block does not check itself, :meth:`extra_checks`). pythonfmu constructs it.

    Parameters
    ----------
    **kwargs
        pythonfmu's instance arguments (instance name, resources, ...), passed to
        :class:`fmus.shell.Shell`.
    """

    component: Any = None

    def make_component(self) -> Any:  # pragma: no cover - abstract
        """Build the block from ``self.values``.

        Returns
        -------
        component : plant.blocks.SampleHoldBlock
            The block in its initial state.

        Raises
        ------
        ValueError
            When a parameter is invalid (the message names it).
        """
        raise NotImplementedError

    def extra_checks(self) -> list[str]:
        """Checks of parameters the block does not validate itself.

        Returns
        -------
        problems : list of str
            One message per invalid parameter (naming it and what is expected); empty if none.
        """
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
        self._use(self._candidate)
        self._built_with = self._parameters_copy()
        self._copy_outputs()

    def _use(self, component: Any) -> None:
        """Make ``component`` the one stepped; plan the port copies (merged into one slice copy
        per contiguous run: one copy each way when the port orders agree)."""
        self.component = component
        self._copy_in = _copy_plan(component.inputs, self.values)
        self._copy_out = _copy_plan(self.values, component.outputs)
        din = {p.name: self._din[k : k + p.length] for p, k in self._din_offsets()}
        self._copy_din = (
            _copy_plan(component.input_derivatives, din) if self.interpolates_inputs else []
        )

    def _din_offsets(self) -> list[tuple[Any, int]]:
        """The Real input ports and their offsets in the flat input (and derivative) array."""
        return [
            (p, self._offset[p.name])
            for p in self.spec.by_causality("input")
            if p.type == "Real" and p.name in self._offset
        ]

    def output_derivatives(self) -> dict[str, Any]:
        """The block's output derivatives (:meth:`plant.blocks.SampleHoldBlock.output_derivatives`)
        at the current inputs and input derivatives.

        Returns
        -------
        dict of str to numpy.ndarray
            Output port -> its first time derivative [unit/s].
        """
        if self.component is None or not self.max_output_derivative_order:
            return {}
        for dst, src in self._copy_in + self._copy_din:
            dst[:] = src
        return self.component.output_derivatives()

    def _copy_outputs(self) -> None:
        for dst, src in self._copy_out:
            dst[:] = src

    def step(self, t: float, h: float) -> None:
        """Copy the inputs in, step the block from ``t`` to ``t + h``, copy the outputs out.

        Parameters
        ----------
        t : float
            Model time at the start of the step [s].
        h : float
            Communication step [s].
        """
        for dst, src in self._copy_in:
            dst[:] = src
        for dst, src in self._copy_din:
            dst[:] = src
        self.component.do_step(t, h)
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
            self._use(self.make_component())
            self._built_with = params
        self.component.set_state(state)
