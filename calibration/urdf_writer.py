"""Write new joint origins into a URDF's text, leaving every other character as it was.

A calibrated URDF must stay the user's file: comments, the order of elements and attributes,
quotes, indentation, ``<transmission>``, ``<gazebo>`` and mesh elements all come back unchanged.
Re-serialising a parsed tree would lose the comments and reformat the file, so the edit works on
the text: a small scanner walks the markup (skipping comments, CDATA, processing instructions and
the DOCTYPE), finds each named ``<joint>`` that is a direct child of ``<robot>`` (joints named
inside ``<transmission>`` are other elements) and, in it, the direct child ``<origin>``, whose
``xyz`` and ``rpy`` values are replaced in place (the attribute is added when missing). A joint
without ``<origin>`` (URDF's identity) gets one, inserted after its start tag with the
indentation of its first child.

Numbers are written with ``repr``: the shortest text that reads back as the same double, so the
written file carries the calibrated transform to the last bit. Angles follow URDF's ``rpy``:
``R = Rz(yaw) Ry(pitch) Rx(roll)`` (:func:`plant.robot.rpy_to_matrix`).

Examples
--------
>>> import numpy as np
>>> text = '''<robot name="arm">
...   <!-- the shoulder -->
...   <joint name="j1" type="revolute">
...     <origin rpy="0 0 0" xyz="0 0 0.1"/>
...     <parent link="base"/><child link="l1"/>
...   </joint>
... </robot>'''
>>> T = np.eye(4)
>>> T[:3, 3] = [0.0, 0.0, 0.1015]
>>> print(set_joint_origins(text, {"j1": T}))
<robot name="arm">
  <!-- the shoulder -->
  <joint name="j1" type="revolute">
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.1015"/>
    <parent link="base"/><child link="l1"/>
  </joint>
</robot>
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from plant.robot import matrix_to_rpy

_NAME = r"[A-Za-z_:][-\w:.]*"
_ATTRIBUTE = re.compile(r"""(?P<key>[^\s=/>]+)\s*=\s*(?P<quote>["'])(?P<value>.*?)(?P=quote)""",
                        re.S)
_MARKUP = re.compile(
    r"<!--.*?-->"
    r"|<!\[CDATA\[.*?\]\]>"
    r"|<\?.*?\?>"
    r"|<!DOCTYPE(?:[^\[>]|\[.*?\])*>"
    rf"|<(?P<close>/?)(?P<tag>{_NAME})(?P<attrs>(?:\s+[^\s=/>]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*)"
    r"\s*(?P<empty>/?)>",
    re.S,
)


class UrdfEditError(ValueError):
    """A URDF whose joints cannot take the new origins (unknown or repeated joint, bad markup)."""


def format_numbers(values: np.ndarray) -> str:
    """Space-separated numbers that read back as the same doubles.

    Parameters
    ----------
    values : numpy.ndarray
        The numbers, shape (k,).

    Returns
    -------
    str
        ``repr`` of each float (``-0.0`` written as ``0.0``), separated by one space.

    Examples
    --------
    >>> format_numbers(np.array([0.1, -0.0, 1e-17]))
    '0.1 0.0 1e-17'
    """
    return " ".join(repr(float(v) + 0.0) for v in np.asarray(values, dtype=float).ravel())


def origin_values(T: np.ndarray) -> tuple[str, str]:
    """The ``xyz`` and ``rpy`` attribute texts of a 4x4 joint origin.

    Parameters
    ----------
    T : numpy.ndarray
        The joint origin, parent link frame to joint frame, 4x4 (translation in m).

    Returns
    -------
    xyz : str
        The translation [m], :func:`format_numbers`.
    rpy : str
        Roll, pitch, yaw [rad] of :func:`plant.robot.matrix_to_rpy`.
    """
    T = np.asarray(T, dtype=float)
    return format_numbers(T[:3, 3]), format_numbers(np.array(matrix_to_rpy(T[:3, :3])))


def _attributes(text: str) -> dict[str, re.Match]:
    return {m.group("key"): m for m in _ATTRIBUTE.finditer(text)}


def _edit_origin_tag(tag: str, xyz: str, rpy: str) -> str:
    """The ``<origin ...>`` tag with its ``xyz`` and ``rpy`` values replaced (or added)."""
    attrs = _attributes(tag)
    edits = []  # (start, end, replacement), applied from the back
    missing = []
    for key, value in (("xyz", xyz), ("rpy", rpy)):
        if key in attrs:
            m = attrs[key]
            edits.append((m.start("value"), m.end("value"), value))
        else:
            missing.append(f' {key}="{value}"')
    for start, end, value in sorted(edits, reverse=True):
        tag = tag[:start] + value + tag[end:]
    if missing:
        end = len(tag) - (2 if tag.endswith("/>") else 1)
        while end > 0 and tag[end - 1].isspace():
            end -= 1
        tag = tag[:end] + "".join(missing) + tag[end:]
    return tag


def set_joint_origins(text: str, origins: Mapping[str, np.ndarray], source: str = "URDF") -> str:
    """The URDF text with the origins of the named joints replaced; nothing else changes.

    Parameters
    ----------
    text : str
        The URDF document.
    origins : Mapping of str to numpy.ndarray
        Joint name -> new origin (parent link frame to joint frame, 4x4, translation in m).
    source : str, optional
        The file name used in error messages (default ``"URDF"``).

    Returns
    -------
    str
        The document with only those joints' ``<origin xyz rpy>`` values changed (an
        ``<origin>`` inserted where a joint had none).

    Raises
    ------
    UrdfEditError
        When a named joint is not a ``<joint>`` of ``<robot>``, appears twice, or its
        markup does not close.
    """
    values = {name: origin_values(T) for name, T in origins.items()}
    edits: list[tuple[int, int, str]] = []
    stack: list[str] = []
    seen: set[str] = set()
    joint: str | None = None  # the named joint being scanned
    joint_tag_end = 0
    joint_has_origin = False
    for m in _MARKUP.finditer(text):
        tag = m.group("tag")
        if tag is None:  # comment, CDATA, processing instruction, DOCTYPE
            continue
        if m.group("close"):
            if not stack or stack[-1] != tag:
                expected = f"</{stack[-1]}>" if stack else "no closing tag"
                line = text.count("\n", 0, m.start()) + 1
                raise UrdfEditError(
                    f"{source}: line {line}: </{tag}> where {expected} was expected"
                )
            stack.pop()
            if joint is not None and len(stack) == 1:
                if not joint_has_origin:
                    xyz, rpy = values[joint]
                    ws = re.match(r"\s*", text[joint_tag_end:]).group(0)
                    indent = ws if "\n" in ws else ws or " "
                    edits.append(
                        (joint_tag_end, joint_tag_end, f'{indent}<origin xyz="{xyz}" rpy="{rpy}"/>')
                    )
                joint = None
            continue
        depth = len(stack)
        if depth == 1 and tag == "joint":
            attrs = _attributes(m.group("attrs"))
            name = attrs["name"].group("value") if "name" in attrs else None
            if name in values:
                if name in seen:
                    raise UrdfEditError(f"{source}: joint {name!r} is defined twice")
                seen.add(name)
                if m.group("empty"):
                    raise UrdfEditError(
                        f"{source}: joint {name!r} is an empty element (no parent, child)"
                    )
                joint, joint_tag_end, joint_has_origin = name, m.end(), False
        elif depth == 2 and joint is not None and tag == "origin" and not joint_has_origin:
            xyz, rpy = values[joint]
            edits.append((m.start(), m.end(), _edit_origin_tag(m.group(0), xyz, rpy)))
            joint_has_origin = True
        if not m.group("empty"):
            stack.append(tag)
    if stack:
        raise UrdfEditError(f"{source}: <{stack[-1]}> is never closed")
    missing = sorted(set(values) - seen)
    if missing:
        raise UrdfEditError(
            f"{source}: no <joint> named {', '.join(repr(n) for n in missing)} under <robot>"
        )
    for start, end, new in sorted(edits, reverse=True):
        text = text[:start] + new + text[end:]
    return text


def write_joint_origins(
    source: str | Path, origins: Mapping[str, np.ndarray], out: str | Path
) -> Path:
    """Copy the URDF file ``source`` to ``out`` with the named joints' origins replaced.

    Parameters
    ----------
    source : str or pathlib.Path
        The URDF file read (UTF-8; its line endings are kept).
    origins : Mapping of str to numpy.ndarray
        Joint name -> new origin, 4x4 (:func:`set_joint_origins`).
    out : str or pathlib.Path
        The URDF file written (its folder is created).

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    UrdfEditError
        As :func:`set_joint_origins`, naming ``source``.
    OSError
        When ``source`` cannot be read or ``out`` written.
    """
    source, out = Path(source), Path(out)
    with source.open(encoding="utf-8", newline="") as fh:
        text = fh.read()
    new = set_joint_origins(text, origins, source=str(source))
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", encoding="utf-8", newline="") as fh:
        fh.write(new)
    return out
