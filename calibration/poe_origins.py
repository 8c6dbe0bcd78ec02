"""A calibrated POE model back to URDF joint origins, exactly.

A URDF chain from the root link to the tip is ``T(q) = A_0 O_1 E_1(q_1) A_1 O_2 E_2(q_2) ... O_n
E_n(q_n) A_n``: ``O_k`` the origin of moving joint ``k`` (parent link frame to joint frame),
``E_k`` its motion about (revolute, continuous) or along (prismatic) its unit ``axis`` ``a_k``
in the joint frame, ``A_k`` the fixed joints between. With ``F_k = A_0 O_1 A_1 ... O_k`` the
joint frame in the world at ``q = 0`` this is the space-frame product of exponentials
``T(q) = exp([xi_1] q_1) ... exp([xi_n] q_n) M`` with ``M = F_n A_n`` and

- revolute: ``xi_k = [omega_k; -omega_k x p_k]``, ``omega_k = R_k a_k``;
- prismatic: ``xi_k = [0; R_k a_k]``.

Going back, a calibrated twist fixes only part of ``F_k``: its rotation must carry ``a_k`` to
the calibrated direction and (revolute) its origin must lie on the calibrated axis line. The rest
(the turn about the axis, the slide along it; prismatic: the position) is free, since a joint
frame may sit anywhere on its axis. Here ``F_k`` is the nominal frame moved the least: turned by
the smallest rotation taking the nominal direction to the calibrated one (about the common
normal), and, revolute, its origin projected onto the calibrated line. The new origins then
follow from the frames: ``O_k = (F_{k-1} A_{k-1})^{-1} F_k``; the joint axes, fixed joints
between moving ones and everything else stay as in the file. The home pose goes into the first
fixed joint after the last moving joint (what is mounted beyond it moves with the calibrated
tool): ``O_f = F_n^{-1} M (O_{f+1} ... )^{-1}``. Any such choice gives the calibrated ``T(q)``
for every ``q`` up to rounding, since each ``exp([xi_k] q_k) = F_k E_k(q_k) F_k^{-1}``.

A chain whose tip is the child of a moving joint has no fixed joint to carry the home pose; it
can hold the calibrated model only if ``M`` itself satisfies joint ``n``'s constraints, and is
refused otherwise (:class:`NoToolJointError`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from calibration.urdf_writer import write_joint_origins
from plant.chain_robot import ChainRobot
from plant.robot import frame_to_vector, vector_to_frame
from plant.urdf import path_joints

#: Joint types that move (URDF ``type``), revolute-like and prismatic.
REVOLUTE_TYPES = ("revolute", "continuous")
PRISMATIC_TYPES = ("prismatic",)
#: Largest distance [m] / angle [rad] by which a home pose may miss joint n's constraints when
#: no fixed joint carries it.
HOME_TOLERANCE = 1e-9


class NoToolJointError(ValueError):
    """A chain without a fixed joint after its last moving joint, whose calibrated home pose
    does not lie on that joint's axis."""


