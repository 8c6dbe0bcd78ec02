"""Variable names of FMUs: structured vectors (``q[1]..q[n]``), ranges, and messages about them.

FMI 2.0 structured naming writes vector elements as ``q[1]``, ``q[2]``, ... A config may name the
whole vector (``q``), a range (``q[2..4]``) or one element (``q[3]``).
"""

from __future__ import annotations

import re

from cosim.components import ComponentInfo, Port
from cosim.problems import suggest

_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


def vector_elements(info: ComponentInfo, base: str) -> list[Port]:
    """``base[1]..base[n]`` of an FMU (structured naming), in index order; [] if none."""
    found: dict[int, Port] = {}
    for name, port in info.variables.items():
        m = _INDEXED.match(name)
        if m and m.group(1) == base:
            found[int(m.group(2))] = port
    n = len(found)
    if n and sorted(found) == list(range(1, n + 1)):
        return [found[k] for k in range(1, n + 1)]
    return []


def no_variable(info: ComponentInfo, var: str) -> str:
    msg = f"FMU {info.model_name} has no variable '{var}'"
    m = _RANGE.match(var) or _INDEXED.match(var)
    base = m.group(1) if m else var
    elems = vector_elements(info, base)
    if elems:
        return msg + f" (it has {elems[0].name}..{elems[-1].name})"
    return msg + suggest(var, info.variables)


_RANGE = re.compile(r"^(.*)\[(\d+)\.\.(\d+)\]$")


def resolve(info: ComponentInfo, var: str) -> list[Port] | None:
    """A scalar variable, the elements of a vector written by its base name (``q``), or a
    range of them (``f_ext[1..3]``)."""
    if var in info.variables:
        return [info.variables[var]]
    m = _RANGE.match(var)
    if m:
        base, a, b = m.group(1), int(m.group(2)), int(m.group(3))
        elems = vector_elements(info, base)
        if 1 <= a <= b <= len(elems):
            return elems[a - 1 : b]
        return None
    return vector_elements(info, var) or None


def compress_names(names: list[str]) -> str:
    """``['u[1]', 'u[2]', 'u[3]', 'v']`` -> ``"u[1..3], v"`` (runs of structured indices)."""
    parts: list[str] = []
    run: tuple[str, int, int] | None = None
    for name in names + [""]:
        m = _INDEXED.match(name)
        if m and run and m.group(1) == run[0] and int(m.group(2)) == run[2] + 1:
            run = (run[0], run[1], run[2] + 1)
            continue
        if run:
            parts.append(
                f"{run[0]}[{run[1]}]" if run[1] == run[2] else f"{run[0]}[{run[1]}..{run[2]}]"
            )
            run = None
        if m:
            run = (m.group(1), int(m.group(2)), int(m.group(2)))
        elif name:
            parts.append(name)
    return ", ".join(parts)


def article(causality: str) -> str:
    return f"an {causality}" if causality[0] in "aeiouAEIOU" else f"a {causality}"
