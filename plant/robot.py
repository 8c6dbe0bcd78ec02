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

#: Entries of one joint in the packed kinematic parameter vector, in order.
JOINT_PARAMETER_NAMES = ("theta_offset", "d", "a", "alpha", "beta")
#: Entries of a frame (base or tool) in the packed vectors (rpy, R = Rz(yaw) Ry(pitch) Rx(roll)).
FRAME_PARAMETER_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def n_kinematic_parameters(n: int) -> int:
    """Length of the packed kinematic parameter vector of an ``n``-joint robot."""
    return len(JOINT_PARAMETER_NAMES) * n + 2 * len(FRAME_PARAMETER_NAMES)


def n_dynamic_parameters(n: int) -> int:
    """Length of the packed dynamic parameter vector of an ``n``-joint robot."""
    return n_kinematic_parameters(n) + n * (1 + 3 + 6 + 3) + 3


def kinematic_parameter_names(n: int) -> list[str]:
    """Names of the packed kinematic parameters: ``d2``, ``alpha3``, ``base.x``, ``tool.yaw``..."""
    names = [f"{p}{i + 1}" for i in range(n) for p in JOINT_PARAMETER_NAMES]
    names += [f"base.{p}" for p in FRAME_PARAMETER_NAMES]
    names += [f"tool.{p}" for p in FRAME_PARAMETER_NAMES]
    return names


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix ``Rz(yaw) Ry(pitch) Rx(roll)``."""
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
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2])."""
    pitch = float(np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0])))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return roll, pitch, yaw


def frame_to_vector(T: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform to ``[x, y, z, roll, pitch, yaw]``."""
    return np.concatenate([T[:3, 3], matrix_to_rpy(T[:3, :3])])


def vector_to_frame(v: np.ndarray) -> np.ndarray:
    """``[x, y, z, roll, pitch, yaw]`` to a 4x4 homogeneous transform."""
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


@dataclass(frozen=True)
class Robot:
    """A serial robot with revolute joints, SI units; see the module docstring for conventions."""

    name: str
    theta_offset: np.ndarray
    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    joint_min: np.ndarray
    joint_max: np.ndarray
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
    def n(self) -> int:
        """Number of joints."""
        return len(self.a)

    @property
    def has_joint_map(self) -> bool:
        """True when controller angles differ from model angles (coupling or directions)."""
        return self.joint_coupling is not None or self.joint_direction is not None

    def joint_map(self) -> np.ndarray:
        """``M`` (n, n) with ``q_model = M @ q_controller``: ``coupling @ diag(direction)``."""
        C = np.eye(self.n) if self.joint_coupling is None else np.asarray(self.joint_coupling)
        d = np.ones(self.n) if self.joint_direction is None else np.asarray(self.joint_direction)
        return C * d[None, :]

    def to_model_angles(self, q_controller: np.ndarray) -> np.ndarray:
        """Model (DH) angles from controller angles, ``(..., n)``."""
        return np.asarray(q_controller, dtype=float) @ self.joint_map().T

    def to_controller_angles(self, q_model: np.ndarray) -> np.ndarray:
        """Controller angles from model (DH) angles, ``(..., n)``."""
        return np.linalg.solve(self.joint_map(), np.asarray(q_model, dtype=float).T).T

    @property
    def has_dynamics(self) -> bool:
        """True when inertial parameters are present."""
        return self.mass is not None

    def kinematic_parameters(self) -> np.ndarray:
        """Packed ``[per joint (theta_offset, d, a, alpha, beta); base xyz-rpy; tool xyz-rpy]``."""
        joints = np.stack([self.theta_offset, self.d, self.a, self.alpha, self.beta], axis=1)
        return np.concatenate(
            [joints.ravel(), frame_to_vector(self.base), frame_to_vector(self.tool)]
        )

    def with_kinematic_parameters(self, p_kin: np.ndarray, name: str | None = None) -> Robot:
        """A copy with the kinematic parameters replaced by the packed vector ``p_kin``."""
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

    def dynamic_parameters(self) -> np.ndarray:
        """Packed ``[p_kin, mass(n), com(3n), inertia(6n), viscous(n), coulomb(n), armature(n),
        gravity(3)]``."""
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

    def in_limits(self, q: np.ndarray) -> bool:
        """True when every joint angle lies within its limits."""
        q = np.asarray(q)
        return bool(np.all(q >= self.joint_min) and np.all(q <= self.joint_max))

    def random_configurations(self, count: int, rng: np.random.Generator,
                              margin: float = 0.0) -> np.ndarray:
        """``count`` joint vectors drawn uniformly within the limits shrunk by ``margin`` [rad]."""
        lo = self.joint_min + margin
        hi = self.joint_max - margin
        return rng.uniform(lo, hi, size=(count, self.n))
