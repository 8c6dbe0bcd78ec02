"""Read a URDF file into a :class:`plant.chain_robot.ChainRobot`: the serial chain root -> tip.

What is read
    ``<link>`` names and ``<inertial>`` (``<origin xyz rpy>``, ``<mass value>``, ``<inertia ixx
    ixy ixz iyy iyz izz>`` about the COM in the inertial frame); ``<joint>`` ``type`` (revolute,
    continuous, prismatic, fixed), ``<parent link>``, ``<child link>``, ``<origin xyz rpy>``
    (``R = Rz(yaw) Ry(pitch) Rx(roll)``), ``<axis xyz>`` (default ``1 0 0``, normalised),
    ``<limit lower upper>`` and ``<dynamics damping friction>`` (viscous and Coulomb friction
    of the model in :mod:`plant.dynamics`). Geometry (``<visual>``, ``<collision>``, meshes),
    ``<transmission>``, ``<gazebo>`` and other elements are ignored.

The chain
    From the root link (the only link that is no joint's child) to the tip link: ``tip=None``
    takes the only leaf of the actuated tree (the child link of the last moving joint when the
    moving joints form one chain); when there are several, :class:`UrdfError` lists them. The
    moving joints on the path are the robot's joints (continuous joints are revolute joints
    with infinite limits). Fixed joints on the path are composed into the next joint's origin
    (or into the tool frame after the last moving joint).

Links off the path and after the tip
    Every link that is not on the path is rigidly carried by the chain body it hangs from: its
    inertia is added to that body (parallel-axis theorem). A moving joint off the path (a
    gripper finger, a link beyond the tip) is locked at zero, so its subtree counts as rigid;
    the robot's ``description`` names the locked joints. Links before the first moving joint
    belong to the fixed base and carry no dynamics.

Links without ``<inertial>``
    Massless (as the URDF specification and Pinocchio have it). A massless body between joints
    is fine; a last body that gives its joint no inertia (no mass for a prismatic joint, no
    inertia about the axis for a revolute one) makes the mass matrix singular and is refused.

Refused with :class:`UrdfError` (a ``ValueError``: exit 2 from the command line), naming the
file and the element: XML that is not well-formed, a DOCTYPE or ENTITY declaration, a root
element other than ``<robot>``, duplicate or unknown link names, a link with two parents (a
closed chain), several root links, a floating or planar joint, a mimic joint on the chain, a
revolute or prismatic joint without ``<limit lower upper>`` or with ``lower >= upper``, a zero
axis, a negative mass or an inertia that is not positive semidefinite, an unknown tip, a tip
with no moving joint before it, more than :data:`MAX_JOINTS` joints.

Why the standard library's parser
    ``xml.etree.ElementTree`` (expat) is all a URDF needs and adds no dependency. It does not
    fetch external entities, but expat does expand internal entities (an entity that expands to
    itself many times over is the "billion laughs" attack); a URDF never needs a document type
    declaration, so a pre-pass with expat refuses any DOCTYPE and ENTITY declaration before the
    tree is built: no entity is ever defined, so none is expanded.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.chain_robot import ChainRobot
from plant.robot import frame_to_vector, rpy_to_matrix

#: The most moving joints a chain may have.
MAX_JOINTS = 12
#: URDF joint types of the chain, and how each is modelled.
_MOVING = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}


class UrdfError(ValueError):
    """A URDF file the reader refuses; the message names the file and the element."""


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # [x, y, z, roll, pitch, yaw]
    axis: np.ndarray
    lower: float
    upper: float
    damping: float
    friction: float
    mimic: bool


@dataclass
class _Inertial:
    mass: float
    com: np.ndarray  # in the link frame [m]
    inertia: np.ndarray  # about the COM, link-frame axes [kg m^2]


@dataclass
class _Model:
    path: Path
    name: str
    links: dict[str, _Inertial | None]
    joints: list[_Joint]
    parent_joint: dict[str, _Joint] = field(default_factory=dict)
    children: dict[str, list[_Joint]] = field(default_factory=dict)


def read_urdf(path: str | Path, tip: str | None = None) -> ChainRobot:
    """Read the serial chain from the root link to ``tip`` of a URDF file.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.urdf`` file.
    tip : str or None, optional
        The tip link (the tool point is its frame origin); None (default) takes the only leaf
        of the actuated tree.

    Returns
    -------
    ChainRobot
        The chain in SI units (module docstring): origins, axes, limits, inertias, friction
        (``armature`` zero, ``gravity`` ``[0, 0, -9.81]``), ``urdf_path`` and ``source`` the
        file, ``tip`` the tip link.

    Raises
    ------
    UrdfError
        For every refusal of the module docstring; the message names the file and the element.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from plant.urdf import read_urdf
    >>> text = '''<robot name="slider">
    ...   <link name="base"/>
    ...   <link name="carriage"><inertial><mass value="2"/>
    ...     <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
    ...   <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/>
    ...     <axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="10" velocity="1"/>
    ...     <dynamics damping="3" friction="0.5"/></joint>
    ... </robot>'''
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     file = Path(tmp) / "slider.urdf"
    ...     _ = file.write_text(text)
    ...     robot = read_urdf(file)
    >>> robot.n, robot.joint_types, robot.tip, robot.mass.tolist(), robot.viscous.tolist()
    (1, ('prismatic',), 'carriage', [2.0], [3.0])
    """
    path = Path(path)
    model = _parse(path)
    root = _root_link(model)
    if tip is None:
        tip = _default_tip(model, root)
    elif tip not in model.links:
        raise UrdfError(
            f"{path}: unknown tip link {tip!r}; links: {', '.join(sorted(model.links))}"
        )
    return _chain(model, root, tip)


def tip_candidates(path: str | Path) -> list[str]:
    """The leaves of the actuated tree of a URDF: the links ``tip=None`` chooses among.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.urdf`` file.

    Returns
    -------
    list of str
        The child link of the last moving joint of every branch, sorted.

    Raises
    ------
    UrdfError
        As :func:`read_urdf` for a file it refuses.
    """
    model = _parse(Path(path))
    return _leaves(model, _root_link(model))


# --------------------------------------------------------------------------- parsing

def _refuse_declarations(path: Path, text: str) -> None:
    """Expat pre-pass: not well-formed XML, DOCTYPE and ENTITY declarations are refused."""

    def doctype(name, *_args):
        raise UrdfError(
            f"{path}: <!DOCTYPE {name}>: document type declarations are refused "
            "(a URDF needs none, and entities they define could expand without bound)"
        )

    def entity(name, *_args):
        raise UrdfError(f"{path}: <!ENTITY {name}>: entity declarations are refused")

    parser = xml.parsers.expat.ParserCreate()
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as exc:
        raise UrdfError(f"{path}: not well-formed XML: {exc}") from None


def _parse(path: Path) -> _Model:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UrdfError(f"{path}: no such URDF file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UrdfError(f"{path}: cannot read the URDF file: {exc}") from None
    _refuse_declarations(path, text)
    root = ET.fromstring(text)
    if root.tag != "robot":
        raise UrdfError(f"{path}: root element <{root.tag}>, expected <robot>")
    links: dict[str, _Inertial | None] = {}
    for el in root.findall("link"):
        name = _name(path, el, "link")
        if name in links:
            raise UrdfError(f"{path}: <link name={name!r}>: a second link of that name")
        links[name] = _inertial(path, el, name)
    joints = [_joint(path, el) for el in root.findall("joint")]
    model = _Model(path, root.get("name", path.stem), links, joints)
    names = set()
    for j in joints:
        where = f"{path}: <joint name={j.name!r}>"
        if j.name in names:
            raise UrdfError(f"{where}: a second joint of that name")
        names.add(j.name)
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in links:
                raise UrdfError(f"{where}: <{role} link={link!r}>: no such link")
        if j.child in model.parent_joint:
            other = model.parent_joint[j.child].name
            raise UrdfError(
                f"{where}: link {j.child!r} already has the parent joint {other!r}: a link "
                "with two parents (a closed chain) is not a serial robot"
            )
        model.parent_joint[j.child] = j
        model.children.setdefault(j.parent, []).append(j)
    return model


def _name(path: Path, el: ET.Element, tag: str) -> str:
    name = el.get("name")
    if not name:
        raise UrdfError(f"{path}: a <{tag}> without a name attribute")
    return name


def _floats(path: Path, where: str, el: ET.Element | None, attr: str, count: int,
            default: list[float] | None) -> np.ndarray:
    text = None if el is None else el.get(attr)
    if text is None:
        if default is None:
            tag = "element" if el is None else f"<{el.tag}>"
            raise UrdfError(f"{path}: {where}: {tag} needs the attribute {attr!r}")
        return np.array(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise UrdfError(
            f"{path}: {where}: <{el.tag} {attr}={text!r}>: expected {count} numbers"
        ) from None
    if values.size != count or not np.all(np.isfinite(values)):
        raise UrdfError(
            f"{path}: {where}: <{el.tag} {attr}={text!r}>: expected {count} finite numbers"
        )
    return values


def _origin(path: Path, where: str, el: ET.Element) -> np.ndarray:
    origin = el.find("origin")
    xyz = _floats(path, where, origin, "xyz", 3, [0.0, 0.0, 0.0])
    rpy = _floats(path, where, origin, "rpy", 3, [0.0, 0.0, 0.0])
    return np.concatenate([xyz, rpy])


def _inertial(path: Path, el: ET.Element, name: str) -> _Inertial | None:
    inertial = el.find("inertial")
    if inertial is None:
        return None
    where = f"<link name={name!r}> <inertial>"
    origin = _origin(path, where, inertial)
    mass = float(_floats(path, where, inertial.find("mass"), "value", 1, None)[0])
    if mass < 0:
        raise UrdfError(f"{path}: {where}: <mass value={mass}>: expected a mass >= 0 kg")
    inertia_el = inertial.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    ixx, ixy, ixz, iyy, iyz, izz = (
        float(_floats(path, where, inertia_el, k, 1, None if inertia_el is None else [0.0])[0])
        for k in keys
    )
    local = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if np.min(np.linalg.eigvalsh(local)) < -1e-12 * max(1.0, float(np.abs(local).max())):
        raise UrdfError(f"{path}: {where}: <inertia>: not positive semidefinite")
    R = rpy_to_matrix(*origin[3:])
    return _Inertial(mass, origin[:3], R @ local @ R.T)


def _joint(path: Path, el: ET.Element) -> _Joint:
    name = _name(path, el, "joint")
    where = f"<joint name={name!r}>"
    jtype = el.get("type")
    if jtype in ("floating", "planar"):
        raise UrdfError(
            f"{path}: {where}: type {jtype!r} is refused: a serial robot has revolute, "
            "continuous, prismatic and fixed joints"
        )
    if jtype not in ("revolute", "continuous", "prismatic", "fixed"):
        raise UrdfError(
            f"{path}: {where}: type {jtype!r}, expected revolute, continuous, prismatic or fixed"
        )
    links = {}
    for role in ("parent", "child"):
        sub = el.find(role)
        if sub is None or not sub.get("link"):
            raise UrdfError(f"{path}: {where}: needs <{role} link=...>")
        links[role] = sub.get("link")
    origin = _origin(path, where, el)
    axis = _floats(path, where, el.find("axis"), "xyz", 3, [1.0, 0.0, 0.0])
    norm = float(np.linalg.norm(axis))
    if jtype != "fixed" and norm < 1e-12:
        raise UrdfError(f"{path}: {where}: <axis xyz>: a zero axis")
    axis = axis / norm if norm > 0 else axis
    lower, upper = -np.inf, np.inf
    if jtype in ("revolute", "prismatic"):
        limit = el.find("limit")
        if limit is None:
            raise UrdfError(f"{path}: {where}: a {jtype} joint needs <limit lower upper>")
        lower = float(_floats(path, where, limit, "lower", 1, [0.0])[0])
        upper = float(_floats(path, where, limit, "upper", 1, [0.0])[0])
        if lower >= upper:
            raise UrdfError(
                f"{path}: {where}: <limit lower={lower} upper={upper}>: expected lower < upper"
            )
    dyn = el.find("dynamics")
    damping = float(_floats(path, where, dyn, "damping", 1, [0.0])[0])
    friction = float(_floats(path, where, dyn, "friction", 1, [0.0])[0])
    if damping < 0 or friction < 0:
        raise UrdfError(f"{path}: {where}: <dynamics>: damping and friction must be >= 0")
    return _Joint(name, jtype, links["parent"], links["child"], origin, axis, lower, upper,
                  damping, friction, el.find("mimic") is not None)


# --------------------------------------------------------------------------- the tree

def _root_link(model: _Model) -> str:
    roots = [name for name in model.links if name not in model.parent_joint]
    if not roots:
        raise UrdfError(f"{model.path}: every link has a parent: the joints form a loop")
    if len(roots) > 1:
        raise UrdfError(
            f"{model.path}: several root links ({', '.join(roots)}): the links do not form "
            "one tree"
        )
    return roots[0]


def _leaves(model: _Model, root: str) -> list[str]:
    """Child link of the last moving joint of each branch (moving joints counted only)."""
    leaves = []

    def visit(link: str, last_moving: str | None) -> None:
        kids = model.children.get(link, [])
        moving_below = False
        for j in kids:
            if _subtree_has_moving(model, j):
                moving_below = True
                visit(j.child, j.child if j.type in _MOVING else last_moving)
        if not moving_below and last_moving is not None and last_moving not in leaves:
            leaves.append(last_moving)

    visit(root, None)
    return sorted(leaves)


def _subtree_has_moving(model: _Model, joint: _Joint) -> bool:
    if joint.type in _MOVING:
        return True
    return any(_subtree_has_moving(model, j) for j in model.children.get(joint.child, []))


def _default_tip(model: _Model, root: str) -> str:
    leaves = _leaves(model, root)
    if not leaves:
        raise UrdfError(f"{model.path}: no revolute, continuous or prismatic joint")
    if len(leaves) > 1:
        raise UrdfError(
            f"{model.path}: the moving joints branch; choose the tip link (--tip) among "
            f"{', '.join(leaves)} (or any link of the chain to one of them)"
        )
    return leaves[0]


def _path_to(model: _Model, tip: str) -> list[_Joint]:
    joints = []
    link = tip
    while link in model.parent_joint:
        j = model.parent_joint[link]
        joints.append(j)
        link = j.parent
    return joints[::-1]


def _transform(origin: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(*origin[3:])
    T[:3, 3] = origin[:3]
    return T


def _rigid_links(model: _Model, start: str, on_path: set[str]) -> tuple[list, list[str]]:
    """Links rigidly carried by ``start`` (not on the path), with their transforms from it."""
    found = [(start, np.eye(4))]
    locked = []
    stack = [(start, np.eye(4))]
    while stack:
        link, T = stack.pop()
        for j in model.children.get(link, []):
            if j.child in on_path:
                continue
            if j.type in _MOVING:
                locked.append(j.name)
            T_child = T @ _transform(j.origin)
            found.append((j.child, T_child))
            stack.append((j.child, T_child))
    return found, locked


def _combine(parts: list[tuple[_Inertial, np.ndarray]]) -> _Inertial:
    """One body from inertials given in frames ``T`` of the body frame."""
    mass = sum(p.mass for p, _ in parts)
    if mass <= 0:
        inertia = sum((T[:3, :3] @ p.inertia @ T[:3, :3].T for p, T in parts), np.zeros((3, 3)))
        return _Inertial(0.0, np.zeros(3), inertia)
    coms = [T[:3, :3] @ p.com + T[:3, 3] for p, T in parts]
    com = sum(p.mass * c for (p, _), c in zip(parts, coms, strict=True)) / mass
    inertia = np.zeros((3, 3))
    for (p, T), c in zip(parts, coms, strict=True):
        d = c - com
        R = T[:3, :3]
        inertia += R @ p.inertia @ R.T + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return _Inertial(mass, com, inertia)


def _chain(model: _Model, root: str, tip: str) -> ChainRobot:
    path = model.path
    joints_on_path = _path_to(model, tip)
    moving = [j for j in joints_on_path if j.type in _MOVING]
    if not moving:
        raise UrdfError(f"{path}: tip link {tip!r}: no moving joint between {root!r} and it")
    if len(moving) > MAX_JOINTS:
        raise UrdfError(
            f"{path}: {len(moving)} moving joints from {root!r} to {tip!r}; at most {MAX_JOINTS}"
        )
    for j in moving:
        if j.mimic:
            raise UrdfError(
                f"{path}: <joint name={j.name!r}>: a mimic joint on the chain is refused "
                "(its angle would not be a free coordinate)"
            )
    on_path = {root} | {j.child for j in joints_on_path}
    # Bodies: the child link of each moving joint, with the path links after it up to the next
    # moving joint (fixed joints) and every link rigidly carried by them.
    origins, bodies, locked = [], [], []
    body_links: list[list[tuple[str, np.ndarray]]] = []
    pending = np.eye(4)  # fixed joints since the last moving joint (from its body frame)
    first = True
    for j in joints_on_path:
        T_origin = _transform(j.origin)
        if j.type in _MOVING:
            if np.array_equal(pending, np.eye(4)):
                origins.append(j.origin.copy())  # the file's numbers as they are
            else:
                origins.append(frame_to_vector(pending @ T_origin))
            first = False
            pending = np.eye(4)
            body_links.append([(j.child, np.eye(4))])
        else:
            pending = pending @ T_origin
            if not first:
                body_links[-1].append((j.child, pending.copy()))
    tool = pending
    for members in body_links:
        parts = []
        for link, T in members:
            rigid, locked_here = _rigid_links(model, link, on_path)
            locked += locked_here
            for name, T_rel in rigid:
                inertial = model.links[name]
                if inertial is not None:
                    parts.append((inertial, T @ T_rel))
        bodies.append(_combine(parts) if parts else _Inertial(0.0, np.zeros(3), np.zeros((3, 3))))
    _check_last_body(path, moving[-1], bodies[-1])
    n = len(moving)
    description = f"URDF {path.name}: chain {root} -> {tip}, {n} joints"
    if locked:
        description += f"; joints off the chain locked at 0: {', '.join(sorted(locked))}"
    return ChainRobot(
        name=model.name,
        joint_names=tuple(j.name for j in moving),
        joint_types=tuple(_MOVING[j.type] for j in moving),
        origins=np.array(origins),
        axes=np.array([j.axis for j in moving]),
        joint_min=np.array([j.lower for j in moving]),
        joint_max=np.array([j.upper for j in moving]),
        link_names=(root, *(j.child for j in moving)),
        tip=tip,
        tool=tool,
        mass=np.array([b.mass for b in bodies]),
        com=np.array([b.com for b in bodies]),
        inertia=np.array([b.inertia for b in bodies]),
        viscous=np.array([j.damping for j in moving]),
        coulomb=np.array([j.friction for j in moving]),
        armature=np.zeros(n),
        description=description,
        source=str(path),
        urdf_path=str(path),
    )


def _check_last_body(path: Path, joint: _Joint, body: _Inertial) -> None:
    if joint.type == "prismatic":
        seen = body.mass
    else:
        c, a = body.com, joint.axis
        seen = a @ body.inertia @ a + body.mass * (c @ c - (a @ c) ** 2)
    if seen <= 1e-12:
        raise UrdfError(
            f"{path}: <link name={joint.child!r}>: the last moving link (with the links fixed "
            f"to it) has no inertial that joint {joint.name!r} moves: the mass matrix would be "
            "singular; give it an <inertial>"
        )


@dataclass(frozen=True)
class PathJoint:
    """A joint on the path from the root link to the tip, as the URDF file writes it.

    Parameters
    ----------
    name : str
        The joint's ``name``.
    type : str
        Its URDF ``type``: ``revolute``, ``continuous``, ``prismatic`` or ``fixed``.
    origin : numpy.ndarray
        ``[x, y, z, roll, pitch, yaw]`` [m, rad] of its ``<origin>`` in the parent link frame.
    axis : numpy.ndarray
        Its unit ``<axis xyz>`` in the joint frame, (3,).
    """

    name: str
    type: str
    origin: np.ndarray
    axis: np.ndarray


def path_joints(path: str | Path, tip: str | None = None) -> list[PathJoint]:
    """Every joint from the root link to ``tip``, fixed ones included, as the file has them.

    :func:`read_urdf` composes the fixed joints into the moving joints' origins and the tool;
    a tool that writes origins back into the file (a calibrated URDF) needs them one by one.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.urdf`` file.
    tip : str or None, optional
        The tip link, as for :func:`read_urdf` (default ``None``: the only leaf).

    Returns
    -------
    list of PathJoint
        The joints in order from the root.

    Raises
    ------
    UrdfError
        As :func:`read_urdf`.
    """
    robot = read_urdf(path, tip)
    model = _parse(Path(path))
    return [PathJoint(j.name, j.type, j.origin.copy(), j.axis.copy())
            for j in _path_to(model, robot.tip)]
