"""C code generated from the project's CasADi functions and data, for the native FMUs.

- :func:`generate_function` writes one CasADi function as ``<name>.c`` / ``<name>.h``
  (``Function.generate`` through :class:`casadi.CodeGenerator`). A function is renamed (e.g.
  ``plant_step`` -> ``plant_step_4``) by re-wrapping its SX graph with common subexpressions
  merged, which keeps the very same operations (checked bit for bit by the tests).
- :func:`robots_source` embeds the robot catalog (``plant/robots``): each 6-joint robot with
  dynamics as its packed ``robot.dynamic_parameters()`` and joint limits, written with
  round-trip-exact literals.
- :func:`pack_table` finds how a packing function of the Python code (``pack_ntsm``,
  ``IkParameters.packed``) lays out its vector, by packing distinct marker values, so the C code
  fills the same vectors without restating the layout.

Examples
--------
A renamed function computes the same numbers; a packer's layout is read from marker values
(port ``gain`` in real slots 3-4, then the first joint's lower limit and a constant):

>>> x = ca.SX.sym("x", 2)
>>> f = ca.Function("f", [x], [ca.sin(x[0]) ** 2 + x[1]])
>>> g = renamed(f, "f_renamed")
>>> g.name(), float(g([0.3, 2.0])) == float(f([0.3, 2.0]))
('f_renamed', True)
>>> def pack(values, joint_min, joint_max):
...     return np.concatenate([values["gain"], [joint_min[0], 0.5]])
>>> pack_table(pack, {"gain": (3, 2)}, 1, constants={0.5: (SRC_SWITCHING, 0)})
[(0, 3), (0, 4), (1, 0), (3, 0)]
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from fmus.native.tables import c_double, c_string


def renamed(fn: ca.Function, name: str) -> ca.Function:
    """``fn`` as ``name`` with common subexpressions merged (:func:`casadi.cse`): the same
    operations on the same operands, each computed once (about a quarter fewer instructions for
    the plant step; bit-identical results, checked by the tests). Outputs are made dense.

    Parameters
    ----------
    fn : casadi.Function
        An SX function with dense inputs.
    name : str
        The new name.

    Returns
    -------
    casadi.Function
        The renamed function (same input and output names).

    Raises
    ------
    TypeError
        When ``fn`` is not an SX function.
    ValueError
        When an input is sparse.
    """
    if not fn.is_a("SXFunction"):
        raise TypeError(f"{fn.name()}: only SX functions are generated, got {fn.class_name()}")
    for i in range(fn.n_in()):
        if not fn.sparsity_in(i).is_dense():
            raise ValueError(f"{fn.name()}: input {fn.name_in(i)} is sparse; C needs dense")
    args = fn.sx_in()
    # dense outputs: the C caller reads every element (a structural zero is written as 0)
    outs = [ca.densify(ca.cse(out)) for out in fn.call(args)]
    return ca.Function(name, args, outs, fn.name_in(), fn.name_out())


#: Included first by every C source (binds libm symbols to the glibc 2.17 baseline).
GLIBC_HEADER = "rcs_glibc.h"


def generate_function(fn: ca.Function, name: str, folder: Path) -> dict[str, int]:
    """Write ``<name>.c`` (including :data:`GLIBC_HEADER` first) and ``<name>.h`` into
    ``folder``.

    Parameters
    ----------
    fn : casadi.Function
        The SX function (:func:`renamed` to ``name``).
    name : str
        C name of the function and its files.
    folder : pathlib.Path
        Output folder (created).

    Returns
    -------
    dict of str to int
        The work sizes ``SZ_ARG``, ``SZ_RES``, ``SZ_IW``, ``SZ_W`` read from the header.

    Raises
    ------
    RuntimeError
        When a size is missing from the header, or the function needs integer work.
    """
    folder.mkdir(parents=True, exist_ok=True)
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_int": "int"})
    gen.add(renamed(fn, name))
    gen.generate(str(folder) + "/")
    source = folder / f"{name}.c"
    source.write_text(f'#include "{GLIBC_HEADER}"\n' + source.read_text())
    header = (folder / f"{name}.h").read_text()
    sizes = {}
    for key in ("SZ_ARG", "SZ_RES", "SZ_IW", "SZ_W"):
        m = re.search(rf"#define {re.escape(name)}_{key} (\d+)", header)
        if m is None:
            raise RuntimeError(f"{name}.h: no {name}_{key} in the CasADi header")
        sizes[key] = int(m.group(1))
    if sizes["SZ_IW"] != 0:
        raise RuntimeError(f"{name}: needs integer work ({sizes['SZ_IW']}); not supported")
    return sizes


def _array(ctype: str, name: str, values) -> str:
    return f"static const {ctype} {name}[] = {{{', '.join(values)}}};"


def embedded_robots(n: int):
    """The catalog robots a native FMU embeds: ``n`` joints and dynamics, sorted by name.

    Parameters
    ----------
    n : int
        Joints.

    Returns
    -------
    list of tuple
        ``(name, robot)`` pairs.

    Raises
    ------
    RuntimeError
        When the catalog has no such robot.
    """
    from plant.catalog import load_robot, robot_names

    robots = []
    for name in robot_names():
        robot = load_robot(name)
        if robot.n == n and robot.has_dynamics:
            robots.append((name, robot))
    if not robots:
        raise RuntimeError(f"no {n}-joint robot with dynamics in plant/robots")
    return robots


def robots_source(n: int, robots: list | None = None) -> tuple[str, str]:
    """The embedded robots (default the catalog's, see :func:`embedded_robots`) as C.

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure.
    robots : list of tuple or None, optional
        ``(name, robot)`` pairs to embed, each of that chain and with dynamics (default
        ``None``: :func:`embedded_robots`).

    Returns
    -------
    header : str
        ``robots.h``: the sizes as macros.
    source : str
        ``robots.c``: per robot its packed dynamic parameters and joint limits
        (round-trip-exact literals), and the table ``rcs_robots``.

    Raises
    ------
    RuntimeError
        When a robot's dynamic parameter vector has the wrong size.
    """
    from plant.structure import as_structure

    chain = as_structure(n)
    robots = embedded_robots(chain.n) if robots is None else robots
    n_dyn, n_kin, n = chain.n_dynamic_parameters, chain.n_kinematic_parameters, chain.n
    body = ["/* Generated by fmus/native/codegen.py; do not edit. */"]
    body.append('#include "robots.h"')
    entries = []
    for i, (name, robot) in enumerate(robots):
        p = robot.dynamic_parameters()
        if robot.n != n or p.size != n_dyn:
            raise RuntimeError(f"robot {name}: {p.size} dynamic parameters, expected {n_dyn}")
        about = " ".join((robot.source or robot.description).split())[:200]
        body.append(f"/* {name}: {about.replace('*/', '* /').replace('/*', '/ *')} */")
        body.append(_array("double", f"P_DYN_{i}", map(c_double, p)))
        body.append(_array("double", f"Q_MIN_{i}", map(c_double, robot.joint_min)))
        body.append(_array("double", f"Q_MAX_{i}", map(c_double, robot.joint_max)))
        entries.append(f"    {{{c_string(name)}, P_DYN_{i}, Q_MIN_{i}, Q_MAX_{i}}},")
    body += ["const rcs_robot rcs_robots[] = {", *entries, "};"]
    body.append(f"const size_t rcs_n_robots = {len(robots)};")
    body.append(f"const size_t rcs_n_dyn = {n_dyn};")
    body.append(f"const size_t rcs_n_kin = {n_kin};")
    body.append(f"const int rcs_robot_joints = {n};")
    header = "\n".join(
        [
            "/* Generated by fmus/native/codegen.py; do not edit. */",
            "#ifndef RCS_ROBOTS_H",
            "#define RCS_ROBOTS_H",
            '#include "rcs_fmu.h"',
            f"#define RCS_N_DYN {n_dyn}",
            f"#define RCS_N_KIN {n_kin}",
            f"#define RCS_JOINTS {n}",
            "#endif",
            "",
        ]
    )
    return header, "\n".join(body) + "\n"


# Sources of a packed entry (kind codes shared with trajectory_controller.c).
SRC_REAL, SRC_JOINT_MIN, SRC_JOINT_MAX, SRC_SWITCHING = 0, 1, 2, 3


def pack_table(
    pack: Callable[[dict[str, np.ndarray], np.ndarray, np.ndarray], np.ndarray],
    ports: dict[str, tuple[int, int]],
    n: int,
    constants: dict[float, tuple[int, int]] | None = None,
) -> list[tuple[int, int]]:
    """Layout of a packed vector as ``[(kind, index)]``.

    The packer is fed with marker values: each element ``i`` of each port gets a distinct
    marker, as do the joint limits. Every packed entry must be a marker (kind
    :data:`SRC_REAL` with the real slot, :data:`SRC_JOINT_MIN`/``MAX`` with the joint) or one
    of ``constants``; anything else is an error.

    Parameters
    ----------
    pack : callable
        ``pack(values, joint_min, joint_max) -> vector``, the Python packer.
    ports : dict of str to tuple of int
        Port name to (first real slot, length).
    n : int
        Joints (length of the joint limit vectors).
    constants : dict of float to tuple of int or None, optional
        Constant entries the packer may write: value to (kind, index) (default ``None``).

    Returns
    -------
    list of tuple of int
        ``(kind, index)`` per packed entry.

    Raises
    ------
    RuntimeError
        When a packed entry is neither a marker nor a constant.
    """
    marker = 1000.0
    where: dict[float, tuple[int, int]] = dict(constants or {})
    values = {}
    for name, (first, length) in ports.items():
        arr = np.empty(length)
        for i in range(length):
            marker += 1.0
            arr[i] = marker
            where[marker] = (SRC_REAL, first + i)
        values[name] = arr
    lo = -1e6 - np.arange(n, dtype=float)  # wide limits: every margin check passes
    hi = 1e6 + np.arange(n, dtype=float)
    for j in range(n):
        where[float(lo[j])] = (SRC_JOINT_MIN, j)
        where[float(hi[j])] = (SRC_JOINT_MAX, j)
    packed = np.asarray(pack(values, lo, hi), dtype=float).ravel()
    table = []
    for k, v in enumerate(packed):
        if float(v) not in where:
            raise RuntimeError(f"packed entry {k} = {v!r} is no marker: layout unknown")
        table.append(where[float(v)])
    return table


def pack_table_source(name: str, table: list[tuple[int, int]]) -> str:
    """C definition of a layout table of :func:`pack_table`.

    Parameters
    ----------
    name : str
        C name of the table.
    table : list of tuple of int
        ``(kind, index)`` rows.

    Returns
    -------
    str
        ``const int <name>[<rows>][2] = {{kind, index}, ...};``

    Examples
    --------
    >>> pack_table_source("layout", [(0, 3), (1, 0)])
    'const int layout[2][2] = {{0, 3}, {1, 0}};'
    """
    rows = ", ".join(f"{{{k}, {i}}}" for k, i in table)
    return f"const int {name}[{len(table)}][2] = {{{rows}}};"


def scaled_indices(original: np.ndarray, scaled: np.ndarray, factor: float) -> list[int]:
    """Indices where ``scaled == original * factor`` differs from ``original`` (a scaling mask),
    checking that every other entry is unchanged.

    Parameters
    ----------
    original : numpy.ndarray
        The vector before scaling.
    scaled : numpy.ndarray
        The vector after scaling some entries by ``factor``.
    factor : float
        The scale factor.

    Returns
    -------
    list of int
        The scaled indices.

    Raises
    ------
    RuntimeError
        When a changed entry is not ``original * factor``.

    Examples
    --------
    >>> scaled_indices(np.array([1.0, 2.0, 3.0]), np.array([1.0, 4.0, 3.0]), 2.0)
    [1]
    """
    idx = []
    for i, (a, b) in enumerate(zip(original, scaled, strict=True)):
        if a == b:
            continue
        if b != a * factor:
            raise RuntimeError(f"entry {i}: {b!r} is not {a!r} * {factor}")
        idx.append(i)
    return idx
