"""The equations of every robot: kinematics, Jacobian and Newton–Euler dynamics of a serial chain.

A chain is given symbolically (CasADi SX) by its joints, whatever parametrisation produced them
(:func:`plant.kinematics.symbolic_chain`: DH, URDF origins and axes, POE twists):

- ``base``: the 4x4 transform from frame 0 (the root) to the world.
- per joint ``i``: ``transform``, the 4x4 ``T_i(q_i)`` from frame ``i-1`` to body frame ``i``,
  and ``screw``, the joint's unit screw ``A_i = [omega; v]`` in body frame ``i`` with
  ``dT_i/dq_i = T_i [A_i]``: ``omega`` the unit axis and ``v = -omega x r`` (``r`` a point of
  the axis) for a revolute joint, ``omega = 0`` and ``v`` the unit direction for a prismatic one.
- ``tool``: the 4x4 transform from the last body frame to the tool point.

Kinematics: world frames ``F_0 = base``, ``F_i = F_{i-1} T_i``, tool ``F_n tool``. The geometric
Jacobian is taken at the tool point with rows ``[linear velocity (3); angular velocity (3)]`` in
the world frame: column ``i`` is ``[R_i v_i + w_i x (p_tool - o_i); w_i]`` with
``w_i = R_i omega_i`` (``R_i``, ``o_i`` the rotation and origin of ``F_i``).

Dynamics: the recursive Newton–Euler algorithm in body frames (Lynch and Park 2017, sec. 8.3),
with twists ``V_i = [omega_i; v_i]`` (``v_i`` the velocity of the frame origin)::

    V_i  = Ad(T_i^-1) V_{i-1} + A_i qd_i
    dV_i = Ad(T_i^-1) dV_{i-1} + ad(V_i) A_i qd_i + A_i qdd_i
    f_i  = m_i a_ci + R_{i+1} f_{i+1},   a_ci the COM acceleration
    n_i  = I_i domega_i + omega_i x I_i omega_i + c_i x m_i a_ci + R_{i+1} n_{i+1}
           + p_{i+1} x R_{i+1} f_{i+1}
    tau_i = A_i . [n_i; f_i]

Gravity enters as an upward acceleration ``-g`` of the base. The mass matrix is made of RNEA
columns with unit accelerations, no velocity and no gravity. Body ``i``'s mass, COM ``c_i`` and
inertia ``I_i`` about the COM are in body frame ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class ChainJoint:
    """One joint of a symbolic chain (module docstring).

    Parameters
    ----------
    transform : casadi.SX
        ``T_i(q_i)``, 4x4, from frame ``i-1`` to body frame ``i`` (translation in m).
    screw : casadi.SX
        ``A_i = [omega; v]``, 6-vector in body frame ``i``, with ``dT_i/dq_i = T_i [A_i]``.
    """

    transform: ca.SX
    screw: ca.SX


@dataclass(frozen=True)
class SymbolicChain:
    """A serial chain as CasADi expressions: base, joints and tool (module docstring).

    Parameters
    ----------
    base : casadi.SX
        4x4 transform from frame 0 to the world.
    joints : tuple of ChainJoint
        The joints from the base.
    tool : casadi.SX
        4x4 transform from the last body frame to the tool point.
    """

    base: ca.SX
    joints: tuple[ChainJoint, ...]
    tool: ca.SX

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)


@dataclass(frozen=True)
class ChainBodies:
    """Inertial parameters of the bodies of a chain, symbolic; body ``i`` in body frame ``i``.

    Parameters
    ----------
    mass : list of casadi.SX
        Body masses [kg].
    com : list of casadi.SX
        Centres of mass in the body frames [m], 3-vectors.
    inertia : list of casadi.SX
        Inertia tensors about the COM, body-frame axes [kg m^2], 3x3.
    viscous : casadi.SX
        Viscous friction [N m s/rad or N s/m], (n,).
    coulomb : casadi.SX
        Coulomb friction [N m or N], (n,).
    armature : casadi.SX
        Reflected rotor inertias [kg m^2 or kg], (n,).
    gravity : casadi.SX
        Gravity in the world frame [m/s^2], (3,).
    """

    mass: list[ca.SX]
    com: list[ca.SX]
    inertia: list[ca.SX]
    viscous: ca.SX
    coulomb: ca.SX
    armature: ca.SX
    gravity: ca.SX


def chain_frames(chain: SymbolicChain) -> list[ca.SX]:
    """World frames ``[F_0, F_1, ..., F_n, F_tool]`` (n + 2 entries, 4x4 each).

    Parameters
    ----------
    chain : SymbolicChain
        The chain.

    Returns
    -------
    list of casadi.SX
        ``F_0 = base``, ``F_i = F_{i-1} T_i``, ``F_tool = F_n tool``.
    """
    frames = [chain.base]
    for joint in chain.joints:
        frames.append(frames[-1] @ joint.transform)
    frames.append(frames[-1] @ chain.tool)
    return frames


def chain_jacobian(chain: SymbolicChain, frames: list[ca.SX] | None = None) -> ca.SX:
    """The 6xn geometric Jacobian at the tool point, world frame, rows ``[linear; angular]``.

    Parameters
    ----------
    chain : SymbolicChain
        The chain.
    frames : list of casadi.SX or None, optional
        Its :func:`chain_frames` when already built; None builds them.

    Returns
    -------
    casadi.SX
        Column ``i`` as in the module docstring: linear rows [m/rad or 1], angular [1 or 0].
    """
    frames = chain_frames(chain) if frames is None else frames
    p_tool = frames[-1][0:3, 3]
    cols = []
    for i, joint in enumerate(chain.joints):
        R = frames[i + 1][0:3, 0:3]
        o = frames[i + 1][0:3, 3]
        w = R @ joint.screw[0:3]
        cols.append(ca.vertcat(R @ joint.screw[3:6] + ca.cross(w, p_tool - o), w))
    return ca.horzcat(*cols)


def chain_rnea(chain: SymbolicChain, bodies: ChainBodies, qd: ca.SX, qdd: ca.SX,
               with_gravity: bool) -> ca.SX:
    """Joint torques of the rigid bodies (no armature, no friction) for ``(q', q'')``.

    ``q`` is in the chain's transforms. Module docstring for the recursion.

    Parameters
    ----------
    chain : SymbolicChain
        The chain at ``q``.
    bodies : ChainBodies
        Its inertial parameters (gravity used when ``with_gravity``).
    qd : casadi.SX or casadi.DM
        Joint velocities [rad/s or m/s], (n,).
    qdd : casadi.SX or casadi.DM
        Joint accelerations [rad/s^2 or m/s^2], (n,).
    with_gravity : bool
        Include gravity; False gives ``M q'' + C q'``.

    Returns
    -------
    casadi.SX
        Joint torques [N m] or forces [N], (n,).

    Examples
    --------
    A pendulum turning about z with a point mass m = 2 kg at l = 0.5 m along x, gravity along
    -y: the torque at rest is ``m g l cos q``:

    >>> import casadi as ca
    >>> from plant.chain import ChainBodies, ChainJoint, SymbolicChain, chain_rnea
    >>> q = ca.SX.sym("q")
    >>> c, s = ca.cos(q), ca.sin(q)
    >>> T = ca.vertcat(ca.horzcat(c, -s, 0, 0), ca.horzcat(s, c, 0, 0),
    ...                ca.horzcat(0, 0, 1, 0), ca.horzcat(0, 0, 0, 1))
    >>> chain = SymbolicChain(ca.SX.eye(4), (ChainJoint(T, ca.DM([0, 0, 1, 0, 0, 0])),),
    ...                       ca.SX.eye(4))
    >>> bodies = ChainBodies([ca.SX(2.0)], [ca.DM([0.5, 0, 0])], [ca.SX.zeros(3, 3)],
    ...                      ca.DM([0.0]), ca.DM([0.0]), ca.DM([0.0]), ca.DM([0, -9.81, 0]))
    >>> G = ca.Function("G", [q], [chain_rnea(chain, bodies, ca.DM([0.0]), ca.DM([0.0]), True)])
    >>> round(float(G(0.3)), 9), round(2.0 * 9.81 * 0.5 * 0.955336489125606, 9)
    (9.371850958, 9.371850958)
    """
    n = chain.n
    omega = ca.SX.zeros(3)
    vel = ca.SX.zeros(3)
    omega_dot = ca.SX.zeros(3)
    R_base = chain.base[0:3, 0:3]
    # Gravity as a fictitious upward acceleration of the base, in base coordinates.
    vel_dot = -R_base.T @ bodies.gravity if with_gravity else ca.SX.zeros(3)
    rotations, offsets, forces, moments = [], [], [], []
    for i, joint in enumerate(chain.joints):
        R = joint.transform[0:3, 0:3]  # frame i -> frame i-1
        p = joint.transform[0:3, 3]  # origin i in frame i-1
        w_a, v_a = joint.screw[0:3], joint.screw[3:6]
        omega_prev, vel_prev, omega_dot_prev, vel_dot_prev = omega, vel, omega_dot, vel_dot
        omega = R.T @ omega_prev + w_a * qd[i]
        vel = R.T @ (vel_prev + ca.cross(omega_prev, p)) + v_a * qd[i]
        omega_dot = R.T @ omega_dot_prev + ca.cross(omega, w_a) * qd[i] + w_a * qdd[i]
        vel_dot = (R.T @ (vel_dot_prev + ca.cross(omega_dot_prev, p))
                   + (ca.cross(vel, w_a) + ca.cross(omega, v_a)) * qd[i] + v_a * qdd[i])
        accel = vel_dot + ca.cross(omega, vel)  # classical acceleration of origin i
        c = bodies.com[i]
        accel_com = accel + ca.cross(omega_dot, c) + ca.cross(omega, ca.cross(omega, c))
        inertia = bodies.inertia[i]
        force = bodies.mass[i] * accel_com
        forces.append(force)
        moments.append(inertia @ omega_dot + ca.cross(omega, inertia @ omega)
                       + ca.cross(c, force))
        rotations.append(R)
        offsets.append(p)
    tau = [None] * n
    f_next = n_next = None
    for i in reversed(range(n)):
        f_i, n_i = forces[i], moments[i]
        if f_next is not None:
            R_next, p_next = rotations[i + 1], offsets[i + 1]
            f_child = R_next @ f_next
            f_i = f_i + f_child
            n_i = n_i + R_next @ n_next + ca.cross(p_next, f_child)
        screw = chain.joints[i].screw
        tau[i] = ca.dot(screw[0:3], n_i) + ca.dot(screw[3:6], f_i)
        f_next, n_next = f_i, n_i
    return ca.vertcat(*tau)


def chain_mass_matrix(chain: SymbolicChain, bodies: ChainBodies) -> ca.SX:
    """``M(q) + diag(armature)`` from RNEA columns with unit accelerations.

    Parameters
    ----------
    chain : SymbolicChain
        The chain at ``q``.
    bodies : ChainBodies
        Its inertial parameters.

    Returns
    -------
    casadi.SX
        The n x n mass matrix [kg m^2, kg m, kg].
    """
    n = chain.n
    zeros = ca.DM.zeros(n)
    columns = [chain_rnea(chain, bodies, zeros, ca.DM.eye(n)[:, j], with_gravity=False)
               for j in range(n)]
    return ca.horzcat(*columns) + ca.diag(bodies.armature)


def solve_spd(A: ca.SX, b: ca.SX) -> ca.SX:
    """``x`` with ``A x = b`` for a symmetric positive definite ``A``, by ``A = L D L^T``.

    Without pivoting (an SPD matrix needs none): ``n^3/6`` multiplications and ``n``
    divisions, against the general QR of ``casadi.solve``; what the mass matrix needs.

    Parameters
    ----------
    A : casadi.SX
        Symmetric positive definite, n x n (only its lower triangle is read).
    b : casadi.SX
        Right-hand side, (n,).

    Returns
    -------
    casadi.SX
        The solution, (n,).

    Examples
    --------
    >>> import casadi as ca
    >>> from plant.chain import solve_spd
    >>> x = solve_spd(ca.SX(ca.DM([[4.0, 2.0], [2.0, 3.0]])), ca.SX(ca.DM([2.0, 5.0])))
    >>> [round(float(v), 12) for v in ca.evalf(x).full().ravel()]
    [-0.5, 2.0]
    """
    n = A.size1()
    L: dict[tuple[int, int], ca.SX] = {}
    d, d_inv = [], []
    for j in range(n):
        dj = A[j, j]
        for k in range(j):
            dj = dj - L[j, k] * L[j, k] * d[k]
        d.append(dj)
        d_inv.append(1 / dj)
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v = v - L[i, k] * L[j, k] * d[k]
            L[i, j] = v * d_inv[j]
    y = []
    for i in range(n):
        v = b[i]
        for k in range(i):
            v = v - L[i, k] * y[k]
        y.append(v)
    x = [None] * n
    for i in reversed(range(n)):
        v = y[i] * d_inv[i]
        for k in range(i + 1, n):
            v = v - L[k, i] * x[k]
        x[i] = v
    return ca.vertcat(*x)
