"""Robot catalog: robot files (TOML) to :class:`plant.robot.Robot`, and back.

File format (one robot per file; see ``plant/robots/*.toml`` for complete examples)::

    name = "kr5_arc"
    description = "..."
    source = "where the numbers come from"
    extends = "other_robot"      # optional: start from another catalog robot

    [kinematics]                 # standard DH (+ Hayati beta); units per table
    length_unit = "mm"           # "m" (default) or "mm"
    angle_unit = "deg"           # "rad" (default) or "deg"
    a = [...]; alpha = [...]; d = [...]
    theta_offset = [...]         # optional, default 0
    beta = [...]                 # optional, default 0 (Hayati parameter)
    joint_min = [...]; joint_max = [...]
    base = [x, y, z, roll, pitch, yaw]   # optional, default identity
    tool = [x, y, z, roll, pitch, yaw]   # optional, default identity

    [kinematic_errors]           # optional: added to [kinematics] (e.g. the "true" robot)
    length_unit = "mm"; angle_unit = "rad"
    a = [...]; alpha = [...]; theta_offset = [...]; d = [...]; beta = [...]

    [joint_map]                  # optional: controller angles q_c -> model angles q
    direction = [1, 1, 1, 1, 1, 1]       # +1 or -1 per joint (default all +1)
    coupling = [[1, 0, 0, 0, 0, 0],      # q = coupling @ (direction * q_c), default identity;
                [0, 1, 0, 0, 0, 0],      # FANUC J2/J3: the DH angle of joint 3 is J3 + J2
                [0, 1, 1, 0, 0, 0], ...]

    [targets]                    # optional: named points in the tool frame (tracker reflectors)
    length_unit = "mm"
    A = [x, y, z]; B = [...]

    [calibration]                # optional: provenance, written by ``robocosim calibrate``

    [dynamics]                   # SI: kg, m (link frame), kg m^2 about the COM (link frame)
    mass = [...]
    com = [[x, y, z], ...]
    inertia = [[Ixx, Iyy, Izz, Ixy, Ixz, Iyz], ...]
    viscous = [...]; coulomb = [...]; armature = [...]   # optional, default 0
    gravity = [0, 0, -9.81]      # optional, world frame

Every problem is a ``ValueError`` naming the file and the key.
"""

from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from plant.chain_robot import ChainRobot
from plant.robot import Robot, frame_to_vector, vector_to_frame
from plant.urdf import read_urdf

ROBOTS_DIR = Path(__file__).parent / "robots"
_LENGTH = {"m": 1.0, "mm": 1e-3}
_ANGLE = {"rad": 1.0, "deg": np.pi / 180.0}
_KIN_LENGTH_KEYS = ("a", "d")
_KIN_ANGLE_KEYS = ("alpha", "theta_offset", "beta", "joint_min", "joint_max")


def robot_names() -> list[str]:
    """Names of the robots in the catalog (the stems of ``plant/robots/*.toml``), sorted.

    Returns
    -------
    list of str
        The names :func:`load_robot` accepts, sorted.

    Examples
    --------
    >>> from plant.catalog import robot_names
    >>> {"kr5_arc", "kr5_arc_true", "planar2"} <= set(robot_names())
    True
    """
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """Catalog name or file path to an existing robot file.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A name of :func:`robot_names` (it wins over a file of the same name) or the path of an
        existing ``.toml`` robot file or ``.urdf`` file.

    Returns
    -------
    pathlib.Path
        The robot file.

    Raises
    ------
    ValueError
        Neither a catalog name nor an existing ``.toml`` or ``.urdf`` file (the message lists
        the names).
    """
    text = str(name_or_path)
    if text in robot_names():
        return ROBOTS_DIR / f"{text}.toml"
    path = Path(text)
    if path.suffix in (".toml", ".urdf") and path.is_file():
        return path
    raise ValueError(
        f"unknown robot {text!r}: not a catalog name ({', '.join(robot_names())}) "
        "and not an existing .toml robot file or .urdf file"
    )


