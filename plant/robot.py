"""The robot description: kinematic and inertial parameters as data, in SI units.

Conventions (see docs/architecture.md):

- Joint ``i`` (1-based in the docs, 0-based in arrays) has the transform
  ``T_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)`` from frame ``i-1`` to
  frame ``i``. All ``beta = 0`` is standard Denavit–Hartenberg; a non-zero ``beta_i`` is Hayati's
  modified DH for a nearly parallel pair of axes (then ``d_i`` is conventionally 0).
- ``base`` maps the robot's frame 0 to the world; ``tool`` maps frame ``n`` to the tool point.
- Link ``i``'s centre of mass ``com[i]`` [m] and inertia ``inertia[i]`` [kg m^2] (about the COM)
  are expressed in frame ``i``.
- ``gravity`` [m/s^2] is expressed in the world frame.
- Joint angles: the model (DH) angles ``q`` above are what the kinematics and dynamics use. A
  controller may report other angles ``q_c`` (coupled axes, opposite signs); the joint map links
  them: ``q = coupling @ (direction * q_c)`` (``direction`` entries +1 or -1). Example, a FANUC
  arm whose J3 is measured from the horizontal: the DH angle of joint 3 is J3 + J2, so row 3 of
  ``coupling`` is ``[0, 1, 1, 0, 0, 0]``. Identity coupling and +1 directions are the default.
- ``targets`` name points fixed to the tool frame [m] (e.g. laser-tracker reflectors).
- ``calibration`` is free-form provenance of a calibrated robot (data file, method, residuals).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from plant.structure import ChainStructure, dh_structure

#: Entries of one joint in the packed kinematic parameter vector, in order.
JOINT_PARAMETER_NAMES = ("theta_offset", "d", "a", "alpha", "beta")
#: Entries of a frame (base or tool) in the packed vectors (rpy, R = Rz(yaw) Ry(pitch) Rx(roll)).
FRAME_PARAMETER_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def n_kinematic_parameters(n: int) -> int:
    """Length of the packed kinematic parameter vector of an ``n``-joint robot.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    int
        ``5 n + 12``: five per joint (:data:`JOINT_PARAMETER_NAMES`), six each for the base and
        the tool frame (:data:`FRAME_PARAMETER_NAMES`).

    Examples
    --------
    >>> from plant.robot import n_kinematic_parameters
    >>> n_kinematic_parameters(6)
    42
    """
    return len(JOINT_PARAMETER_NAMES) * n + 2 * len(FRAME_PARAMETER_NAMES)


def n_dynamic_parameters(n: int) -> int:
    """Length of the packed dynamic parameter vector of an ``n``-joint robot.

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    int
        ``n_kinematic_parameters(n) + 13 n + 3``: the kinematic parameters, then per joint mass
        (1), centre of mass (3), inertia (6), viscous, Coulomb and armature (1 each), then
        gravity (3); see :meth:`Robot.dynamic_parameters`.
    """
    return n_kinematic_parameters(n) + n * (1 + 3 + 6 + 3) + 3


def kinematic_parameter_names(n: int) -> list[str]:
    """Names of the packed kinematic parameters: ``d2``, ``alpha3``, ``base.x``, ``tool.yaw``...

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    list of str
        :func:`n_kinematic_parameters` names in the order of
        :meth:`Robot.kinematic_parameters`; joints are numbered from 1.

    Examples
    --------
    >>> from plant.robot import kinematic_parameter_names
    >>> kinematic_parameter_names(1)[:5]
    ['theta_offset1', 'd1', 'a1', 'alpha1', 'beta1']
    """
    names = [f"{p}{i + 1}" for i in range(n) for p in JOINT_PARAMETER_NAMES]
    names += [f"base.{p}" for p in FRAME_PARAMETER_NAMES]
    names += [f"tool.{p}" for p in FRAME_PARAMETER_NAMES]
    return names


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    roll : float
        Angle about x, applied first [rad].
    pitch : float
        Angle about y [rad].
    yaw : float
        Angle about z, applied last [rad].

    Returns
    -------
    numpy.ndarray
        The 3x3 rotation matrix.

    Examples
    --------
    A yaw of 90° turns x into y:

    >>> import numpy as np
    >>> from plant.robot import rpy_to_matrix
    >>> (rpy_to_matrix(0.0, 0.0, np.pi / 2) @ [1.0, 0.0, 0.0]).round(12) + 0.0
    array([0., 1., 0.])
    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2]).

    Parameters
    ----------
    R : numpy.ndarray
        A 3x3 rotation matrix.

    Returns
    -------
    tuple of float
        ``(roll, pitch, yaw)`` [rad]; roll and yaw in [-pi, pi], pitch in [-pi/2, pi/2]
        (at pitch = ±pi/2 the split between roll and yaw is arbitrary).
    """
    R = np.asarray(R, dtype=float)
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    # Yaw and pitch from R Rx(roll)^T = Rz(yaw) Ry(pitch), whose entries [0, 1] = -sin(yaw) and
    # [1, 1] = cos(yaw) keep their size near pitch = ±pi/2: the three angles rebuild R to
    # rounding even there (reading yaw from R[1, 0], R[0, 0] = cos(pitch) (...) would not).
    cr, sr = np.cos(roll), np.sin(roll)
    Rx_t = np.array([[1.0, 0.0, 0.0], [0.0, cr, sr], [0.0, -sr, cr]])
    M = R @ Rx_t
    yaw = float(np.arctan2(-M[0, 1], M[1, 1]))
    pitch = float(np.arctan2(-M[2, 0], np.hypot(M[0, 0], M[1, 0])))
    return roll, pitch, yaw


