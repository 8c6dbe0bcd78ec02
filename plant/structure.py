"""The structure of a serial chain: how its kinematic parameters are laid out, joint by joint.

Every robot reaches the equations of :mod:`plant.chain` through one hashable
:class:`ChainStructure`, which says how the packed kinematic parameter vector ``p_kin`` becomes
the chain's joint transforms:

- ``"dh"`` (:class:`plant.robot.Robot`, the catalog files): five parameters per revolute joint,
  ``T_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)``; ``5 n + 12`` in all.
- ``"urdf"`` (:class:`plant.chain_robot.ChainRobot`, read from URDF files): six per joint, the
  joint's fixed origin ``[x, y, z, roll, pitch, yaw]`` in the parent body's frame, then the
  joint motion ``exp(S_i q_i)`` about or along the joint axis (a constant of the structure, in
  the joint frame); ``T_i = Trans(x, y, z) Rz(yaw) Ry(pitch) Rx(roll) exp(S_i q_i)``;
  ``6 n + 12`` in all.

Both end with the base and the tool frames (six each, ``[x, y, z, roll, pitch, yaw]``). The
packed dynamic parameter vector ``p_dyn`` is, for both, ``p_kin`` followed by ``13 n + 3``
inertial entries (see :meth:`plant.robot.Robot.dynamic_parameters`).

Builders of CasADi functions (:func:`plant.kinematics.fk_function`,
:func:`plant.dynamics.dynamics_functions`, :func:`plant.plant_model.plant_step_function`...)
take a *structure spec*: a joint count ``n`` (the ``n``-joint DH structure, as before), a
:class:`ChainStructure`, or a robot (its ``structure``); :func:`as_structure` resolves it.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

#: Joint types of a chain: a rotation about the axis or a translation along it.
JOINT_TYPES = ("revolute", "prismatic")
#: Parametrisations of the joint transforms (see the module docstring).
KINDS = ("dh", "urdf")
#: Inertial entries per joint in ``p_dyn`` (mass 1, COM 3, inertia 6, viscous, Coulomb,
#: armature), and the gravity entries at the end.
DYNAMIC_ENTRIES_PER_JOINT = 13
GRAVITY_ENTRIES = 3


@dataclass(frozen=True)
class ChainStructure:
    """The hashable layout of a serial chain: parametrisation, joint types and (URDF) axes.

    Parameters
    ----------
    kind : str
        ``"dh"`` or ``"urdf"`` (module docstring).
    joint_types : tuple of str
        ``"revolute"`` or ``"prismatic"`` per joint, from the base; ``"dh"`` chains are all
        revolute.
    axes : tuple of tuple of float, optional
        ``"urdf"`` only: the unit joint axis of each joint in its joint frame (the URDF
        ``<axis xyz>``); empty for ``"dh"`` (the axis is z of frame ``i-1``).

    Examples
    --------
    >>> from plant.structure import ChainStructure, as_structure
    >>> as_structure(6) == ChainStructure("dh", ("revolute",) * 6)
    True
    >>> s = ChainStructure("urdf", ("revolute", "prismatic"), ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)))
    >>> s.n, s.n_kinematic_parameters, s.n_dynamic_parameters
    (2, 24, 53)
    """

    kind: str
    joint_types: tuple[str, ...]
    axes: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"chain structure: kind {self.kind!r}, expected one of {KINDS}")
        bad = [t for t in self.joint_types if t not in JOINT_TYPES]
        if bad:
            raise ValueError(f"chain structure: joint types {bad}, expected {JOINT_TYPES}")
        if not self.joint_types:
            raise ValueError("chain structure: a chain needs at least one joint")
        if self.kind == "dh" and set(self.joint_types) != {"revolute"}:
            raise ValueError("chain structure: DH chains have revolute joints only")
        if self.kind == "urdf" and len(self.axes) != len(self.joint_types):
            raise ValueError(
                f"chain structure: {len(self.axes)} axes for {len(self.joint_types)} joints"
            )

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_types)

    @property
    def parameters_per_joint(self) -> int:
        """Kinematic parameters per joint: 5 (``"dh"``) or 6 (``"urdf"``)."""
        return 5 if self.kind == "dh" else 6

    @property
    def n_kinematic_parameters(self) -> int:
        """Length of ``p_kin``: per joint entries, then 6 for the base and 6 for the tool."""
        return self.parameters_per_joint * self.n + 12

    @property
    def n_dynamic_parameters(self) -> int:
        """Length of ``p_dyn``: ``p_kin`` then ``13 n + 3`` inertial entries."""
        return self.n_kinematic_parameters + DYNAMIC_ENTRIES_PER_JOINT * self.n + GRAVITY_ENTRIES

    def is_prismatic(self, i: int) -> bool:
        """True when joint ``i`` (0-based) is prismatic.

        Parameters
        ----------
        i : int
            Joint index from the base, 0-based.

        Returns
        -------
        bool
            Whether joint ``i`` translates along its axis.
        """
        return self.joint_types[i] == "prismatic"


def dh_structure(n: int) -> ChainStructure:
    """The structure of an ``n``-joint DH (or Hayati) robot of the catalog.

    Parameters
    ----------
    n : int
        Number of joints (at least 1).

    Returns
    -------
    ChainStructure
        ``ChainStructure("dh", ("revolute",) * n)``.
    """
    return ChainStructure("dh", ("revolute",) * int(n))


def as_structure(spec: Any) -> ChainStructure:
    """Resolve a structure spec: a joint count (DH), a :class:`ChainStructure` or a robot.

    Parameters
    ----------
    spec : int or ChainStructure or Robot or ChainRobot
        ``n`` for the ``n``-joint DH structure; a structure as is; any object with a
        ``structure`` attribute (:class:`plant.robot.Robot`, :class:`plant.chain_robot.ChainRobot`).

    Returns
    -------
    ChainStructure
        The structure.

    Raises
    ------
    TypeError
        When ``spec`` is none of these.
    """
    if isinstance(spec, ChainStructure):
        return spec
    if isinstance(spec, numbers.Integral) and not isinstance(spec, bool):
        return dh_structure(int(spec))
    structure = getattr(spec, "structure", None)
    if isinstance(structure, ChainStructure):
        return structure
    raise TypeError(
        f"expected a joint count, a ChainStructure or a robot, got {type(spec).__name__}"
    )
