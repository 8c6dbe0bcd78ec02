"""Forward kinematics, geometric Jacobian and POE, as CasADi functions of the joint angles *and*
the kinematic parameters (so calibration can differentiate with respect to both).

Every robot goes through the one chain of :mod:`plant.chain`; this module holds the
parametrisations that turn a packed kinematic parameter vector ``p_kin`` into the chain's joint
transforms and screws (:func:`symbolic_chain`, layouts in :mod:`plant.structure`):

- DH / Hayati (catalog robots, ``5n + 12`` parameters of
  :meth:`plant.robot.Robot.kinematic_parameters`)::

    T_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)

- URDF (:class:`plant.chain_robot.ChainRobot`, ``6n + 12``): ``T_i = X_i exp(S_i q_i)`` with
  ``X_i`` the joint origin ``[x, y, z, roll, pitch, yaw]`` and ``S_i`` the rotation about or the
  translation along the joint axis.

Poses are 4x4 in the world frame: ``T(q) = base * T_1 ... T_n * tool``. The geometric Jacobian
is taken at the tool point, rows ``[linear velocity (3); angular velocity (3)]`` in the world frame.

POE (space frame): ``T(q) = exp([xi_1] q_1) ... exp([xi_n] q_n) M``, ``xi_i = [omega_i; v_i]``,
the same chain with identity origins and the twists as screws. The exponential is the general
one for a twist whose ``omega`` is not unit length (needed by the minimal POE error model, which
never normalises twists).

Builders take a structure spec (:func:`plant.structure.as_structure`): a joint count ``n`` (the
DH structure), a :class:`plant.structure.ChainStructure` or a robot; functions are built once
per structure and cached.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from plant.chain import ChainJoint, SymbolicChain, chain_jacobian
from plant.chain import chain_frames as _chain_frames
from plant.structure import ChainStructure, as_structure


def _rot_x(angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def _rot_y(angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rot_z(angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def homogeneous(R: ca.SX, p: ca.SX) -> ca.SX:
    """4x4 transform from a 3x3 rotation and a 3-vector.

    Parameters
    ----------
    R : casadi.SX
        Rotation, 3x3.
    p : casadi.SX
        Translation [m], 3-vector.

    Returns
    -------
    casadi.SX
        ``[[R, p], [0, 0, 0, 1]]``.
    """
    return ca.vertcat(ca.horzcat(R, p), ca.horzcat(0, 0, 0, 1))


def frame_transform(v: ca.SX) -> ca.SX:
    """``[x, y, z, roll, pitch, yaw]`` to a 4x4 transform (``R = Rz(yaw) Ry(pitch) Rx(roll)``).

    The symbolic twin of :func:`plant.robot.vector_to_frame`.

    Parameters
    ----------
    v : casadi.SX
        Translation [m] then roll, pitch, yaw [rad], 6-vector.

    Returns
    -------
    casadi.SX
        The 4x4 transform.
    """
    R = _rot_z(v[5]) @ _rot_y(v[4]) @ _rot_x(v[3])
    return homogeneous(R, v[0:3])


def joint_transform(q: ca.SX, theta_offset: ca.SX, d: ca.SX, a: ca.SX, alpha: ca.SX,
                    beta: ca.SX) -> ca.SX:
    """``Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha) Ry(beta)`` as a 4x4 transform.

    From frame ``i-1`` to frame ``i`` (standard DH with ``beta = 0``, Hayati otherwise).

    Parameters
    ----------
    q : casadi.SX
        Joint angle [rad].
    theta_offset : casadi.SX
        Joint angle offset [rad].
    d : casadi.SX
        Offset along z of frame ``i-1`` [m].
    a : casadi.SX
        Length along x of frame ``i`` [m].
    alpha : casadi.SX
        Twist about x [rad].
    beta : casadi.SX
        Hayati twist about y [rad].

    Returns
    -------
    casadi.SX
        The 4x4 transform.
    """
    Rz = _rot_z(q + theta_offset)
    R = Rz @ _rot_x(alpha) @ _rot_y(beta)
    p = Rz @ ca.vertcat(a, 0, d)
    return homogeneous(R, p)


def split_kinematic_parameters(p_kin: ca.SX, n: int) -> tuple[list[ca.SX], ca.SX, ca.SX]:
    """Packed vector to (per-joint 5-vectors, base 6-vector, tool 6-vector), DH layout.

    Parameters
    ----------
    p_kin : casadi.SX
        Packed kinematic parameters (:meth:`plant.robot.Robot.kinematic_parameters`, 5n + 12).
    n : int
        Number of joints.

    Returns
    -------
    joints : list of casadi.SX
        Per joint ``[theta_offset, d, a, alpha, beta]`` [rad, m, m, rad, rad].
    base : casadi.SX
        ``[x, y, z, roll, pitch, yaw]`` of the base [m, rad].
    tool : casadi.SX
        ``[x, y, z, roll, pitch, yaw]`` of the tool [m, rad].
    """
    joints = [p_kin[5 * i : 5 * i + 5] for i in range(n)]
    return joints, p_kin[5 * n : 5 * n + 6], p_kin[5 * n + 6 : 5 * n + 12]


def dh_joint(q: ca.SX, parameters: ca.SX) -> ChainJoint:
    """A DH / Hayati joint: :func:`joint_transform` and its screw in frame ``i``.

    The joint turns about z of frame ``i-1`` through its origin: in frame ``i``,
    ``omega = R^T z`` and ``v = R^T (z x p)`` (``R``, ``p`` of the transform).

    Parameters
    ----------
    q : casadi.SX
        Joint angle [rad].
    parameters : casadi.SX
        ``[theta_offset, d, a, alpha, beta]`` [rad, m, m, rad, rad].

    Returns
    -------
    plant.chain.ChainJoint
        Transform and screw of :mod:`plant.chain`.
    """
    T = joint_transform(q, *[parameters[k] for k in range(5)])
    R, p = T[0:3, 0:3], T[0:3, 3]
    z = ca.vertcat(0, 0, 1)
    return ChainJoint(T, ca.vertcat(R.T @ z, R.T @ ca.cross(z, p)))


def axis_rotation(axis: tuple[float, float, float], angle: ca.SX) -> ca.SX:
    """Rotation by ``angle`` about a constant unit ``axis`` (Rodrigues; exact for ±x, ±y, ±z).

    Parameters
    ----------
    axis : tuple of float
        Unit axis (3 numbers).
    angle : casadi.SX
        Angle [rad].

    Returns
    -------
    casadi.SX
        The 3x3 rotation ``I + sin(angle) K + (1 - cos(angle)) K^2``, ``K`` the skew matrix of
        ``axis``; for a coordinate axis ``Rx``, ``Ry`` or ``Rz`` of ``±angle``.
    """
    for k, rot in enumerate((_rot_x, _rot_y, _rot_z)):
        unit = [0.0, 0.0, 0.0]
        for sign in (1.0, -1.0):
            unit[k] = sign
            if tuple(axis) == tuple(unit):
                return rot(sign * angle)
    K = _skew(ca.DM(list(axis)))
    return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def urdf_joint(q: ca.SX, origin: ca.SX, joint_type: str,
               axis: tuple[float, float, float]) -> ChainJoint:
    """A URDF joint: ``X exp(S q)``, with its screw ``[axis; 0]`` or ``[0; axis]``.

    Parameters
    ----------
    q : casadi.SX
        Joint angle [rad] or displacement [m].
    origin : casadi.SX
        ``[x, y, z, roll, pitch, yaw]`` of the joint origin ``X`` [m, rad].
    joint_type : str
        ``"revolute"`` or ``"prismatic"``.
    axis : tuple of float
        The unit joint axis in the joint frame.

    Returns
    -------
    plant.chain.ChainJoint
        Transform and screw of :mod:`plant.chain`.
    """
    X = frame_transform(origin)
    a = ca.DM(list(axis))
    if joint_type == "prismatic":
        return ChainJoint(X @ homogeneous(ca.SX.eye(3), a * q), ca.vertcat(ca.DM.zeros(3), a))
    return ChainJoint(X @ homogeneous(axis_rotation(axis, q), ca.SX.zeros(3)),
                      ca.vertcat(a, ca.DM.zeros(3)))


def symbolic_chain(spec: object, q: ca.SX, p_kin: ca.SX) -> SymbolicChain:
    """The chain of :mod:`plant.chain` at ``q`` from the packed parameters of a structure.

    Parameters
    ----------
    spec : int or ChainStructure or Robot or ChainRobot
        The structure (:func:`plant.structure.as_structure`).
    q : casadi.SX
        Joint positions [rad or m], (n,).
    p_kin : casadi.SX
        Packed kinematic parameters of that structure.

    Returns
    -------
    SymbolicChain
        Base, joints and tool as expressions of ``q`` and ``p_kin``.
    """
    structure = as_structure(spec)
    n, k = structure.n, structure.parameters_per_joint
    if structure.kind == "dh":
        joints = [dh_joint(q[i], p_kin[5 * i : 5 * i + 5]) for i in range(n)]
    else:
        joints = [urdf_joint(q[i], p_kin[6 * i : 6 * i + 6], structure.joint_types[i],
                             structure.axes[i]) for i in range(n)]
    base = frame_transform(p_kin[k * n : k * n + 6])
    tool = frame_transform(p_kin[k * n + 6 : k * n + 12])
    return SymbolicChain(base, tuple(joints), tool)


def chain_frames(q: ca.SX, p_kin: ca.SX, n: object) -> list[ca.SX]:
    """World transforms ``[base, base*T_1, ..., base*T_1...T_n, ... * tool]`` (n + 2 entries).

    Parameters
    ----------
    q : casadi.SX
        Joint positions [rad or m], (n,).
    p_kin : casadi.SX
        Packed kinematic parameters of the structure.
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).

    Returns
    -------
    list of casadi.SX
        4x4 world transforms of frames 0 .. n and of the tool point.
    """
    return _chain_frames(symbolic_chain(n, q, p_kin))


def _symbols(structure: ChainStructure) -> tuple[ca.SX, ca.SX]:
    return ca.SX.sym("q", structure.n), ca.SX.sym("p_kin", structure.n_kinematic_parameters)


def fk_function(n: object) -> ca.Function:
    """``fk(q, p_kin) -> T``: the 4x4 tool pose in the world frame.

    ``q`` are the joint positions [rad or m] (n), ``p_kin`` the packed kinematic parameters of
    the structure (``robot.kinematic_parameters()``, SI). Built once per structure.

    Parameters
    ----------
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: the DH robot of ``n`` joints).

    Returns
    -------
    casadi.Function
        ``fk(q, p_kin) -> T``, ``T`` 4x4 with the translation in m.

    Examples
    --------
    The planar two-link arm (a = 1 m, 0.8 m) at q = (30°, 60°): the tool is at
    (cos 30° + 0.8 cos 90°, sin 30° + 0.8 sin 90°) = (0.866, 1.3) m, turned by 90°:

    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from plant.kinematics import fk_function
    >>> robot = load_robot("planar2")
    >>> T = np.array(fk_function(robot.n)(np.radians([30, 60]), robot.kinematic_parameters()))
    >>> T[:3, 3].round(4) + 0.0
    array([0.866, 1.3  , 0.   ])
    >>> T[:2, :2].round(12) + 0.0
    array([[ 0., -1.],
           [ 1.,  0.]])
    """
    return _fk_function(as_structure(n))


@cache
def _fk_function(structure: ChainStructure) -> ca.Function:
    q, p = _symbols(structure)
    T = chain_frames(q, p, structure)[-1]
    return ca.Function("fk", [q, p], [T], ["q", "p_kin"], ["T"])


def position_function(n: object) -> ca.Function:
    """``tool_position(q, p_kin) -> p`` (3, world frame).

    Parameters
    ----------
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).

    Returns
    -------
    casadi.Function
        ``tool_position(q [rad or m], p_kin) -> p`` [m], the translation of :func:`fk_function`.
    """
    return _position_function(as_structure(n))


@cache
def _position_function(structure: ChainStructure) -> ca.Function:
    q, p = _symbols(structure)
    T = chain_frames(q, p, structure)[-1]
    return ca.Function("tool_position", [q, p], [T[0:3, 3]], ["q", "p_kin"], ["p"])


def geometric_jacobian(q: ca.SX, p_kin: ca.SX, n: object) -> ca.SX:
    """6xn geometric Jacobian at the tool point, world frame, rows [linear; angular].

    For a DH joint column ``i`` is ``[z_{i-1} x (p_tool - o_{i-1}); z_{i-1}]``; in general
    :func:`plant.chain.chain_jacobian`.

    Parameters
    ----------
    q : casadi.SX
        Joint positions [rad or m], (n,).
    p_kin : casadi.SX
        Packed kinematic parameters of the structure.
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).

    Returns
    -------
    casadi.SX
        The 6xn Jacobian: linear rows [m/rad or 1], angular rows [1 or 0].
    """
    return chain_jacobian(symbolic_chain(n, q, p_kin))


def jacobian_function(n: object) -> ca.Function:
    """``jacobian(q, p_kin) -> J``: the 6xn geometric Jacobian at the tool point, world frame,
    rows ``[linear (m/rad); angular (1)]``.

    Parameters
    ----------
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).

    Returns
    -------
    casadi.Function
        ``jacobian(q [rad or m], p_kin) -> J`` (6 x n) of :func:`geometric_jacobian`.

    Examples
    --------
    For the planar two-link arm the linear rows are the textbook
    ``[[-a1 s1 - a2 s12, -a2 s12], [a1 c1 + a2 c12, a2 c12]]`` and both joints turn about z:

    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from plant.kinematics import jacobian_function
    >>> robot = load_robot("planar2")
    >>> J = np.array(jacobian_function(2)(np.radians([30, 60]), robot.kinematic_parameters()))
    >>> J[[0, 1, 5]].round(4) + 0.0
    array([[-1.3  , -0.8  ],
           [ 0.866,  0.   ],
           [ 1.   ,  1.   ]])
    """
    return _jacobian_function(as_structure(n))


@cache
def _jacobian_function(structure: ChainStructure) -> ca.Function:
    q, p = _symbols(structure)
    J = geometric_jacobian(q, p, structure)
    return ca.Function("jacobian", [q, p], [J], ["q", "p_kin"], ["J"])


def frames_function(n: object) -> ca.Function:
    """``frames(q, p_kin) -> (T_0, ..., T_n, T_tool)``: every frame of the chain in the world.

    Parameters
    ----------
    n : int or ChainStructure or Robot or ChainRobot
        The structure spec (a joint count: DH).

    Returns
    -------
    casadi.Function
        Outputs ``T0`` .. ``Tn`` and ``T_tool``, 4x4 each (:func:`chain_frames`).
    """
    return _frames_function(as_structure(n))


@cache
def _frames_function(structure: ChainStructure) -> ca.Function:
    q, p = _symbols(structure)
    frames = chain_frames(q, p, structure)
    names = [f"T{i}" for i in range(structure.n + 1)] + ["T_tool"]
    return ca.Function("frames", [q, p], frames, ["q", "p_kin"], names)


@cache
def _space_screws_function(structure: ChainStructure) -> ca.Function:
    """``(q, p_kin) -> (S, T_tool)``: joint screws in the world frame (6 x n) and tool pose."""
    q, p = _symbols(structure)
    chain = symbolic_chain(structure, q, p)
    frames = _chain_frames(chain)
    cols = []
    for i, joint in enumerate(chain.joints):
        R, o = frames[i + 1][0:3, 0:3], frames[i + 1][0:3, 3]
        w = R @ joint.screw[0:3]
        cols.append(ca.vertcat(w, ca.cross(o, w) + R @ joint.screw[3:6]))
    return ca.Function("space_screws", [q, p], [ca.horzcat(*cols), frames[-1]],
                       ["q", "p_kin"], ["S", "T_tool"])


# --------------------------------------------------------------------------- POE

def _skew(w: ca.SX) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0)
    )

def twist_exponential(twist: ca.SX, theta: ca.SX) -> ca.SX:
    """``exp([xi] theta)`` for ``xi = [omega; v]``, omega of any length (series near zero).

    With ``phi = |omega theta|``: ``R = I + sin(phi)/phi W + (1 - cos phi)/phi² W²`` and the
    translation ``(I + (1 - cos phi)/phi² W + (phi - sin phi)/phi³ W²) v theta``, ``W`` the skew
    matrix of ``omega theta``; below ``phi² = 1e-10`` the coefficients are their Taylor series.

    Parameters
    ----------
    twist : casadi.SX
        ``[omega; v]``, 6-vector (``omega`` [1], ``v`` [m]), not normalised.
    theta : casadi.SX
        Joint angle [rad].

    Returns
    -------
    casadi.SX
        The 4x4 transform.
    """
    w = twist[0:3] * theta
    v = twist[3:6] * theta
    phi2 = ca.dot(w, w)
    small = phi2 < 1e-10
    phi = ca.sqrt(ca.if_else(small, 1.0, phi2))
    phi2_safe = ca.if_else(small, 1.0, phi2)
    s1 = ca.if_else(small, 1 - phi2 / 6, ca.sin(phi) / phi)
    s2 = ca.if_else(small, 0.5 - phi2 / 24, (1 - ca.cos(phi)) / phi2_safe)
    s3 = ca.if_else(small, 1.0 / 6 - phi2 / 120, (phi - ca.sin(phi)) / (phi2_safe * phi))
    W = _skew(w)
    W2 = W @ W
    R = ca.SX.eye(3) + s1 * W + s2 * W2
    V = ca.SX.eye(3) + s2 * W + s3 * W2
    return homogeneous(R, V @ v)


def poe_fk_function(n: int) -> ca.Function:
    """``poe_fk(q, twists, home) -> T``: the space-frame POE tool pose.

    The chain of :mod:`plant.chain` with ``T_i = exp([xi_i] q_i)`` (identity origins: body
    frame ``i`` is the world frame at ``q = 0``, so the screw in it is ``xi_i``) and
    ``tool = home``.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    casadi.Function
        ``poe_fk(q, twists, home) -> T`` with ``q`` [rad] (n), twists ``6n`` (joint-major
        ``[omega; v]``, ``v`` in m), home 16 (the 4x4 home pose flattened column-major, i.e.
        ``M.flatten(order="F")``) and ``T`` 4x4.
    """
    return _poe_fk_function(int(n))


@cache
def _poe_fk_function(n: int) -> ca.Function:
    q = ca.SX.sym("q", n)
    twists = ca.SX.sym("twists", 6 * n)
    home = ca.SX.sym("home", 16)
    joints = tuple(
        ChainJoint(twist_exponential(twists[6 * i : 6 * i + 6], q[i]), twists[6 * i : 6 * i + 6])
        for i in range(n)
    )
    chain = SymbolicChain(ca.SX.eye(4), joints, ca.reshape(home, 4, 4))
    T = _chain_frames(chain)[-1]
    return ca.Function("poe_fk", [q, twists, home], [T], ["q", "twists", "home"], ["T"])


def dh_to_poe(robot: object) -> tuple[np.ndarray, np.ndarray]:
    """Space-frame twists ``(n, 6)`` and home pose ``(4, 4)`` of the same robot as its model.

    At ``q = 0`` each joint's screw is carried to the world frame: for a DH joint
    ``omega_i = z_{i-1}``, ``v_i = -omega_i x o_{i-1}``; for a URDF joint the axis through the
    joint frame's origin (revolute) or the direction (prismatic, ``omega = 0``). The home pose
    is the tool pose at ``q = 0``.

    Parameters
    ----------
    robot : Robot or ChainRobot
        The robot (its kinematic parameters, base and tool).

    Returns
    -------
    twists : numpy.ndarray
        ``[omega; v]`` per joint, shape (n, 6), unit ``omega`` (zero for a prismatic joint),
        ``v`` in m.
    home : numpy.ndarray
        The 4x4 tool pose at ``q = 0``.

    Examples
    --------
    Both models give the same tool pose:

    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from plant.kinematics import dh_to_poe, fk_function, poe_fk_function
    >>> robot = load_robot("kr5_arc")
    >>> twists, home = dh_to_poe(robot)
    >>> q = np.array([0.1, -0.5, 0.7, 0.2, 0.9, -0.3])
    >>> T_poe = np.array(poe_fk_function(6)(q, twists.ravel(), home.flatten(order="F")))
    >>> T_dh = np.array(fk_function(6)(q, robot.kinematic_parameters()))
    >>> bool(np.allclose(T_poe, T_dh, atol=1e-12))
    True
    """
    structure = as_structure(robot)
    S, home = _space_screws_function(structure)(np.zeros(structure.n),
                                                robot.kinematic_parameters())
    return np.array(S).T.copy(), np.array(home)
