"""Input derivatives across connections: the FMI 2.0 remedy for the coupling error.

A master that holds every output over the macro step (zero-order hold) makes a first-order
error: the receiving FMU sees ``u(t_k)`` where the source has moved on, so a loop reacts half a
step late and the global error of the coupled solution is ``O(h)``. FMI 2.0 lets the source
give the time derivative of its output at the communication point
(``fmi2GetRealOutputDerivatives``, when ``maxOutputDerivativeOrder >= 1``) and the target take
it (``fmi2SetRealInputDerivatives``, when ``canInterpolateInputs``), so that it integrates with
``u(t) = u(t_k) + u'(t_k) (t - t_k)`` over its step: ``O(h^2)``.

:func:`decide` says for every scalar connection whether its first derivative travels
(``[simulation] input_derivatives = "auto"``; the default ``"off"`` holds every value) and
why not otherwise:

- ``"off"`` in the config; a connection that is not Real to Real, or not continuous;
- the source has ``maxOutputDerivativeOrder`` 0, or the target cannot interpolate inputs;
- the source is decimated (its held output is older than the target's communication point)
  or either end is iterated in an algebraic loop;
- another connected input of the target stays held for one of these reasons: an FMU that
  interpolates extrapolates its inputs together, and one held beside one extrapolated gives it
  an inconsistent step (a difference of the two, such as an error ``x_d - x``, drifts).

Only order 1 is passed (an FMU may provide more; the extrapolation over one macro step is then
already second order in the coupling).

When the value the target gets is not from its own communication point, it is shifted along
the derivative: in Gauss-Seidel a target that steps after its source sees the source's output
at ``t_{k+1}``, so it is set ``u(t_{k+1}) - h u'(t_{k+1})`` with the slope ``u'(t_{k+1})`` (the
value the tangent at ``t_{k+1}`` gives at ``t_k``), by the setting of its inputs before its step
(:meth:`DerivativeExchange.shifts`): each value is set once. In Jacobi every value is from
``t_k``.

:class:`DerivativeExchange` holds the buffers and FMI calls: the sources' derivatives in one
float64 array, and per target its value references, orders (all 1), values and slopes. The
master runs it from its Python loop and from the kernel (:mod:`cosim.engine.kernel`), making
the same calls with the same numbers.

Examples
--------
By default every connection holds its value; asked for derivatives, mock components still
give none (they declare no ``maxOutputDerivativeOrder``):

>>> from cosim.engine.derivatives import decide
>>> from cosim.engine.mock import MockComponent, mock_system
>>> parts = {"src": MockComponent("Const", outputs={"y": 2.0}),
...          "dst": MockComponent("Lag", inputs={"u": 0.0}, outputs={"x": 0.0})}
>>> [d.reason for d in decide(mock_system(parts, ["src.y -> dst.u"], stop=1.0, step=0.1))]
["input_derivatives = 'off'"]
>>> auto = mock_system(parts, ["src.y -> dst.u"], stop=1.0, step=0.1, input_derivatives="auto")
>>> [d.reason for d in decide(auto)]
['source src has maxOutputDerivativeOrder 0']
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: The derivative order passed across a connection.
ORDER = 1


@dataclass(frozen=True)
class Decision:
    """Whether one scalar connection passes its derivative, and why (not).

    Parameters
    ----------
    order : int
        The derivative order passed (0: none, values only).
    reason : str
        ``"order 1"``, or why no derivative is passed.
    """

    order: int
    reason: str


def decide(system: Any) -> list[Decision]:
    """The decision for each of ``system.links`` (module docstring).

    Parameters
    ----------
    system : cosim.config.validate.System
        The validated system.

    Returns
    -------
    list of Decision
        One per scalar connection, in the order of ``system.links``.
    """
    sim = system.config.simulation
    insts = system.instances
    grouped = {i for u in system.graph.units if len(u) > 1 for i in u}
    out = []
    for lk in system.links:
        src, dst = insts[lk.src], insts[lk.dst]
        sp, dp = lk.src_port, lk.dst_port
        if getattr(sim, "input_derivatives", "off") == "off":
            why = "input_derivatives = 'off'"
        elif sp.type != "Real" or dp.type != "Real":
            why = "not Real to Real"
        elif sp.variability != "continuous" or dp.variability != "continuous":
            why = "not a continuous signal"
        elif src.info.max_output_derivative_order < 1:
            why = f"source {src.name} has maxOutputDerivativeOrder 0"
        elif not dst.info.can_interpolate_inputs:
            why = f"target {dst.name} cannot interpolate inputs"
        elif src.decimation > 1:
            why = f"source {src.name} is decimated"
        elif lk.src in grouped or lk.dst in grouped:
            why = "in an iterated algebraic loop"
        else:
            out.append(Decision(ORDER, f"order {ORDER}"))
            continue
        out.append(Decision(0, why))
    return _whole_targets(system, out)


def _whole_targets(system: Any, decisions: list[Decision]) -> list[Decision]:
    """Values only into a target some of whose connected inputs would stay held.

    An FMU that interpolates extrapolates its inputs together: one held beside one that
    moves gives it an inconsistent picture of the step (the IOIC's error ``x_d - x`` from a
    held ``x_d`` and a moving ``x`` drifts by ``-v_d (t - t_k)``), worse than holding both.
    """
    held: dict[int, tuple[str, str]] = {}
    for lk, d in zip(system.links, decisions, strict=True):
        if not d.order and lk.dst not in held:
            held[lk.dst] = (lk.dst_port.name, d.reason)
    out = []
    for lk, d in zip(system.links, decisions, strict=True):
        if d.order and lk.dst in held:
            port, why = held[lk.dst]
            d = Decision(0, f"target {system.names[lk.dst]} holds its input {port} beside "
                            f"it: {why}")
        out.append(d)
    return out


def report(system: Any) -> list[str]:
    """One line per connection of the config: whether its derivatives travel, and why not.

    Parameters
    ----------
    system : cosim.config.validate.System
        The validated system.

    Returns
    -------
    list of str
        ``"a.y -> b.u: derivative order 1"`` or ``"...: values only (reason)"``, in the
        order of the connections (a vector connection is one line when its elements agree).
    """
    names = system.names
    by_key: dict[str, list[tuple[Any, Decision]]] = {}
    for lk, d in zip(system.links, decide(system), strict=True):
        by_key.setdefault(lk.key, []).append((lk, d))
    lines = []
    for pairs in by_key.values():
        lk = pairs[0][0]
        what = (
            f"{names[lk.src]}.{lk.src_port.name} -> {names[lk.dst]}.{lk.dst_port.name}"
            + (f" (+{len(pairs) - 1} more)" if len(pairs) > 1 else "")
        )
        said = sorted({_said(d) for _, d in pairs})
        lines.append(f"{what}: {'; '.join(said)}")
    return lines


def _said(d: Decision) -> str:
    return f"derivative order {d.order}" if d.order else f"values only ({d.reason})"


@dataclass
class Source:
    """One instance's output derivatives: read into ``view`` (a slice of the exchange's array).

    Parameters
    ----------
    vr : ctypes array of c_uint
        The outputs' value references.
    order : ctypes array of c_int
        Their orders (all :data:`ORDER`).
    view : ctypes array of c_double
        Where ``fmi2GetRealOutputDerivatives`` writes them.
    lo : int
        The first slot in the exchange's ``der`` array.
    """

    vr: Any
    order: Any
    view: Any
    lo: int


@dataclass
class Target:
    """One instance's input derivatives.

    Parameters
    ----------
    vr : ctypes array of c_uint
        The inputs' value references.
    order : ctypes array of c_int
        Their orders (all :data:`ORDER`).
    values : ctypes array of c_double
        The values :meth:`DerivativeExchange.gather` computes (shifted where ``shifted``).
    slopes : ctypes array of c_double
        The derivatives set [unit/s].
    elements : list of (int, int, bool)
        Per input: the source value's slot in ``buf["Real"]``, the derivative's slot in
        ``der``, and whether the value is shifted back by one macro step along it.
    shifted : bool
        Any element shifted (its setting before the step writes it shifted,
        :meth:`DerivativeExchange.shifts`).
    """

    vr: Any
    order: Any
    values: Any
    slopes: Any
    elements: list[tuple[int, int, bool]] = field(default_factory=list)
    shifted: bool = False


class DerivativeExchange:
    """The derivative buffers and calls of a system's connections (module docstring).

    Parameters
    ----------
    system : cosim.config.validate.System
        The validated system.
    execution : cosim.engine.execution.Execution
        Its execution (the value slots of the sources).
    algorithm : str
        ``"jacobi"`` or ``"gauss-seidel"`` (which values are shifted).

    Attributes
    ----------
    decisions : list of Decision
        Per scalar connection (:func:`decide`).
    sources : dict of int to Source
        By instance index, the instances whose output derivatives are read.
    targets : dict of int to Target
        By instance index, the instances whose input derivatives are set.
    der : numpy.ndarray
        Every source derivative [unit/s].
    """

    def __init__(self, system: Any, execution: Any, algorithm: str) -> None:
        self.decisions = decide(system)
        active = [lk for lk, d in zip(system.links, self.decisions, strict=True) if d.order]
        slot: dict[tuple[int, str], int] = {}
        per_source: dict[int, list[Any]] = {}
        for lk in active:
            key = (lk.src, lk.src_port.name)
            if key not in slot:
                per_source.setdefault(lk.src, []).append(lk.src_port)
                slot[key] = -1
        n = 0
        for i in sorted(per_source):
            for port in per_source[i]:
                slot[(i, port.name)] = n
                n += 1
        self.der = np.zeros(max(n, 1))
        self.sources = {}  # type given in the class docstring
        for i in sorted(per_source):
            ports = per_source[i]
            lo = slot[(i, ports[0].name)]
            view = (ctypes.c_double * len(ports)).from_buffer(self.der, 8 * lo)
            self.sources[i] = Source(_uints([p.vr for p in ports]), _orders(len(ports)), view, lo)
        position = {}
        if algorithm == "gauss-seidel":
            for k, unit in enumerate(system.graph.gs_units):
                for i in unit:
                    position[i] = k
        per_target: dict[int, list[Any]] = {}
        for lk in active:
            per_target.setdefault(lk.dst, []).append(lk)
        self.targets = {}  # type given in the class docstring
        for i in sorted(per_target):
            links = per_target[i]
            m = len(links)
            elements = []
            for lk in links:
                kind, value_slot = execution.pos[(lk.src, lk.src_port.name)]
                fresh = bool(position) and position[lk.src] < position[lk.dst]
                elements.append((value_slot, slot[(lk.src, lk.src_port.name)], fresh))
            self.targets[i] = Target(
                _uints([lk.dst_port.vr for lk in links]),
                _orders(m),
                (ctypes.c_double * m)(),
                (ctypes.c_double * m)(),
                elements,
                any(e[2] for e in elements),
            )

    def __bool__(self) -> bool:
        return bool(self.targets)

    def shifts(self, i: int, vrs: Any) -> dict[int, int]:
        """Which of the values a Gauss-Seidel target gets before its step are shifted.

        The setting of its inputs before its step writes ``u(t_{k+1}) - hk u'(t_{k+1})``
        itself, so each value is set once (the derivatives follow, slopes only).

        Parameters
        ----------
        i : int
            The instance's index.
        vrs : sequence of int
            The value references of the Real inputs set, in their order.

        Returns
        -------
        dict of int to int
            Position in ``vrs`` -> the slot of the slope in :attr:`der`, for every shifted
            value (empty for an instance that is no target, and in Jacobi).
        """
        tg = self.targets.get(i)
        if tg is None or not tg.shifted:
            return {}
        slope = {vr: ds for vr, (_vs, ds, fresh) in zip(tg.vr, tg.elements, strict=True)
                 if fresh}
        return {j: slope[vr] for j, vr in enumerate(vrs) if vr in slope}

    def gather(self, i: int, values: np.ndarray, hk: float) -> None:
        """Fill target ``i``'s values and slopes from the buffers (the Python path; the kernel
        computes the same: ``value - hk * slope`` where shifted).

        Parameters
        ----------
        i : int
            The target's index.
        values : numpy.ndarray
            The execution's ``buf["Real"]``.
        hk : float
            The macro step [s] (the shift of a value from ``t_{k+1}`` back to ``t_k``).
        """
        tg, der = self.targets[i], self.der
        for j, (vs, ds, fresh) in enumerate(tg.elements):
            slope = der[ds]
            tg.slopes[j] = slope
            tg.values[j] = values[vs] - hk * slope if fresh else values[vs]


def _uints(values: list[int]) -> Any:
    return (ctypes.c_uint * len(values))(*values)


def _orders(n: int) -> Any:
    return (ctypes.c_int * n)(*([ORDER] * n))
