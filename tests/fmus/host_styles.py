"""A small co-simulation host over fmpy's FMU2Slave that steps like real engines do.

:func:`host_steps` gives the ``(t, h)`` pairs a host passes to ``fmi2DoStep``:

- ``"count"`` (fmpy's ``simulate_fmu``): ``t_n = start + n H``, ``h = t_{n+1} - t_n``;
- ``"sum"`` (the Ecos engine): ``t += H`` with ``H`` constant, while ``t < stop - H/2``;
- ``"omsimulator"`` (OMSimulator's fixed-step master): a running sum with ``h = t_next - t``,
  ``t_next = min(t + H, stop)``, hence a last step of a rounding residue;
- a list of steps: variable steps from ``start``.

:func:`run_jacobi` steps instances connected output to input with these times (Jacobi: every
instance from the values of the previous communication point). No assertions here.
"""

from __future__ import annotations

from collections.abc import Sequence

from tests.fmus.fmu_helpers import Instance


def host_steps(mode: str | Sequence[float], start: float, stop: float, H: float):
    """The ``(t, h)`` pairs of ``fmi2DoStep`` calls a host of style ``mode`` makes."""
    steps = []
    if not isinstance(mode, str):
        t = start
        for h in mode:
            steps.append((t, h))
            t += h
        return steps
    t, n = start, 0
    while True:
        if mode == "count":
            if abs(t - stop) <= 1e-9 * H or t > stop:
                return steps
            nxt = start + (n + 1) * H
            if nxt > stop and abs(nxt - stop) > 1e-9 * H:
                nxt = stop
            steps.append((t, nxt - t))
            t = nxt
        elif mode == "sum":
            if not t < stop - H / 2:
                return steps
            steps.append((t, H))
            t += H
        elif mode == "omsimulator":
            if not t < stop:
                return steps
            nxt = t + H if t + H < stop else stop
            h = nxt - t
            steps.append((t, h))
            t += h
        else:
            raise ValueError(f"unknown host style {mode!r}")
        n += 1


def run_jacobi(
    instances: dict[str, Instance],
    connections: Sequence[tuple[str, str, str, str]],
    steps: Sequence[tuple[float, float]],
    record: dict[str, list[str]],
) -> list[list[float]]:
    """Step ``instances`` through ``steps``; ``connections`` are ``(src, output, dst, input)``
    (scalar variable names). Returns one row per communication point (the start included):
    ``[t, recorded values...]`` in the order of ``record``."""

    def sample(t: float) -> list[float]:
        row = [t]
        for name, outs in record.items():
            row += instances[name].get(outs)
        return row

    def transfer() -> None:
        values = [instances[s].get([o])[0] for s, o, _, _ in connections]
        for (_, _, d, i), v in zip(connections, values, strict=True):
            instances[d].set({i: v})

    transfer()
    rows = [sample(steps[0][0] if steps else 0.0)]
    for t, h in steps:
        for inst in instances.values():
            status = inst.step(t, h)
            if status != "ok":
                raise RuntimeError(f"doStep({t!r}, {h!r}) of {inst.slave.instanceName}: {status}")
        transfer()
        rows.append(sample(t + h))
    return rows
