"""Variable names of FMUs: structured vectors (``q[1]..q[n]``), ranges, and messages about them.

FMI 2.0 structured naming writes vector elements as ``q[1]``, ``q[2]``, ... A config may name the
whole vector (``q``), a range (``q[2..4]``) or one element (``q[3]``). FMI 3.0 array variables
get the same element names (``A[i,j]`` for 2-D, :mod:`cosim.fmi.fmi3`) and are named the same way.

Examples
--------
A component with a 3-vector output ``q`` and a scalar ``tau`` (a mock, no FMU file):

>>> from cosim.engine.mock import MockComponent
>>> from cosim.fmi.names import compress_names, resolve
>>> info = MockComponent("Plant", outputs={"q[1]": 0, "q[2]": 0, "q[3]": 0, "tau": 0}).info
>>> [p.name for p in resolve(info, "q")]
['q[1]', 'q[2]', 'q[3]']
>>> [p.name for p in resolve(info, "q[2..3]")]
['q[2]', 'q[3]']
>>> resolve(info, "q[4]") is None
True
>>> compress_names(["q[1]", "q[2]", "q[3]", "tau"])
'q[1..3], tau'
"""

from __future__ import annotations

import re

from cosim.common.problems import suggest
from cosim.fmi.components import ComponentInfo, Port

_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


def vector_elements(info: ComponentInfo, base: str) -> list[Port]:
    """``base[1]..base[n]`` of an FMU (structured naming), in index order; [] if none.

    Parameters
    ----------
    info : ComponentInfo
        The FMU's (or mock's) static description.
    base : str
        The vector's base name (``"q"`` for ``q[1]..q[n]``).

    Returns
    -------
    elements : list of cosim.fmi.components.Port
        The elements ``base[1]..base[n]`` in index order; ``[]`` when there are none or the
        indices are not exactly ``1..n`` (a gap or a 0-based vector is not a vector here).
    """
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
    """The message for a variable name the FMU does not have, with a hint.

    Parameters
    ----------
    info : ComponentInfo
        The FMU's static description.
    var : str
        The name as written in the config (scalar, element ``q[7]`` or range ``q[2..9]``).

    Returns
    -------
    message : str
        ``"FMU <model> has no variable '<var>'"`` followed by the vector's extent
        (``" (it has q[1]..q[6])"``) when the base name is a vector, else a
        ``" (did you mean ...?)"`` hint when a name is close.
    """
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
    range of them (``f_ext[1..3]``).

    Parameters
    ----------
    info : ComponentInfo
        The FMU's static description.
    var : str
        A variable name (``"tau"``, ``"q[3]"``, an FMI 3.0 array element ``"A[1,2]"``), a
        vector's base name (``"q"``), an FMI 3.0 array variable (``"A"``: its elements
        row-major) or a 1-based inclusive range (``"f_ext[1..3]"``).

    Returns
    -------
    ports : list of cosim.fmi.components.Port or None
        The variables named, in index order; ``None`` when the name matches nothing or the
        range is out of ``1..n``.
    """
    if var in info.variables:
        return [info.variables[var]]
    if var in info.arrays:  # an FMI 3.0 array variable, every element (row-major)
        return [info.variables[n] for n in info.arrays[var]]
    m = _RANGE.match(var)
    if m:
        base, a, b = m.group(1), int(m.group(2)), int(m.group(3))
        elems = vector_elements(info, base)
        if 1 <= a <= b <= len(elems):
            return elems[a - 1 : b]
        return None
    return vector_elements(info, var) or None


def compress_names(names: list[str]) -> str:
    """``['u[1]', 'u[2]', 'u[3]', 'v']`` -> ``"u[1..3], v"`` (runs of structured indices).

    Parameters
    ----------
    names : list of str
        Variable names, in the order to print them.

    Returns
    -------
    text : str
        The names joined by ``", "``, each run of consecutive indices of one base written
        as ``base[a..b]``.
    """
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
    """The causality with its indefinite article, for messages.

    Parameters
    ----------
    causality : str
        An FMI causality (``"input"``, ``"parameter"``, ...).

    Returns
    -------
    phrase : str
        ``"an input"``, ``"a parameter"``, ...
    """
    return f"an {causality}" if causality[0] in "aeiouAEIOU" else f"a {causality}"


_HEAD = re.compile(r"^(.*?)(?:\s+\[([^\[\]]*)\])?$")


def split_header(text: str) -> tuple[str, str | None]:
    """A column header's name and unit: ``"name [unit]"`` or ``"name"``.

    The unit is the last bracketed group after white space; brackets that follow the name
    directly are part of it (an FMI vector element such as ``f_ext[1]``).

    Parameters
    ----------
    text : str
        The header cell (surrounding white space is ignored).

    Returns
    -------
    name : str
        The variable name (``"plant.f_ext[1]"``).
    unit : str or None
        The unit (``"N"``), or None when the header has none.

    Examples
    --------
    >>> split_header("time [s]")
    ('time', 's')
    >>> split_header("plant.f_ext[1] [N]")
    ('plant.f_ext[1]', 'N')
    >>> split_header("plant.tau_d[1]")
    ('plant.tau_d[1]', None)
    """
    name, unit = _HEAD.match(text.strip()).groups()
    return name, unit
