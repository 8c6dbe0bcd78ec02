r"""Input signals from CSV files (``[[inputs]]`` in the config), sampled on the master's grid.

File format (the same style as our results CSV)::

    time [s],plant.f_ext[1] [N],ctrl.mode,ctrl.enabled
    0.0,0.0,1,true
    0.5,2.5,2,false

The first column is the time in seconds (``time`` or ``time [s]``), non-decreasing (two rows at
the same time make a step change: the later row holds from then on). Every other column names
one input variable ``instance.variable`` (a vector element as ``plant.f_ext[1]``), optionally
followed by a space and its unit in brackets (``plant.f_ext[1] [N]``), which must then equal the
FMU's unit. Values: Real numbers; Integer and Enumeration integers; Boolean ``0``/``1``
or ``true``/``false``; String any text.

At every communication point ``t_k`` the value is the last row at or before ``t_k``
(``interpolation = "hold"``, the default) or, for Real columns with ``interpolation =
"linear"``, interpolated between the rows around ``t_k``. Before the first row the first value
holds, after the last row the last one (both with a warning). The master writes the value for
``t_k`` before the instances step from ``t_k``, so an input is held over each macro step.

Examples
--------
A mock integrator ``x' = u`` driven by a file that holds ``u = 1`` until 0.5 s and ``u = 3``
after: ``x(1) = 0.5 * 1 + 0.5 * 3 = 2`` [m].

>>> import tempfile
>>> from pathlib import Path
>>> import numpy as np
>>> from cosim.config import (Config, InputFileConfig, InstanceConfig, OutputConfig,
...                           SimulationConfig)
>>> from cosim.engine.master import run
>>> from cosim.engine.mock import MockComponent
>>> from cosim.config.validate import validate
>>> integ = MockComponent("Integrator", inputs={"u": 0.0}, outputs={"x": 0.0},
...                       units={"u": "m/s", "x": "m"},
...                       step=lambda t, h, v: v.update(x=v["x"] + h * v["u"]))
>>> with tempfile.TemporaryDirectory() as tmp:
...     u = Path(tmp, "u.csv")
...     _ = u.write_text("time [s],int.u [m/s]\n0.0,1.0\n0.5,3.0\n")
...     cfg = Config(Path(tmp, "sys.toml"),
...                  {"int": InstanceConfig("int", Path("<mock>"), key="instances.int")},
...                  [], SimulationConfig(stop=1.0, step=0.1), OutputConfig(["int.x"]),
...                  inputs=[InputFileConfig(u, "hold", "inputs[0]")])
...     system = validate(cfg, infos={"int": integ.info})
>>> system.inputs.tables["Real"][:, 0].tolist()  # u at t_0..t_10
[1.0, 1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0]
>>> np.round(run(system, {"int": integ}).column("int.x"), 6).tolist()
[0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.8, 1.1, 1.4, 1.7, 2.0]
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.common.problems import Problems, suggest
from cosim.fmi.components import INT_RANGE, KINDS, Port
from cosim.fmi.names import article, no_variable, split_header

#: ``f_ext[1][N]``: an element with its unit glued on (the unit needs a space before it).
_GLUED_UNIT = re.compile(r"^(.*\])\[([^\[\]]*)\]$")


@dataclass
class InputColumn:
    """One file column driving input ``port`` of instance ``instance``.

    Parameters
    ----------
    instance : int
        The instance's index.
    port : cosim.fmi.components.Port
        The input it drives.
    key : str
        Where the column is in the config (``"inputs[0].file[plant.f_ext[1]]"``).
    values : numpy.ndarray or list of bytes
        The value at each communication point t_0..t_N (a list of UTF-8 bytes for String).
    """

    instance: int
    port: Port
    key: str
    values: Any  # on the grid t_0..t_N (np.ndarray, or a list for String)


@dataclass
class InputSignals:
    """Every file-driven input; ``tables[kind]`` is (N + 1) x columns of that kind.

    Parameters
    ----------
    columns : list of InputColumn
        Every column of every file, in file order (default none).
    tables : dict of str to array
        Per kind (Real float64, Integer and Boolean int32: ``(N + 1, columns)`` arrays; String
        a list of N + 1 rows), the columns of that kind in ``columns`` order.
    """

    columns: list[InputColumn] = field(default_factory=list)
    tables: dict[str, Any] = field(default_factory=dict)


def grid(start: float, stop: float, step: float, n: int) -> np.ndarray:
    """The communication points t_0..t_N (``t_N = stop``), as the master computes them.

    Parameters
    ----------
    start : float
        Start time [s].
    stop : float
        Stop time [s].
    step : float
        Macro step h [s].
    n : int
        Number of macro steps N.

    Returns
    -------
    times : numpy.ndarray
        ``start + k * h`` for k = 0..N-1, then ``stop`` exactly; shape (N + 1,).

    Examples
    --------
    >>> grid(0.0, 0.25, 0.1, 3).tolist()  # the last step is shortened to end at stop
    [0.0, 0.1, 0.2, 0.25]
    """
    t = start + np.arange(n + 1) * step
    t[-1] = stop
    return t


def _parse(text: str, port: Port) -> Any:
    s = text.strip()
    if port.type in ("Real", "Float64", "Float32"):
        v = float(s)
        if not math.isfinite(v):
            raise ValueError("not finite")
        return v
    if port.type in INT_RANGE:
        try:
            n = int(s)  # exact, also beyond 2^53
        except ValueError:
            v = float(s)
            if v != int(v):
                raise ValueError("not an integer") from None
            n = int(v)
        lo, hi = INT_RANGE[port.type]
        if not lo <= n <= hi:
            raise ValueError(f"outside the range of the type ({lo} .. {hi})")
        return n
    if port.type == "Boolean":
        low = s.lower()
        if low in ("1", "true", "1.0"):
            return 1
        if low in ("0", "false", "0.0"):
            return 0
        raise ValueError("expected 0, 1, true or false")
    return text


def load_inputs(cfg: Any, insts: list, links: list, n_steps: int, p: Problems) -> InputSignals:
    """Read every ``[[inputs]]`` file and sample it on the grid; problems go to ``p``.

    Parameters
    ----------
    cfg : Config
        The config (its ``inputs`` and ``simulation``).
    insts : list of ResolvedInstance
        The instances, for names and variables.
    links : list of Link
        The connections: an input they drive cannot also be driven by a file.
    n_steps : int
        Number of macro steps N.
    p : Problems
        The collector: unreadable files, bad headers or values, unknown or non-input
        variables, unit mismatches and inputs driven twice are errors; a file starting after
        the start or ending before the stop is a warning.

    Returns
    -------
    signals : InputSignals
        The columns that could be read, sampled on t_0..t_N.
    """
    sim = cfg.simulation
    t_grid = grid(sim.start, sim.stop, sim.step, n_steps)
    by_name = {r.name: k for k, r in enumerate(insts)}
    driven = {(lk.dst, lk.dst_port.name): lk.key for lk in links}
    out = InputSignals()
    for spec in cfg.inputs:
        key = spec.key
        where = f"{key}.file"
        try:
            with spec.file.open(encoding="utf-8", newline="") as f:
                rows = list(csv.reader(f))
        except (OSError, UnicodeDecodeError) as e:
            p.error(where, f"cannot read {spec.file}: {e}")
            continue
        rows = [r for r in rows if r and any(c.strip() for c in r)]
        if len(rows) < 2:
            p.error(where, f"{spec.file.name}: expected a header and at least one row")
            continue
        head = [split_header(h) for h in rows[0]]
        if head[0][0].lower() != "time" or head[0][1] not in (None, "s"):
            p.error(
                where, f"{spec.file.name}: the first column must be 'time [s]', got {rows[0][0]!r}"
            )
            continue
        body = rows[1:]
        bad = [j + 2 for j, r in enumerate(body) if len(r) != len(head)]
        if bad:
            p.error(where, f"{spec.file.name}: line {bad[0]} has not {len(head)} fields")
            continue
        try:
            times = np.array([float(r[0]) for r in body])
        except ValueError as e:
            p.error(where, f"{spec.file.name}: bad time value: {e}")
            continue
        if not np.all(np.isfinite(times)) or np.any(np.diff(times) < 0):
            p.error(where, f"{spec.file.name}: the times must be finite and non-decreasing")
            continue
        if times[0] > sim.start + 1e-12 * max(1.0, abs(sim.start)):
            p.warning(
                where,
                f"{spec.file.name} starts at {times[0]:g} s, after the start "
                f"{sim.start:g} s: its first row holds until then",
            )
        if times[-1] < sim.stop - 1e-12 * max(1.0, abs(sim.stop)):
            p.warning(
                where,
                f"{spec.file.name} ends at {times[-1]:g} s, before the stop "
                f"{sim.stop:g} s: its last row holds from then on",
            )
        idx = np.clip(
            np.searchsorted(times, t_grid + 1e-12 * np.maximum(1.0, np.abs(t_grid)), side="right")
            - 1,
            0,
            len(times) - 1,
        )
        for c, (name, unit) in enumerate(head[1:], start=1):
            ckey = f"{where}[{name}]"
            inst, _, var = name.partition(".")
            if inst not in by_name:
                p.error(ckey, f"'{name}': no instance '{inst}'{suggest(inst, by_name)}")
                continue
            i = by_name[inst]
            info = insts[i].info
            if info is None:
                continue
            if var not in info.variables:
                glued = _GLUED_UNIT.match(var)
                hint = (
                    f" (a unit goes after a space: '{inst}.{glued[1]} [{glued[2]}]')"
                    if glued and glued[1] in info.variables
                    else ""
                )
                p.error(ckey, f"'{name}': {no_variable(info, var)}{hint}")
                continue
            port = info.variables[var]
            if port.causality != "input":
                p.error(ckey, f"'{name}' is {article(port.causality)}, expected an input")
                continue
            if (i, var) in driven:
                p.error(ckey, f"input '{name}' is driven twice (also by {driven[(i, var)]})")
                continue
            if unit and port.unit and unit != port.unit:
                p.error(ckey, f"'{name}': the file gives [{unit}], the FMU's unit is [{port.unit}]")
                continue
            try:
                vals = [_parse(r[c], port) for r in body]
            except ValueError as e:
                row = next(j for j, r in enumerate(body) if not _ok(r[c], port))
                p.error(
                    ckey,
                    f"'{name}' line {row + 2}: {r_text(body[row][c])} is not "
                    f"{'an' if port.type[0] in 'IE' else 'a'} {port.type} value ({e})",
                )
                continue
            driven[(i, var)] = ckey
            if port.type == "String":
                values: Any = [vals[j].encode("utf-8") for j in idx]
            elif port.kind == "Real" and spec.interpolation == "linear":
                values = np.interp(t_grid, times, np.array(vals, dtype=float))
            else:  # 64-bit integers as Python ints: exact (numpy would round some to float)
                wide = port.kind in ("Int64", "UInt64")
                values = np.array(vals, dtype=object if wide else None)[idx]
            out.columns.append(InputColumn(i, port, ckey, values))
    for kind in KINDS:
        cols = [c.values for c in out.columns if c.port.kind == kind]
        if kind == "String":
            out.tables[kind] = [list(r) for r in zip(*cols, strict=True)] if cols else []
        elif cols:
            dtype = {"Real": np.float64, "Int64": np.int64, "UInt64": np.uint64}.get(kind, np.int32)
            out.tables[kind] = np.ascontiguousarray(np.stack(cols, axis=1).astype(dtype))
    return out


def _ok(text: str, port: Port) -> bool:
    try:
        _parse(text, port)
    except ValueError:
        return False
    return True


def r_text(s: str) -> str:
    """A cell's text for messages: stripped, quoted, cut to 40 characters.

    Parameters
    ----------
    s : str
        The cell.

    Returns
    -------
    text : str
        ``repr`` of the stripped cell, at most 40 characters.
    """
    return repr(s.strip())[:40]
