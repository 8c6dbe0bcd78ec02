"""Forward kinematics, geometric Jacobian and POE, as CasADi functions of the joint angles *and*
the kinematic parameters (so calibration can differentiate with respect to both).

Parameters are the packed vector of :meth:`plant.robot.Robot.kinematic_parameters` (length
``5n + 12``). One joint transform serves standard DH and Hayati's modified DH::

    T_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)

Poses are 4x4 in the world frame: ``T(q) = base * T_1 ... T_n * tool``. The geometric Jacobian
is taken at the tool point, rows ``[linear velocity (3); angular velocity (3)]`` in the world frame.

POE (space frame): ``T(q) = exp([xi_1] q_1) ... exp([xi_n] q_n) M``, ``xi_i = [omega_i; v_i]``.
The exponential is the general one for a twist whose ``omega`` is not unit length (needed by the
minimal POE error model of seed 001, which never normalises twists).

Functions are built once per joint count and cached.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from plant.robot import Robot, n_kinematic_parameters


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
    """Packed vector to (per-joint 5-vectors, base 6-vector, tool 6-vector).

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


def chain_frames(q: ca.SX, p_kin: ca.SX, n: int) -> list[ca.SX]:
    """World transforms ``[base, base*T_1, ..., base*T_1...T_n, ... * tool]`` (n + 2 entries).

    Parameters
    ----------
    q : casadi.SX
        Joint angles [rad], (n,).
    p_kin : casadi.SX
        Packed kinematic parameters (5n + 12).
    n : int
        Number of joints.

    Returns
    -------
    list of casadi.SX
        4x4 world transforms of frames 0 .. n and of the tool point.
    """
    joints, base, tool = split_kinematic_parameters(p_kin, n)
    frames = [frame_transform(base)]
    for i in range(n):
        frames.append(frames[-1] @ joint_transform(q[i], *[joints[i][k] for k in range(5)]))
    frames.append(frames[-1] @ frame_transform(tool))
    return frames


def _symbols(n: int) -> tuple[ca.SX, ca.SX]:
    return ca.SX.sym("q", n), ca.SX.sym("p_kin", n_kinematic_parameters(n))


@cache
def fk_function(n: int) -> ca.Function:
    """``fk(q, p_kin) -> T``: the 4x4 tool pose in the world frame of an ``n``-joint robot.

    ``q`` are the joint angles [rad] (n), ``p_kin`` the packed kinematic parameters
    (:meth:`plant.robot.Robot.kinematic_parameters`, 5n + 12, SI). Built once per ``n``.

    Parameters
    ----------
    n : int
        Number of joints.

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
    q, p = _symbols(n)
    return ca.Function("fk", [q, p], [chain_frames(q, p, n)[-1]], ["q", "p_kin"], ["T"])


@cache
def position_function(n: int) -> ca.Function:
    """``tool_position(q, p_kin) -> p`` (3, world frame).

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    casadi.Function
        ``tool_position(q [rad], p_kin) -> p`` [m], the translation of :func:`fk_function`.
    """
    q, p = _symbols(n)
    T = chain_frames(q, p, n)[-1]
    return ca.Function("tool_position", [q, p], [T[0:3, 3]], ["q", "p_kin"], ["p"])


def geometric_jacobian(q: ca.SX, p_kin: ca.SX, n: int) -> ca.SX:
    """6xn geometric Jacobian at the tool point, world frame, rows [linear; angular].

    Column ``i`` is ``[z_{i-1} x (p_tool - o_{i-1}); z_{i-1}]`` (revolute joints).

    Parameters
    ----------
    q : casadi.SX
        Joint angles [rad], (n,).
    p_kin : casadi.SX
        Packed kinematic parameters (5n + 12).
    n : int
        Number of joints.

    Returns
    -------
    casadi.SX
        The 6xn Jacobian: linear rows [m/rad], angular rows [1].
    """
    frames = chain_frames(q, p_kin, n)
    p_tool = frames[-1][0:3, 3]
    cols = []
    for i in range(n):
        z = frames[i][0:3, 2]
        o = frames[i][0:3, 3]
        cols.append(ca.vertcat(ca.cross(z, p_tool - o), z))
    return ca.horzcat(*cols)


@cache
def jacobian_function(n: int) -> ca.Function:
    """``jacobian(q, p_kin) -> J``: the 6xn geometric Jacobian at the tool point, world frame,
    rows ``[linear (m/rad); angular (1)]``.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    casadi.Function
        ``jacobian(q [rad], p_kin) -> J`` (6 x n) of :func:`geometric_jacobian`.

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
    q, p = _symbols(n)
    return ca.Function("jacobian", [q, p], [geometric_jacobian(q, p, n)], ["q", "p_kin"], ["J"])


@cache
def frames_function(n: int) -> ca.Function:
    """``frames(q, p_kin) -> (T_0, ..., T_n, T_tool)``: every frame of the chain in the world.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    casadi.Function
        Outputs ``T0`` .. ``Tn`` and ``T_tool``, 4x4 each (:func:`chain_frames`).
    """
    q, p = _symbols(n)
    frames = chain_frames(q, p, n)
    names = [f"T{i}" for i in range(n + 1)] + ["T_tool"]
    return ca.Function("frames", [q, p], frames, ["q", "p_kin"], names)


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


@cache
def poe_fk_function(n: int) -> ca.Function:
    """``poe_fk(q, twists, home) -> T``: the space-frame POE tool pose.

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
    q = ca.SX.sym("q", n)
    twists = ca.SX.sym("twists", 6 * n)
    home = ca.SX.sym("home", 16)
    T = ca.SX.eye(4)
    for i in range(n):
        T = T @ twist_exponential(twists[6 * i : 6 * i + 6], q[i])
    T = T @ ca.reshape(home, 4, 4)
    return ca.Function("poe_fk", [q, twists, home], [T], ["q", "twists", "home"], ["T"])


def dh_to_poe(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Space-frame twists ``(n, 6)`` and home pose ``(4, 4)`` of the same robot as its DH model.

    At ``q = 0`` joint ``i`` turns about the z axis of frame ``i-1``: ``omega_i = z_{i-1}``,
    ``v_i = -omega_i x o_{i-1}``; the home pose is the tool pose at ``q = 0``.

    Parameters
    ----------
    robot : Robot
        The robot (its DH parameters, base and tool).

    Returns
    -------
    twists : numpy.ndarray
        ``[omega; v]`` per joint, shape (n, 6), unit ``omega``, ``v`` in m.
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
    n = robot.n
    frames = frames_function(n)(np.zeros(n), robot.kinematic_parameters())
    frames = [np.array(T) for T in frames]
    twists = np.zeros((n, 6))
    for i in range(n):
        omega = frames[i][:3, 2]
        twists[i, :3] = omega
        twists[i, 3:] = -np.cross(omega, frames[i][:3, 3])
    return twists, frames[-1]