def load_robot(name_or_path: str | Path, tip: str | None = None) -> Robot | ChainRobot:
    """Load a robot by catalog name (e.g. ``"kr5_arc"``), from a robot file or from a URDF.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A name of :func:`robot_names`, the path of a robot ``.toml`` file or of a ``.urdf``
        file (read by :func:`plant.urdf.read_urdf`).
    tip : str or None, optional
        URDF only: the tip link of the chain; None (default) takes the only leaf of the
        actuated tree.

    Returns
    -------
    Robot or ChainRobot
        In SI units (the file may be written in mm and degrees and say so): a
        :class:`plant.robot.Robot` from a catalog name or ``.toml`` file, a
        :class:`plant.chain_robot.ChainRobot` from a URDF.

    Raises
    ------
    ValueError
        Neither a catalog name nor an existing ``.toml`` or ``.urdf`` file, invalid TOML, a bad
        value (the message names the file and the key), ``tip`` given for a robot that is not a
        URDF; :class:`plant.urdf.UrdfError` (a ``ValueError``) for a URDF that is refused.

    Examples
    --------
    The planar arm of the NTSM example, written in metres and degrees:

    >>> from plant.catalog import load_robot
    >>> robot = load_robot("planar2")
    >>> robot.n, robot.a.tolist(), float(robot.joint_max[0])  # joint limits in rad
    (2, [1.0, 0.8], 3.141592653589793)
    >>> load_robot("kr5")
    Traceback (most recent call last):
    ...
    ValueError: unknown robot 'kr5': not a catalog name (...) and not an existing ... file
    """
    path = resolve_robot_path(name_or_path)
    if path.suffix == ".urdf":
        return read_urdf(path, tip)
    if tip is not None:
        raise ValueError(f"{path}: a tip link ({tip!r}) can be chosen only for a URDF robot")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    return _robot_from_data(data, path)


def _robot_from_data(data: dict[str, Any], path: Path) -> Robot:
    reader = _Reader(path)
    base_robot = None
    if "extends" in data:
        parent = reader.string(data, "extends")
        if parent == reader.string(data, "name"):
            raise ValueError(f"{path}: key 'extends': a robot cannot extend itself")
        base_robot = load_robot(parent)
    name = reader.string(data, "name")
    kin = data.get("kinematics")
    if kin is None and base_robot is None:
        raise ValueError(f"{path}: missing table [kinematics]")
    robot = base_robot if kin is None else _read_kinematics(reader, kin, name)
    if "kinematic_errors" in data:
        robot = _apply_errors(reader, robot, data["kinematic_errors"])
    if "dynamics" in data:
        robot = _read_dynamics(reader, robot, data["dynamics"])
    elif base_robot is not None and kin is not None:
        robot = replace(robot, **_dynamic_fields(base_robot))
    if base_robot is not None and kin is not None:
        robot = replace(robot, joint_coupling=base_robot.joint_coupling,
                        joint_direction=base_robot.joint_direction, targets=base_robot.targets)
    if "joint_map" in data:
        robot = _read_joint_map(reader, robot, data["joint_map"])
    if "targets" in data:
        table = data["targets"]
        unit = table.get("length_unit", "m") if isinstance(table, dict) else "m"
        robot = replace(robot, targets=parse_targets(table, unit, path))
    calibration = data.get("calibration", {})
    if not isinstance(calibration, dict):
        raise reader.fail("calibration", f"expected a table, got {calibration!r}")
    robot = replace(robot, calibration=dict(calibration))
    known = {"name", "description", "source", "extends", "kinematics", "kinematic_errors",
             "dynamics", "joint_map", "targets", "calibration"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown}; expected some of {sorted(known)}")
    return replace(
        robot,
        name=name,
        description=str(data.get("description", robot.description)),
        source=str(data.get("source", robot.source)),
    )


