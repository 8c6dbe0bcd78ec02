"""A serial robot given by joint origins and axes (as a URDF gives it), in SI units.

Conventions (the URDF's own, see :mod:`plant.urdf`):

- Joint ``i`` (0-based in arrays) moves body ``i`` relative to body ``i-1`` (body ``-1`` is the
  root link) by ``T_i(q_i) = X_i exp(S_i q_i)``: ``X_i`` is the joint's fixed origin, the
  transform from the parent body's frame to the joint frame at ``q_i = 0`` (the URDF
  ``<origin xyz rpy>``, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, with fixed joints between the two
  moving joints composed in), and ``exp(S_i q_i)`` the rotation by ``q_i`` [rad] about the unit
  axis ``axes[i]`` or the translation by ``q_i`` [m] along it, in the joint frame.
- Body ``i``'s frame is joint ``i``'s frame (the URDF child link frame). Its mass, centre of mass
  ``com[i]`` and inertia ``inertia[i]`` about the COM are expressed in it; links fixed to body
  ``i`` are merged into it.
- ``base`` maps the root link's frame to the world (identity for a URDF), ``tool`` maps the last
  body's frame to the tip link's frame (the tool point).
- ``gravity`` [m/s^2] is in the world frame; default ``[0, 0, -9.81]``.

The packed kinematic parameters (:meth:`ChainRobot.kinematic_parameters`, the ``"urdf"``
layout of :mod:`plant.structure`) are ``[x, y, z, roll, pitch, yaw]`` of every origin, then of
the base and of the tool: ``6 n + 12`` entries. The joint types and axes are part of the
:attr:`ChainRobot.structure`, not of the parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from plant.robot import JointSpace, Robot, frame_to_vector, rpy_to_matrix, vector_to_frame
from plant.structure import ChainStructure


@dataclass(frozen=True)
class ChainRobot(JointSpace):
    """A serial robot of revolute and prismatic joints with origins and axes; see the module.

    Arrays of one entry per joint have shape (n,), in joint order from the root.

    Parameters
    ----------
    name : str
        The robot's name (the URDF ``<robot name>``).
    joint_names : tuple of str
        Names of the moving joints, from the root.
    joint_types : tuple of str
        ``"revolute"`` (URDF revolute and continuous) or ``"prismatic"`` per joint.
    origins : numpy.ndarray
        ``[x, y, z, roll, pitch, yaw]`` [m, rad] of each joint's fixed origin ``X_i`` in the
        parent body's frame, (n, 6).
    axes : numpy.ndarray
        Unit joint axes in the joint frames, (n, 3).
    joint_min : numpy.ndarray
        Lower joint limits [rad or m], (n,); ``-inf`` for a continuous joint.
    joint_max : numpy.ndarray
        Upper joint limits [rad or m], (n,); ``+inf`` for a continuous joint.
    link_names : tuple of str
        The root link, then the child link of each moving joint (n + 1 names).
    tip : str
        The tip link (the tool point is its frame origin).
    base : numpy.ndarray, optional
        4x4 transform from the root link's frame to the world; default identity.
    tool : numpy.ndarray, optional
        4x4 transform from the last body's frame to the tip link's frame; default identity.
    mass : numpy.ndarray or None, optional
        Body masses [kg], (n,); None for a kinematic-only robot.
    com : numpy.ndarray or None, optional
        Body centres of mass in the body frames [m], (n, 3).
    inertia : numpy.ndarray or None, optional
        Body inertia tensors about the COM, axes of the body frame [kg m^2], (n, 3, 3).
    viscous : numpy.ndarray or None, optional
        Viscous friction [N m s/rad or N s/m], (n,) (URDF ``<dynamics damping>``).
    coulomb : numpy.ndarray or None, optional
        Coulomb friction [N m or N], (n,) (URDF ``<dynamics friction>``).
    armature : numpy.ndarray or None, optional
        Reflected rotor inertias [kg m^2 or kg], (n,), added to the mass matrix diagonal.
    gravity : numpy.ndarray, optional
        Gravity in the world frame [m/s^2]; default ``[0, 0, -9.81]``.
    description : str, optional
        Free text; default empty.
    source : str, optional
        Where the numbers come from (the URDF path for a URDF); default empty.
    urdf_path : str, optional
        The URDF file the robot was read from; default empty.
    joint_coupling : numpy.ndarray or None, optional
        As :class:`plant.robot.Robot`; None (identity).
    joint_direction : numpy.ndarray or None, optional
        As :class:`plant.robot.Robot`; None (all +1).
    targets : dict, optional
        Name -> (3,) point fixed to the tool frame [m]; default none.
    calibration : dict, optional
        Provenance of a calibrated robot; default empty.

    Examples
    --------
    One revolute joint about z, 0.1 m above the root, then a 0.5 m link to the tip:

    >>> import numpy as np
    >>> from plant.chain_robot import ChainRobot
    >>> from plant.robot import vector_to_frame
    >>> arm = ChainRobot("one", ("j1",), ("revolute",), np.array([[0, 0, 0.1, 0, 0, 0.0]]),
    ...                  np.array([[0, 0, 1.0]]), np.array([-np.pi]), np.array([np.pi]),
    ...                  ("base_link", "link1"), "tip",
    ...                  tool=vector_to_frame(np.array([0.5, 0, 0, 0, 0, 0.0])))
    >>> arm.n, arm.structure.kind, arm.kinematic_parameters().shape
    (1, 'urdf', (18,))
    """

    name: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    origins: np.ndarray
    axes: np.ndarray
    joint_min: np.ndarray
    joint_max: np.ndarray
    link_names: tuple[str, ...]
    tip: str
    urdf_path: str = field(default="", kw_only=True)

    @property
    def n(self) -> int:
        """Number of moving joints."""
        return len(self.joint_types)

    @property
    def structure(self) -> ChainStructure:
        """The ``"urdf"`` :class:`plant.structure.ChainStructure`: joint types and axes."""
        axes = tuple(tuple(float(v) for v in a) for a in np.asarray(self.axes, dtype=float))
        return ChainStructure("urdf", tuple(self.joint_types), axes)

    def kinematic_parameters(self) -> np.ndarray:
        """Packed ``[origin xyz-rpy per joint; base xyz-rpy; tool xyz-rpy]``.

        Returns
        -------
        numpy.ndarray
            The ``6 n + 12`` parameters [m, rad] that :mod:`plant.kinematics` takes as ``p_kin``
            for this robot's structure.
        """
        return np.concatenate(
            [np.asarray(self.origins, dtype=float).ravel(),
             frame_to_vector(self.base), frame_to_vector(self.tool)]
        )

    def with_kinematic_parameters(self, p_kin: np.ndarray, name: str | None = None) -> ChainRobot:
        """A copy with origins, base and tool replaced by the packed vector ``p_kin``.

        Parameters
        ----------
        p_kin : numpy.ndarray
            Packed kinematic parameters as :meth:`kinematic_parameters` returns them
            (``6 n + 12`` entries) [m, rad].
        name : str or None, optional
            Name of the copy; None (default) keeps this robot's name.

        Returns
        -------
        ChainRobot
            Origins, base and tool from ``p_kin``; axes, limits and dynamics unchanged.

        Raises
        ------
        ValueError
            When ``p_kin`` does not have ``6 n + 12`` entries.
        """
        n = self.n
        p_kin = np.asarray(p_kin, dtype=float).ravel()
        if p_kin.size != 6 * n + 12:
            raise ValueError(
                f"robot {self.name!r}: kinematic parameter vector has {p_kin.size} entries, "
                f"expected {6 * n + 12} (6 per joint + 12)"
            )
        return replace(
            self,
            name=name or self.name,
            origins=p_kin[: 6 * n].reshape(n, 6).copy(),
            base=vector_to_frame(p_kin[6 * n : 6 * n + 6]),
            tool=vector_to_frame(p_kin[6 * n + 6 :]),
        )

    def origin_matrices(self) -> np.ndarray:
        """The joint origins ``X_i`` as 4x4 transforms, (n, 4, 4).

        Returns
        -------
        numpy.ndarray
            ``vector_to_frame(origins[i])`` for each joint.
        """
        return np.stack([vector_to_frame(v) for v in np.asarray(self.origins, dtype=float)])


def chain_kinematic_parameter_names(robot: ChainRobot) -> list[str]:
    """Names of the packed kinematic parameters: ``<joint>.x`` ... ``tool.yaw``.

    Parameters
    ----------
    robot : ChainRobot
        The robot (its joint names).

    Returns
    -------
    list of str
        ``6 n + 12`` names in the order of :meth:`ChainRobot.kinematic_parameters`.
    """
    keys = ("x", "y", "z", "roll", "pitch", "yaw")
    names = [f"{j}.{k}" for j in robot.joint_names for k in keys]
    return names + [f"base.{k}" for k in keys] + [f"tool.{k}" for k in keys]


def chain_robot_from_dh(robot: Robot) -> ChainRobot:
    """The same robot as a :class:`ChainRobot`: joint origins and z axes instead of DH numbers.

    ``T_i = Rz(q_i) F_i`` with ``F_i = Rz(theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    Ry(beta_i)``, so the chain ``base Rz(q_1) F_1 ... Rz(q_n) F_n tool`` has the origins
    ``X_1 = base``, ``X_i = F_{i-1}``, axes z and the tool ``F_n tool``. Body ``i``'s frame is
    the DH frame ``i-1`` turned by ``q_i``; its COM and inertia are carried there by ``F_i``.

    Parameters
    ----------
    robot : Robot
        A DH (or Hayati) robot.

    Returns
    -------
    ChainRobot
        Joints ``joint1`` .. ``jointn`` between links ``link0`` .. ``linkn``, tip ``tool``; the
        limits, friction, armature, gravity, joint map and targets of ``robot``.

    Examples
    --------
    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from plant.chain_robot import chain_robot_from_dh
    >>> from plant.kinematics import fk_function
    >>> dh = load_robot("kr5_arc")
    >>> chain = chain_robot_from_dh(dh)
    >>> q = np.array([0.1, -0.5, 0.7, 0.2, 0.9, -0.3])
    >>> T_dh = np.array(fk_function(dh)(q, dh.kinematic_parameters()))
    >>> T_chain = np.array(fk_function(chain)(q, chain.kinematic_parameters()))
    >>> bool(np.allclose(T_dh, T_chain, rtol=0, atol=1e-14))
    True
    """
    n = robot.n
    fixed = []
    for i in range(n):
        Rz = rpy_to_matrix(0.0, 0.0, robot.theta_offset[i])
        T = np.eye(4)
        T[:3, :3] = Rz @ rpy_to_matrix(robot.alpha[i], 0.0, 0.0) @ rpy_to_matrix(
            0.0, robot.beta[i], 0.0)
        T[:3, 3] = Rz @ [robot.a[i], 0.0, robot.d[i]]
        fixed.append(T)
    origins = [frame_to_vector(robot.base)] + [frame_to_vector(F) for F in fixed[:-1]]
    dynamics = {}
    if robot.has_dynamics:
        coms, inertias = [], []
        for i, F in enumerate(fixed):
            R = F[:3, :3]
            coms.append(R @ robot.com[i] + F[:3, 3])
            inertias.append(R @ robot.inertia[i] @ R.T)
        dynamics = dict(mass=robot.mass.copy(), com=np.array(coms), inertia=np.array(inertias),
                        viscous=robot.viscous.copy(), coulomb=robot.coulomb.copy(),
                        armature=robot.armature.copy())
    return ChainRobot(
        name=robot.name,
        joint_names=tuple(f"joint{i + 1}" for i in range(n)),
        joint_types=("revolute",) * n,
        origins=np.array(origins),
        axes=np.tile([0.0, 0.0, 1.0], (n, 1)),
        joint_min=robot.joint_min.copy(),
        joint_max=robot.joint_max.copy(),
        link_names=tuple(f"link{i}" for i in range(n + 1)),
        tip="tool",
        tool=fixed[-1] @ robot.tool,
        gravity=robot.gravity.copy(),
        description=robot.description,
        source=robot.source,
        joint_coupling=robot.joint_coupling,
        joint_direction=robot.joint_direction,
        targets=dict(robot.targets),
        calibration=dict(robot.calibration),
        **dynamics,
    )