@dataclass(frozen=True)
class ChainJoint:
    """One joint of a URDF chain as the origin mapping sees it.

    Parameters
    ----------
    name : str
        The joint's ``name`` in the URDF.
    kind : str
        Its URDF ``type``: ``revolute``, ``continuous``, ``prismatic`` or ``fixed``.
    origin : numpy.ndarray
        Parent link frame to joint frame at ``q = 0``, 4x4 (translation in m).
    axis : numpy.ndarray
        The joint axis in the joint frame, (3,) (normalised here; ignored for ``fixed``).
    """

    name: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray

    @property
    def moves(self) -> bool:
        """True for a revolute, continuous or prismatic joint."""
        return self.kind in REVOLUTE_TYPES + PRISMATIC_TYPES


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def smallest_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation by the smallest angle that turns direction ``a`` into direction ``b``.

    Parameters
    ----------
    a, b : numpy.ndarray
        Directions, (3,), any non-zero length.

    Returns
    -------
    numpy.ndarray
        3x3 rotation ``R`` with ``R a/|a| = b/|b|``, about ``a x b`` (Rodrigues' formula); for
        opposite directions, half a turn about an axis orthogonal to ``a``.

    Examples
    --------
    >>> R = smallest_rotation(np.array([1.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0]))
    >>> (R @ [1.0, 0.0, 0.0]).round(12) + 0.0, (R @ [0.0, 0.0, 1.0]).round(12) + 0.0
    (array([0., 1., 0.]), array([0., 0., 1.]))
    """
    a, b = _unit(a), _unit(b)
    c = float(a @ b)
    w = np.cross(a, b)
    if c < -1.0 + 1e-12:  # opposite: half a turn about any axis orthogonal to a
        helper = np.eye(3)[int(np.argmin(np.abs(a)))]
        u = _unit(np.cross(a, helper))
        return 2.0 * np.outer(u, u) - np.eye(3)
    W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    return np.eye(3) + W + W @ W / (1.0 + c)


def frame_on_twist(kind: str, nominal: np.ndarray, axis: np.ndarray,
                   twist: np.ndarray) -> np.ndarray:
    """The joint frame nearest to ``nominal`` whose twist is ``twist``.

    Parameters
    ----------
    kind : str
        URDF joint type.
    nominal : numpy.ndarray
        The nominal joint frame in the world at ``q = 0``, 4x4.
    axis : numpy.ndarray
        The joint axis in the joint frame, (3,).
    twist : numpy.ndarray
        The calibrated space twist ``[omega; v]``, (6,) (revolute: ``omega`` non-zero).

    Returns
    -------
    numpy.ndarray
        4x4 frame ``F``: ``nominal`` turned by :func:`smallest_rotation` from its direction to
        the calibrated one and, revolute, moved to the nearest point of the calibrated axis;
        the twist of a joint at ``F`` (module docstring) is ``twist`` (normalised) to rounding.
    """
    twist = np.asarray(twist, dtype=float)
    direction = twist[3:] if kind in PRISMATIC_TYPES else twist[:3]
    F = np.array(nominal, dtype=float)
    F[:3, :3] = smallest_rotation(nominal[:3, :3] @ _unit(axis), direction) @ nominal[:3, :3]
    if kind not in PRISMATIC_TYPES:
        omega = twist[:3]
        s = float(omega @ omega)
        w = omega / np.sqrt(s)
        point = np.cross(omega, twist[3:]) / s  # the axis point closest to the origin
        F[:3, 3] = point + w * float(w @ (nominal[:3, 3] - point))
    return F


def calibrated_origins(
    chain: Sequence[ChainJoint],
    twists: np.ndarray,
    home: np.ndarray,
    base: np.ndarray | None = None,
    source: str = "URDF",
) -> dict[str, np.ndarray]:
    """New joint origins that make the URDF chain the calibrated POE model (module docstring).

    Parameters
    ----------
    chain : Sequence of ChainJoint
        The nominal joints from the root link to the tip, fixed ones included.
    twists : numpy.ndarray
        Calibrated space twists ``[omega; v]`` of the moving joints, (n, 6) (revolute
        ``omega`` non-zero; only its direction and the axis line count).
    home : numpy.ndarray
        Calibrated tip pose at ``q = 0``, 4x4.
    base : numpy.ndarray or None, optional
        World pose of the root link, 4x4 (default ``None``: identity).
    source : str, optional
        The file named in error messages (default ``"URDF"``).

    Returns
    -------
    dict of str to numpy.ndarray
        Joint name -> new origin (4x4), for every moving joint and the first fixed joint after
        the last one (if any).

    Raises
    ------
    ValueError
        When ``twists`` has not one row per moving joint.
    NoToolJointError
        When no fixed joint follows the last moving joint and ``home`` is off its axis (or
        turned about another direction) by more than :data:`HOME_TOLERANCE`.
    """
    moving = [j for j in chain if j.moves]
    twists = np.asarray(twists, dtype=float).reshape(-1, 6)
    if not moving or twists.shape[0] != len(moving):
        raise ValueError(
            f"{source}: {twists.shape[0]} calibrated twists for the {len(moving)} moving joints "
            "of the chain (expected one per moving joint, at least one)"
        )
    T_nominal = np.eye(4) if base is None else np.array(base, dtype=float)
    T = T_nominal.copy()  # the calibrated chain's frames, joint by joint
    origins: dict[str, np.ndarray] = {}
    k = 0
    last = max(i for i, joint in enumerate(chain) if joint.moves)
    for joint in chain[: last + 1]:
        nominal = T_nominal @ joint.origin
        if joint.moves:
            F = frame_on_twist(joint.kind, nominal, joint.axis, twists[k])
            origins[joint.name] = np.linalg.solve(T, F)
            T, k = F, k + 1
        else:
            T = T @ joint.origin
        T_nominal = nominal
    home = np.asarray(home, dtype=float)
    rest = list(chain[last + 1 :])
    if rest:
        beyond = np.eye(4)
        for joint in rest[1:]:
            beyond = beyond @ joint.origin
        origins[rest[0].name] = np.linalg.solve(T, home) @ np.linalg.inv(beyond)
        return origins
    last = moving[-1]
    miss = np.linalg.solve(T, home)  # home in the last joint's frame
    a = _unit(last.axis)
    turned = float(np.linalg.norm(miss[:3, :3] @ a - a))
    off_line = float(np.linalg.norm(miss[:3, 3] - a * float(a @ miss[:3, 3])))
    off_axis = turned if last.kind in PRISMATIC_TYPES else max(turned, off_line)
    if off_axis > HOME_TOLERANCE:
        raise NoToolJointError(
            f"{source}: the tip is the child link of moving joint {last.name!r}, so no fixed "
            f"joint can carry the calibrated tool pose, which lies {off_axis:.3g} (m or rad) "
            "off that joint's axis; choose as tip a link fixed to the last moving link "
            "(e.g. a tool or flange link), or add one to the URDF"
        )
    origins[last.name] = origins[last.name] @ miss
    return origins


#: Name of the tool frame in :func:`robot_chain` (angle brackets: never a URDF joint's name).
TOOL = "<tool>"


def robot_chain(robot: ChainRobot) -> list[ChainJoint]:
    """A chain robot's joints as a :class:`ChainJoint` list, its tool frame as a last fixed joint.

    Parameters
    ----------
    robot : plant.chain_robot.ChainRobot
        The robot (fixed joints of its URDF already composed into the origins and the tool).

    Returns
    -------
    list of ChainJoint
        One per moving joint (origin ``X_i``, axis), then the tool frame named :data:`TOOL`.
    """
    joints = [
        ChainJoint(name, kind, X, np.asarray(axis, dtype=float))
        for name, kind, X, axis in zip(
            robot.joint_names, robot.joint_types, robot.origin_matrices(), robot.axes,
            strict=True,
        )
    ]
    return [*joints, ChainJoint(TOOL, "fixed", np.asarray(robot.tool, dtype=float), np.zeros(3))]


def urdf_chain(path: str | Path, tip: str | None = None) -> list[ChainJoint]:
    """The joints from the root link to ``tip`` of a URDF file, fixed ones included.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.urdf`` file (read by :func:`plant.urdf.path_joints`).
    tip : str or None, optional
        The tip link (default ``None``: the only leaf of the actuated tree).

    Returns
    -------
    list of ChainJoint
        In order from the root, with the file's origins and axes.

    Raises
    ------
    plant.urdf.UrdfError
        For a URDF the reader refuses.
    """
    return [ChainJoint(j.name, j.type, vector_to_frame(j.origin), j.axis)
            for j in path_joints(path, tip)]


def check_tool_joint(chain: Sequence[ChainJoint], source: str = "URDF") -> None:
    """Refuse, before any fit, a chain with no fixed joint after its last moving joint.

    Parameters
    ----------
    chain : Sequence of ChainJoint
        The joints from the root link to the tip.
    source : str, optional
        The file named in the message (default ``"URDF"``).

    Raises
    ------
    NoToolJointError
        When the tip is the child link of the last moving joint: a calibrated tool pose off
        that joint's axis could not be written into the file.
    """
    if chain and chain[-1].moves:
        raise NoToolJointError(
            f"{source}: the tip is the child link of moving joint {chain[-1].name!r}: the "
            "calibrated URDF needs a fixed joint after the last moving joint to carry the "
            "calibrated tool pose; choose as tip (--tip) a link fixed to the last moving link "
            "(e.g. a tool or flange link), or add one to the URDF"
        )


def calibrated_chain_robot(robot: ChainRobot, twists: np.ndarray, home: np.ndarray,
                           name: str | None = None) -> ChainRobot:
    """The chain robot whose kinematics are the calibrated POE model, exactly.

    Parameters
    ----------
    robot : plant.chain_robot.ChainRobot
        The nominal robot.
    twists : numpy.ndarray
        Calibrated space twists, (n, 6) or (6n,).
    home : numpy.ndarray
        Calibrated home pose, 4x4.
    name : str or None, optional
        Name of the calibrated robot (default ``None``: ``<name>_calibrated``).

    Returns
    -------
    plant.chain_robot.ChainRobot
        ``robot`` with new joint origins and tool frame (:func:`calibrated_origins`); axes,
        limits and inertias unchanged.
    """
    origins = calibrated_origins(robot_chain(robot), twists, home, robot.base, robot.name)
    return replace(
        robot,
        name=name or f"{robot.name}_calibrated",
        origins=np.array([frame_to_vector(origins[j]) for j in robot.joint_names]),
        tool=origins[TOOL],
    )


def write_calibrated_urdf(robot: ChainRobot, twists: np.ndarray, home: np.ndarray,
                          out: str | Path) -> Path:
    """Copy the robot's URDF to ``out`` with the joint origins of the calibrated POE model.

    Only the ``<origin>`` of the chain's moving joints and of the first fixed joint after the
    last one change (:func:`calibrated_origins`, :mod:`calibration.urdf_writer`); read back
    with the same tip, the file gives the calibrated poses.

    Parameters
    ----------
    robot : plant.chain_robot.ChainRobot
        The nominal robot, read from ``robot.urdf_path`` with tip ``robot.tip``.
    twists : numpy.ndarray
        Calibrated space twists, (n, 6) or (6n,).
    home : numpy.ndarray
        Calibrated home pose, 4x4.
    out : str or pathlib.Path
        The URDF file to write.

    Returns
    -------
    pathlib.Path
        ``out``.

    Raises
    ------
    NoToolJointError
        When the chain has no fixed joint after its last moving joint and the calibrated home
        pose is off that joint's axis.
    """
    chain = urdf_chain(robot.urdf_path, robot.tip)
    origins = calibrated_origins(chain, twists, home, robot.base, robot.urdf_path)
    return write_joint_origins(robot.urdf_path, origins, out)