def parse_targets(table: Any, length_unit: str, path: Path) -> dict[str, np.ndarray]:
    """``[targets]`` table (``name = [x, y, z]``, ``length_unit`` "m" or "mm") to points [m].

    Parameters
    ----------
    table : dict
        The parsed ``[targets]`` table: ``name = [x, y, z]`` in the tool frame, and an optional
        ``length_unit`` entry (skipped here).
    length_unit : str
        ``"m"`` or ``"mm"``, the unit of the coordinates in ``table``.
    path : pathlib.Path
        The file the table comes from (named in errors).

    Returns
    -------
    dict of str to numpy.ndarray
        Target name -> (3,) point in the tool frame [m].

    Raises
    ------
    ValueError
        An empty or non-table ``table``, an unknown ``length_unit``, or a point that is not three
        finite numbers (the message names the file and the key).
    """
    if not isinstance(table, dict) or not table:
        raise ValueError(f"{path}: key 'targets': expected a table of name = [x, y, z]")
    if length_unit not in _LENGTH:
        raise ValueError(
            f"{path}: key 'targets.length_unit': expected one of {sorted(_LENGTH)}, "
            f"got {length_unit!r}"
        )
    reader = _Reader(path)
    return {
        name: reader.array(table, name, (3,), "targets.") * _LENGTH[length_unit]
        for name in table
        if name != "length_unit"
    }


def _read_joint_map(reader: _Reader, robot: Robot, table: Any) -> Robot:
    prefix = "joint_map."
    if not isinstance(table, dict):
        raise reader.fail("joint_map", f"expected a table, got {table!r}")
    n = robot.n
    unknown = sorted(set(table) - {"coupling", "direction", "note"})
    if unknown:
        raise ValueError(f"{reader.path}: unknown key(s) {[prefix + k for k in unknown]}")
    coupling = direction = None
    if "direction" in table:
        direction = reader.array(table, "direction", (n,), prefix)
        bad = [i + 1 for i, v in enumerate(direction) if v not in (1.0, -1.0)]
        if bad:
            raise reader.fail(prefix + "direction",
                              f"entries must be +1 or -1, joint(s) {bad} are not")
    if "coupling" in table:
        coupling = reader.array(table, "coupling", (n, n), prefix)
        if abs(np.linalg.det(coupling)) < 1e-9:
            raise reader.fail(prefix + "coupling",
                              "matrix is singular: controller angles would not determine "
                              "the model angles")
    return replace(robot, joint_coupling=coupling, joint_direction=direction)


def _dynamic_fields(robot: Robot) -> dict[str, Any]:
    keys = ("mass", "com", "inertia", "viscous", "coulomb", "armature", "gravity")
    return {k: getattr(robot, k) for k in keys}