def frame_to_vector(T: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform to ``[x, y, z, roll, pitch, yaw]``.

    Parameters
    ----------
    T : numpy.ndarray
        A 4x4 homogeneous transform (translation in m).

    Returns
    -------
    numpy.ndarray
        ``[x, y, z]`` [m] and ``[roll, pitch, yaw]`` [rad] of :func:`matrix_to_rpy`, shape (6,).
    """
    return np.concatenate([T[:3, 3], matrix_to_rpy(T[:3, :3])])


def vector_to_frame(v: np.ndarray) -> np.ndarray:
    """``[x, y, z, roll, pitch, yaw]`` to a 4x4 homogeneous transform.

    Parameters
    ----------
    v : numpy.ndarray
        Translation [m] then roll, pitch, yaw [rad] (``R = Rz(yaw) Ry(pitch) Rx(roll)``),
        shape (6,).

    Returns
    -------
    numpy.ndarray
        The 4x4 transform; :func:`frame_to_vector` inverts it.
    """
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(*v[3:6])
    T[:3, 3] = v[:3]
    return T


def _inertia_to_vector(inertia: np.ndarray) -> np.ndarray:
    """(n,3,3) inertia tensors to (n,6) ``[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]``."""
    return np.stack(
        [inertia[:, 0, 0], inertia[:, 1, 1], inertia[:, 2, 2],
         inertia[:, 0, 1], inertia[:, 0, 2], inertia[:, 1, 2]],
        axis=1,
    )


@dataclass(frozen=True, kw_only=True, init=False)
class JointSpace:
    """What every robot model shares: its fields besides the joint geometry (frames, inertial
    and friction parameters, gravity, joint map, provenance) and its joint-space behaviour.

    Subclasses (:class:`Robot`, :class:`plant.chain_robot.ChainRobot`) are frozen dataclasses
    that add their joint geometry, ``name``, ``joint_min`` and ``joint_max`` [rad or m] and the
    property ``n``; their constructors take the fields below as keywords (their docstrings give
    units and shapes): ``base``, ``tool`` (4x4), ``mass`` (n,), ``com`` (n, 3), ``inertia``
    (n, 3, 3), ``viscous``, ``coulomb``, ``armature`` (n,) or None, ``gravity`` (3,),
    ``description``, ``source``, ``joint_coupling`` (n, n) or None, ``joint_direction`` (n,) or
    None, ``targets`` and ``calibration``.
    """

    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tool: np.ndarray = field(default_factory=lambda: np.eye(4))
    mass: np.ndarray | None = None
    com: np.ndarray | None = None
    inertia: np.ndarray | None = None
    viscous: np.ndarray | None = None
    coulomb: np.ndarray | None = None
    armature: np.ndarray | None = None
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    description: str = ""
    source: str = ""
    joint_coupling: np.ndarray | None = None  # (n, n); None = identity
    joint_direction: np.ndarray | None = None  # (n,) of +1/-1; None = all +1
    targets: dict = field(default_factory=dict)  # name -> (3,) point in the tool frame [m]
    calibration: dict = field(default_factory=dict)  # provenance of a calibrated robot

    @property
    def has_joint_map(self) -> bool:
        """True when controller angles differ from model angles (coupling or directions)."""
        return self.joint_coupling is not None or self.joint_direction is not None

    def joint_map(self) -> np.ndarray:
        """``M`` (n, n) with ``q_model = M @ q_controller``: ``coupling @ diag(direction)``.

        Returns
        -------
        numpy.ndarray
            The joint map (identity without ``joint_coupling`` and ``joint_direction``).
        """
        C = np.eye(self.n) if self.joint_coupling is None else np.asarray(self.joint_coupling)
        d = np.ones(self.n) if self.joint_direction is None else np.asarray(self.joint_direction)
        return C * d[None, :]

    def to_model_angles(self, q_controller: np.ndarray) -> np.ndarray:
        """Model (DH) angles from controller angles, ``(..., n)``.

        Parameters
        ----------
        q_controller : numpy.ndarray
            Angles as the robot controller reports them [rad], shape (..., n).

        Returns
        -------
        numpy.ndarray
            ``q = M @ q_c`` of :meth:`joint_map` [rad], same shape.
        """
        return np.asarray(q_controller, dtype=float) @ self.joint_map().T

    def to_controller_angles(self, q_model: np.ndarray) -> np.ndarray:
        """Controller angles from model (DH) angles, ``(..., n)``.

        Parameters
        ----------
        q_model : numpy.ndarray
            Model (DH) angles [rad], shape (..., n).

        Returns
        -------
        numpy.ndarray
            ``q_c = M⁻¹ q`` of :meth:`joint_map` [rad], same shape.
        """
        return np.linalg.solve(self.joint_map(), np.asarray(q_model, dtype=float).T).T

    @property
    def has_dynamics(self) -> bool:
        """True when inertial parameters are present."""
        return self.mass is not None

    def in_limits(self, q: np.ndarray) -> bool:
        """True when every joint angle lies within its limits.

        Parameters
        ----------
        q : numpy.ndarray
            Model joint angles [rad], (n,); the limits are inclusive.

        Returns
        -------
        bool
            ``joint_min <= q <= joint_max`` for every joint.
        """
        q = np.asarray(q)
        return bool(np.all(q >= self.joint_min) and np.all(q <= self.joint_max))

    def random_configurations(self, count: int, rng: np.random.Generator,
                              margin: float = 0.0) -> np.ndarray:
        """``count`` joint vectors drawn uniformly within the limits shrunk by ``margin`` [rad].

        Parameters
        ----------
        count : int
            Number of configurations.
        rng : numpy.random.Generator
            Source of the draws.
        margin : float, optional
            Distance kept from each limit [rad]; default 0. An infinite limit (a continuous
            joint) counts as ±pi.

        Returns
        -------
        numpy.ndarray
            Joint angles [rad], shape (count, n).
        """
        lo = np.where(np.isfinite(self.joint_min), self.joint_min, -np.pi) + margin
        hi = np.where(np.isfinite(self.joint_max), self.joint_max, np.pi) - margin
        return rng.uniform(lo, hi, size=(count, self.n))

    def dynamic_parameters(self) -> np.ndarray:
        """Packed ``[p_kin, mass(n), com(3n), inertia(6n), viscous(n), coulomb(n), armature(n),
        gravity(3)]``.

        Inertias are packed per link as ``[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]``; ``p_kin`` is
        ``kinematic_parameters()`` (its layout depends on the robot's
        :class:`plant.structure.ChainStructure`).

        Returns
        -------
        numpy.ndarray
            The ``structure.n_dynamic_parameters`` entries (SI) that :mod:`plant.dynamics`
            takes as ``p_dyn``.

        Raises
        ------
        ValueError
            When the robot has no inertial parameters (no ``[dynamics]`` table).
        """
        if not self.has_dynamics:
            raise ValueError(f"robot {self.name!r} has no inertial parameters ([dynamics] table)")
        return np.concatenate(
            [
                self.kinematic_parameters(),
                self.mass,
                self.com.ravel(),
                _inertia_to_vector(self.inertia).ravel(),
                self.viscous,
                self.coulomb,
                self.armature,
                self.gravity,
            ]
        )


@dataclass(frozen=True)
class Robot(JointSpace):
    """A serial robot with revolute joints, SI units; see the module docstring for conventions.

    Arrays of one entry per joint have shape (n,), in joint order from the base.

    Parameters
    ----------
    name : str
        Catalog name of the robot (the file stem of ``plant/robots/<name>.toml``).
    theta_offset : numpy.ndarray
        Joint angle offsets [rad], (n,).
    d : numpy.ndarray
        DH link offsets along z of frame ``i-1`` [m], (n,).
    a : numpy.ndarray
        DH link lengths along x of frame ``i`` [m], (n,).
    alpha : numpy.ndarray
        DH link twists about x [rad], (n,).
    beta : numpy.ndarray
        Hayati twists about y [rad], (n,); all zero for standard DH.
    joint_min : numpy.ndarray
        Lower joint limits [rad], (n,).
    joint_max : numpy.ndarray
        Upper joint limits [rad], (n,), each above ``joint_min``.
    base : numpy.ndarray, optional
        4x4 transform from the robot's frame 0 to the world; default identity.
    tool : numpy.ndarray, optional
        4x4 transform from frame ``n`` to the tool point; default identity.
    mass : numpy.ndarray or None, optional
        Link masses [kg], (n,); None (default) for a kinematic-only robot.
    com : numpy.ndarray or None, optional
        Link centres of mass in the link frame [m], (n, 3).
    inertia : numpy.ndarray or None, optional
        Link inertia tensors about the COM in the link frame [kg m^2], (n, 3, 3).
    viscous : numpy.ndarray or None, optional
        Viscous friction coefficients [N m s/rad], (n,).
    coulomb : numpy.ndarray or None, optional
        Coulomb friction torques [N m], (n,).
    armature : numpy.ndarray or None, optional
        Rotor inertias reflected to the joints [kg m^2], (n,), added to the mass matrix diagonal.
    gravity : numpy.ndarray, optional
        Gravity in the world frame [m/s^2]; default ``[0, 0, -9.81]``.
    description : str, optional
        Free text; default empty.
    source : str, optional
        Where the numbers come from; default empty.
    joint_coupling : numpy.ndarray or None, optional
        ``coupling`` (n, n) of the joint map ``q = coupling @ (direction * q_c)``; None
        (default) is the identity.
    joint_direction : numpy.ndarray or None, optional
        ``direction`` (n,) of +1 or -1 of the joint map; None (default) is all +1.
    targets : dict, optional
        Name -> (3,) point fixed to the tool frame [m] (e.g. tracker reflectors); default none.
    calibration : dict, optional
        Provenance of a calibrated robot (data file, method, residuals); default empty.

    Examples
    --------
    >>> import numpy as np
    >>> from plant.robot import Robot
    >>> arm = Robot("one_link", theta_offset=np.zeros(1), d=np.zeros(1), a=np.array([0.5]),
    ...             alpha=np.zeros(1), beta=np.zeros(1), joint_min=np.array([-np.pi]),
    ...             joint_max=np.array([np.pi]))
    >>> arm.n, arm.has_dynamics, arm.kinematic_parameters().shape
    (1, False, (17,))
    >>> arm.in_limits([1.0]), arm.in_limits([4.0])
    (True, False)
    """

    name: str
    theta_offset: np.ndarray
    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    joint_min: np.ndarray
    joint_max: np.ndarray

    @property
    def n(self) -> int:
        """Number of joints (the length of ``a``)."""
        return len(self.a)

    @property
    def structure(self) -> ChainStructure:
        """The DH structure of ``n`` revolute joints (:func:`plant.structure.dh_structure`)."""
        return dh_structure(self.n)

    def kinematic_parameters(self) -> np.ndarray:
        """Packed ``[per joint (theta_offset, d, a, alpha, beta); base xyz-rpy; tool xyz-rpy]``.

        Returns
        -------
        numpy.ndarray
            The ``5 n + 12`` parameters [m, rad] that :mod:`plant.kinematics` takes as ``p_kin``
            (names: :func:`kinematic_parameter_names`).
        """
        joints = np.stack([self.theta_offset, self.d, self.a, self.alpha, self.beta], axis=1)
        return np.concatenate(
            [joints.ravel(), frame_to_vector(self.base), frame_to_vector(self.tool)]
        )

    def with_kinematic_parameters(self, p_kin: np.ndarray, name: str | None = None) -> Robot:
        """A copy with the kinematic parameters replaced by the packed vector ``p_kin``.

        Parameters
        ----------
        p_kin : numpy.ndarray
            Packed kinematic parameters [m, rad] as :meth:`kinematic_parameters` returns them,
            ``5 n + 12`` entries.
        name : str or None, optional
            Name of the copy; None (default) keeps this robot's name.

        Returns
        -------
        Robot
            Joints, base and tool from ``p_kin``; limits, dynamics and joint map unchanged.

        Raises
        ------
        ValueError
            When ``p_kin`` does not have ``5 n + 12`` entries.
        """
        n = self.n
        p_kin = np.asarray(p_kin, dtype=float).ravel()
        if p_kin.size != n_kinematic_parameters(n):
            raise ValueError(
                f"robot {self.name!r}: kinematic parameter vector has {p_kin.size} entries, "
                f"expected {n_kinematic_parameters(n)} (5 per joint + 12)"
            )
        joints = p_kin[: 5 * n].reshape(n, 5)
        return replace(
            self,
            name=name or self.name,
            theta_offset=joints[:, 0].copy(),
            d=joints[:, 1].copy(),
            a=joints[:, 2].copy(),
            alpha=joints[:, 3].copy(),
            beta=joints[:, 4].copy(),
            base=vector_to_frame(p_kin[5 * n : 5 * n + 6]),
            tool=vector_to_frame(p_kin[5 * n + 6 : 5 * n + 12]),
        )