class _Reader:
    """Typed access to TOML values with errors that name the file and key."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, message: str) -> ValueError:
        return ValueError(f"{self.path}: key '{key}': {message}")

    def string(self, table: dict, key: str, prefix: str = "") -> str:
        if key not in table:
            raise ValueError(f"{self.path}: missing key '{prefix}{key}'")
        value = table[key]
        if not isinstance(value, str):
            raise self.fail(prefix + key, f"expected a string, got {value!r}")
        return value

    def unit(self, table: dict, key: str, units: dict[str, float], default: str,
             prefix: str) -> float:
        value = table.get(key, default)
        if value not in units:
            raise self.fail(prefix + key, f"expected one of {sorted(units)}, got {value!r}")
        return units[value]

    def array(self, table: dict, key: str, shape: tuple[int, ...], prefix: str,
              default: float | None = None) -> np.ndarray:
        full = prefix + key
        if key not in table:
            if default is None:
                raise ValueError(f"{self.path}: missing key '{full}'")
            return np.full(shape, float(default))
        try:
            value = np.array(table[key], dtype=float)
        except (TypeError, ValueError):
            raise self.fail(full, f"expected numbers, got {table[key]!r}") from None
        if value.shape != shape:
            raise self.fail(full, f"expected shape {shape}, got {value.shape}")
        if not np.all(np.isfinite(value)):
            raise self.fail(full, "contains non-finite numbers (nan or inf)")
        return value


def _read_kinematics(reader: _Reader, kin: dict, name: str) -> Robot:
    prefix = "kinematics."
    if "a" not in kin:
        raise ValueError(f"{reader.path}: missing key 'kinematics.a'")
    if not isinstance(kin["a"], list) or not kin["a"]:
        raise reader.fail(prefix + "a", f"expected a non-empty list, got {kin['a']!r}")
    n = len(kin["a"])
    to_m = reader.unit(kin, "length_unit", _LENGTH, "m", prefix)
    to_rad = reader.unit(kin, "angle_unit", _ANGLE, "rad", prefix)
    values = {}
    for key in _KIN_LENGTH_KEYS:
        values[key] = reader.array(kin, key, (n,), prefix) * to_m
    for key in _KIN_ANGLE_KEYS:
        default = 0.0 if key in ("theta_offset", "beta") else None
        values[key] = reader.array(kin, key, (n,), prefix, default) * to_rad
    bad = np.flatnonzero(values["joint_min"] >= values["joint_max"])
    if bad.size:
        raise reader.fail(
            prefix + "joint_min",
            f"joint limits inverted or empty for joint(s) {[int(i) + 1 for i in bad]}: "
            "expected joint_min < joint_max",
        )
    frames = {}
    for key in ("base", "tool"):
        v = reader.array(kin, key, (6,), prefix, 0.0)
        v[:3] *= to_m
        v[3:] *= to_rad
        frames[key] = vector_to_frame(v)
    known = {"length_unit", "angle_unit", "base", "tool", *_KIN_LENGTH_KEYS, *_KIN_ANGLE_KEYS}
    unknown = sorted(set(kin) - known)
    if unknown:
        raise ValueError(f"{reader.path}: unknown key(s) {[prefix + k for k in unknown]}")
    return Robot(name=name, base=frames["base"], tool=frames["tool"], **values)


def _apply_errors(reader: _Reader, robot: Robot, errors: dict) -> Robot:
    prefix = "kinematic_errors."
    n = robot.n
    to_m = reader.unit(errors, "length_unit", _LENGTH, "m", prefix)
    to_rad = reader.unit(errors, "angle_unit", _ANGLE, "rad", prefix)
    keys = {"a": to_m, "d": to_m, "alpha": to_rad, "theta_offset": to_rad, "beta": to_rad}
    unknown = sorted(set(errors) - set(keys) - {"length_unit", "angle_unit"})
    if unknown:
        raise ValueError(f"{reader.path}: unknown key(s) {[prefix + k for k in unknown]}")
    changes = {
        key: getattr(robot, key) + reader.array(errors, key, (n,), prefix, 0.0) * scale
        for key, scale in keys.items()
    }
    return replace(robot, **changes)


def _read_dynamics(reader: _Reader, robot: Robot, dyn: dict) -> Robot:
    prefix = "dynamics."
    n = robot.n
    mass = reader.array(dyn, "mass", (n,), prefix)
    if np.any(mass < 0):
        raise reader.fail(prefix + "mass", f"masses must be >= 0 kg, got {mass.tolist()}")
    com = reader.array(dyn, "com", (n, 3), prefix)
    inertia_vec = reader.array(dyn, "inertia", (n, 6), prefix)
    inertia = np.zeros((n, 3, 3))
    for i, (ixx, iyy, izz, ixy, ixz, iyz) in enumerate(inertia_vec):
        inertia[i] = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
        if np.min(np.linalg.eigvalsh(inertia[i])) < -1e-12:
            raise reader.fail(prefix + "inertia",
                              f"inertia of link {i + 1} is not positive semidefinite")
    extra = {}
    for key in ("viscous", "coulomb", "armature"):
        extra[key] = reader.array(dyn, key, (n,), prefix, 0.0)
        if np.any(extra[key] < 0):
            raise reader.fail(prefix + key, f"must be >= 0, got {extra[key].tolist()}")
    gravity = (reader.array(dyn, "gravity", (3,), prefix) if "gravity" in dyn
               else np.array([0.0, 0.0, -9.81]))
    known = {"mass", "com", "inertia", "viscous", "coulomb", "armature", "gravity", "note"}
    unknown = sorted(set(dyn) - known)
    if unknown:
        raise ValueError(f"{reader.path}: unknown key(s) {[prefix + k for k in unknown]}")
    return replace(robot, mass=mass, com=com, inertia=inertia, gravity=gravity, **extra)


def robot_to_data(robot: Robot) -> dict[str, Any]:
    """The TOML table of a robot (SI units, no ``extends``), as written by :func:`save_robot`.

    Parameters
    ----------
    robot : Robot
        The robot to describe.

    Returns
    -------
    dict
        The file's tables (``[kinematics]`` in m and rad, inertias as
        ``[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]``); ``[joint_map]``, ``[targets]``, ``[calibration]``
        and ``[dynamics]`` only when the robot has them.

    Raises
    ------
    ValueError
        When ``robot`` is not a DH :class:`plant.robot.Robot` (a URDF robot keeps its URDF).
    """
    if not isinstance(robot, Robot):
        raise ValueError(
            f"robot {robot.name!r}: only DH robots are written as robot files; a "
            f"{type(robot).__name__} (from {getattr(robot, 'urdf_path', '') or 'a URDF'}) "
            "keeps its URDF"
        )
    kin: dict[str, Any] = {"length_unit": "m", "angle_unit": "rad"}
    for key in ("a", "alpha", "d", "theta_offset", "beta", "joint_min", "joint_max"):
        kin[key] = [float(v) for v in getattr(robot, key)]
    kin["base"] = [float(v) for v in frame_to_vector(robot.base)]
    kin["tool"] = [float(v) for v in frame_to_vector(robot.tool)]
    data: dict[str, Any] = {
        "name": robot.name,
        "description": robot.description,
        "source": robot.source,
        "kinematics": kin,
    }
    if robot.joint_coupling is not None or robot.joint_direction is not None:
        jm: dict[str, Any] = {}
        if robot.joint_direction is not None:
            jm["direction"] = [float(v) for v in robot.joint_direction]
        if robot.joint_coupling is not None:
            jm["coupling"] = [[float(v) for v in row] for row in robot.joint_coupling]
        data["joint_map"] = jm
    if robot.targets:
        data["targets"] = {"length_unit": "m",
                           **{k: [float(v) for v in p] for k, p in robot.targets.items()}}
    if robot.calibration:
        data["calibration"] = robot.calibration
    if robot.has_dynamics:
        iv = robot.inertia
        data["dynamics"] = {
            "mass": robot.mass.tolist(),
            "com": robot.com.tolist(),
            "inertia": [[m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]] for m in iv],
            "viscous": robot.viscous.tolist(),
            "coulomb": robot.coulomb.tolist(),
            "armature": robot.armature.tolist(),
            "gravity": robot.gravity.tolist(),
        }
    return data


def save_robot(robot: Robot, path: str | Path) -> Path:
    """Write ``robot`` as a robot file that :func:`load_robot` reads back exactly.

    Parameters
    ----------
    robot : Robot
        The robot to write.
    path : str or pathlib.Path
        The ``.toml`` file to write; missing parent folders are created, an existing file is
        replaced.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        When ``robot`` is not a DH :class:`plant.robot.Robot` (:func:`robot_to_data`).

    Examples
    --------
    A round trip through a temporary file keeps every parameter:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from plant.catalog import load_robot, save_robot
    >>> robot = load_robot("planar2")
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     back = load_robot(save_robot(robot, Path(tmp) / "copy.toml"))
    >>> bool(np.array_equal(back.dynamic_parameters(), robot.dynamic_parameters()))
    True
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(robot_to_data(robot)))
    return path
