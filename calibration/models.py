"""Kinematic error models, built on the plant's CasADi kinematics (never rewritten here).

Each model maps joint angles ``q`` (n, the *controller* angles of the measurements; the robot's
joint map turns them into model angles at the input) and an error vector ``x`` (zero = nominal
robot) to the 4x4 tool pose in the world: ``pose(q, x)``, a ``ca.Function`` composed from
:func:`plant.kinematics.fk_function` or :func:`plant.kinematics.poe_fk_function`, so ``ca.jacobian``
gives the exact identification Jacobian.

- ``dh``: standard DH errors, ``x`` = increments of the entries of the packed ``p_kin`` vector
  (``theta_offset_i, d_i, a_i, alpha_i`` per joint; base and tool frames optional). Units: m, rad.
- ``mdh``: Hayati's modified DH for nearly parallel consecutive axes (``|sin alpha_i| < 0.05``,
  joint ``i < n``; KR5 joints 2–3): ``beta_i`` is freed and ``d_i`` fixed, the rest as ``dh``.
- ``poe``: the minimal POE error model, 4 per revolute joint (2 per prismatic joint) + 6 for the
  home pose (no redundant parameters); for DH and URDF robots alike (a URDF's joint axes are its
  twists). Joint ``i`` keeps its twist as a unit axis and a point:
  ``omega_i = exp([phi_a u_i + phi_b w_i]) omega0_i`` (rotation of the nominal unit axis about
  the two directions ``u_i, w_i`` orthogonal to it), ``r_i = r0_i + s_a u_i + s_b w_i`` (the axis
  point moved in the plane orthogonal to ``omega0_i``), ``v_i = -omega_i x r_i``; the home pose is
  ``M = M0 exp([xi_home])``, ``xi_home = [rx, ry, rz, dx, dy, dz]`` (body frame). Since ``omega``
  stays exactly unit and ``v`` orthogonal to it by construction, the twists need no normalisation
  or orthogonalisation during the iterations; joint zero offsets and the base frame are absorbed.

Examples
--------
The planar two-link arm (``a = 1, 0.8`` m): at ``x = 0`` both the DH and the POE model give the
closed-form forward kinematics ``x = a1 cos q1 + a2 cos(q1 + q2)``, ``y = a1 sin q1 + a2
sin(q1 + q2)``, and an error of 10 mm on ``a1`` moves the tool by 10 mm along link 1:

>>> import numpy as np
>>> from plant.catalog import load_robot
>>> robot = load_robot("planar2")
>>> dh, poe = make_model("dh", robot), make_model("poe", robot)
>>> dh.names
['theta_offset1', 'd1', 'a1', 'alpha1', 'theta_offset2', 'd2', 'a2', 'alpha2']
>>> q = np.array([0.3, 0.5])
>>> closed_form = [np.cos(0.3) + 0.8 * np.cos(0.8), np.sin(0.3) + 0.8 * np.sin(0.8), 0.0]
>>> np.round(dh.predict(q, np.zeros(dh.nx))[0, :3, 3], 6).tolist()
[1.512702, 0.869405, 0.0]
>>> np.round(closed_form, 6).tolist()
[1.512702, 0.869405, 0.0]
>>> float(np.abs(poe.predict(q, np.zeros(poe.nx))[0, :3, 3] - closed_form).max()) < 1e-12
True
>>> x = np.zeros(dh.nx)
>>> x[dh.names.index("a1")] = 0.01
>>> moved = dh.predict(q, x)[0, :3, 3] - dh.predict(q, np.zeros(dh.nx))[0, :3, 3]
>>> np.round(moved / 0.01, 6).tolist(), np.round([np.cos(0.3), np.sin(0.3), 0.0], 6).tolist()
([0.955336, 0.29552, 0.0], [0.955336, 0.29552, 0.0])
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from plant.chain_robot import ChainRobot
from plant.kinematics import dh_to_poe, fk_function, poe_fk_function, twist_exponential
from plant.robot import Robot, kinematic_parameter_names

MODEL_KINDS = ("dh", "mdh", "poe")
_DH_JOINT_FREE = ("theta_offset", "d", "a", "alpha")
_FRAME = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass
class ErrorModel:
    """A kinematic error model: ``pose(q, x) -> T`` (4x4, world), ``x = 0`` is the nominal robot.

    Parameters
    ----------
    kind : str
        ``"dh"``, ``"mdh"``, ``"poe"`` or ``"dh+handeye"`` (:mod:`calibration.handeye`).
    robot : plant.robot.Robot
        The nominal robot.
    names : list of str
        The error parameters, in the order of ``x``.
    units : list of str
        Unit of each error parameter: ``"m"`` or ``"rad"``.
    pose : casadi.Function
        ``pose(q, x) -> T``: controller joint angles [rad] (n,) and errors (nx,) to the 4x4
        tool pose in the world [m].
    selection : numpy.ndarray or None, optional
        DH models: the (5n+12, nx) map of ``x`` to the increment of the packed ``p_kin``
        vector; ``None`` (default) for POE.
    frames : dict, optional
        Extra frames (:func:`calibration.handeye.camera_board_model`: prefixes ``left`` and
        ``right`` and the starting guesses ``w0``, ``h0``); empty (default) for base/tool.
    cache : dict, optional
        Derived results kept with the model (e.g. the structural identifiability of
        :func:`calibration.calibrate.structural_identifiability`); empty by default.
    screws : casadi.Function or None, optional
        POE models: ``screws(x) -> (twists, home)``, the space twists (6n, joint-major
        ``[omega; v]``) and the 4x4 home pose for errors ``x``; ``None`` (default) for DH.
    """

    kind: str
    robot: Robot
    names: list[str]
    units: list[str]
    pose: ca.Function
    selection: np.ndarray | None = None  # (5n+12, nx) map x -> p_kin increment (DH models)
    frames: dict = field(default_factory=dict)  # extra frames (calibration.handeye)
    cache: dict = field(default_factory=dict, repr=False, compare=False)  # derived results
    screws: ca.Function | None = None  # POE: x -> (twists, home)

    @property
    def nx(self) -> int:
        """Number of error parameters."""
        return len(self.names)

    def predict(self, q: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Poses at joint angles ``q`` for errors ``x``, in one mapped call.

        Parameters
        ----------
        q : numpy.ndarray
            Controller joint angles [rad], shape (N, n) or (n,).
        x : numpy.ndarray
            Errors, shape (nx,) (zero: the nominal robot).

        Returns
        -------
        numpy.ndarray
            Tool poses in the world, shape (N, 4, 4) [m].
        """
        q = np.atleast_2d(q)
        T = np.asarray(self.pose.map(q.shape[0])(q.T, np.asarray(x, dtype=float)))
        return T.reshape(4, q.shape[0], 4).transpose(1, 0, 2)

    @property
    def frame_prefixes(self) -> tuple[str, str]:
        """Name prefixes of the frame before the chain and the frame after it."""
        if self.frames:
            return f"{self.frames['left']}.", f"{self.frames['right']}."
        return "base.", "tool."

    def frame_names(self) -> list[str]:
        """The model's frame parameters (base/tool, or board/hand–eye).

        Returns
        -------
        list of str
            The names of :attr:`names` with a prefix of :attr:`frame_prefixes`, in order.
        """
        return [nm for nm in self.names if nm.startswith(self.frame_prefixes)]

    def p_kin(self, x: np.ndarray) -> np.ndarray:
        """The packed kinematic parameters for errors ``x`` (DH models only).

        Parameters
        ----------
        x : numpy.ndarray
            Errors, shape (nx,).

        Returns
        -------
        numpy.ndarray
            ``robot.kinematic_parameters() + selection @ x``, shape (5n+12,) [m, rad].

        Raises
        ------
        ValueError
            For a model that is not a DH parameterisation (POE).
        """
        if self.selection is None:
            raise ValueError(f"model {self.kind!r} is not a DH parameterisation")
        return self.robot.kinematic_parameters() + self.selection @ np.asarray(x, dtype=float)

    def calibrated_robot(self, x: np.ndarray, name: str | None = None) -> Robot:
        """The robot with errors ``x`` applied (DH models; POE goes through a fit).

        Parameters
        ----------
        x : numpy.ndarray
            Errors, shape (nx,).
        name : str or None, optional
            Name of the new robot (default ``None``: the robot's own).

        Returns
        -------
        plant.robot.Robot
            The robot with the kinematic parameters :meth:`p_kin` ``(x)``.

        Raises
        ------
        ValueError
            For a model that is not a DH parameterisation (POE: see
            :func:`calibration.calibrate.robot_from_poe`).
        """
        return self.robot.with_kinematic_parameters(self.p_kin(x), name=name)


def model_angles(robot: Robot, q: ca.SX) -> ca.SX:
    """The robot's joint map applied to controller angles ``q`` (identity: ``q`` itself).

    Parameters
    ----------
    robot : plant.robot.Robot
        The robot (its ``[joint_map]``, if any).
    q : casadi.SX
        Controller joint angles [rad], (n,).

    Returns
    -------
    casadi.SX
        Model joint angles [rad]: ``joint_map @ q``, or ``q`` itself without a joint map.
    """
    return ca.DM(robot.joint_map()) @ q if robot.has_joint_map else q


def parallel_pairs(robot: Robot, tol: float = 0.05) -> list[int]:
    """Joints nearly parallel to the next, where Hayati's ``beta`` replaces ``d``.

    Parameters
    ----------
    robot : plant.robot.Robot
        The nominal robot.
    tol : float, optional
        Bound on ``|sin alpha_i|`` (default 0.05, about 2.9 degrees).

    Returns
    -------
    list of int
        0-based joints ``i < n - 1`` with ``|sin alpha_i| < tol`` (KR5 arc: ``[1]``, joints
        2–3).
    """
    return [i for i in range(robot.n - 1) if abs(np.sin(robot.alpha[i])) < tol]


def dh_model(
    robot: Robot,
    base: bool = False,
    tool: bool = False,
    hayati: bool = False,
    pairs: list[int] | None = None,
    free: list[str] | None = None,
) -> ErrorModel:
    """Standard DH (``hayati=False``) or Hayati modified DH error model of ``robot``.

    Parameters
    ----------
    robot : plant.robot.Robot
        The nominal robot.
    base, tool : bool, optional
        Also free the six base / tool frame parameters ``base.x .. base.yaw`` (default False).
    hayati : bool, optional
        Free ``beta_i`` instead of ``d_i`` on the nearly parallel joints (default False).
    pairs : list of int or None, optional
        0-based joints that get ``beta`` with ``hayati`` (default ``None``:
        :func:`parallel_pairs`).
    free : list of str or None, optional
        Overrides the choice with any names of :func:`plant.robot.kinematic_parameter_names`
        (default ``None``: ``theta_offset, d, a, alpha`` per joint, plus the frames asked for).

    Returns
    -------
    ErrorModel
        Kind ``"mdh"`` with ``hayati``, else ``"dh"``; units ``m`` and ``rad``.

    Raises
    ------
    ValueError
        When ``free`` names an unknown kinematic parameter.
    """
    n = robot.n
    all_names = kinematic_parameter_names(n)
    hayati_joints = (parallel_pairs(robot) if pairs is None else pairs) if hayati else []
    if free is None:
        free = []
        for i in range(n):
            for p in _DH_JOINT_FREE:
                if p == "d" and i in hayati_joints:
                    free.append(f"beta{i + 1}")
                else:
                    free.append(f"{p}{i + 1}")
        if base:
            free += [f"base.{p}" for p in _FRAME]
        if tool:
            free += [f"tool.{p}" for p in _FRAME]
    unknown = [f for f in free if f not in all_names]
    if unknown:
        raise ValueError(f"unknown kinematic parameter(s) {unknown}; expected some of {all_names}")
    S = np.zeros((len(all_names), len(free)))
    for k, name in enumerate(free):
        S[all_names.index(name), k] = 1.0
    units = [
        "rad" if any(a in nm for a in ("theta", "alpha", "beta", "roll", "pitch", "yaw")) else "m"
        for nm in free
    ]
    q = ca.SX.sym("q", n)
    x = ca.SX.sym("x", len(free))
    p = ca.DM(robot.kinematic_parameters()) + ca.DM(S) @ x
    T = fk_function(n)(model_angles(robot, q), p)
    pose = ca.Function("pose", [q, x], [T], ["q", "x"], ["T"])
    return ErrorModel("mdh" if hayati else "dh", robot, free, units, pose, S)


def _orthonormal_pair(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = w / np.linalg.norm(w)
    helper = np.eye(3)[int(np.argmin(np.abs(w)))]
    u = np.cross(w, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(w, u)


def joint_kinds(robot: Robot | ChainRobot) -> list[str]:
    """``"revolute"`` or ``"prismatic"`` per joint (a DH robot's joints are all revolute).

    Parameters
    ----------
    robot : plant.robot.Robot or plant.chain_robot.ChainRobot
        The robot.

    Returns
    -------
    list of str
        One entry per joint, from the base.
    """
    return list(getattr(robot, "joint_types", ("revolute",) * robot.n))


def poe_model(robot: Robot | ChainRobot) -> ErrorModel:
    """The minimal POE error model (4 per revolute joint, 2 per prismatic joint, + 6) around
    ``robot``'s nominal twists.

    A prismatic joint's twist ``[0; d]`` has only a direction: ``d = exp([a u + b w]) d0``
    (``u, w`` orthogonal to ``d0``); where it slides from is absorbed by the next joints and
    the home pose.

    Parameters
    ----------
    robot : plant.robot.Robot or plant.chain_robot.ChainRobot
        The nominal robot; its twists from :func:`plant.kinematics.dh_to_poe` (for a URDF
        robot, its joint axes carried to the world at ``q = 0``).

    Returns
    -------
    ErrorModel
        Kind ``"poe"``, names ``omega<i>.a, omega<i>.b, axis<i>.a, axis<i>.b`` per revolute
        joint [rad, rad, m, m], ``direction<i>.a, direction<i>.b`` per prismatic joint [rad]
        and ``home.rx .. home.dz`` [rad, m]; no ``selection``; ``screws(x) -> (twists, home)``
        gives the calibrated twists (6n, joint-major) and the home pose (4x4).
    """
    n = robot.n
    twists0, home0 = dh_to_poe(robot)
    kinds = joint_kinds(robot)
    names, units = [], []
    for i, kind in enumerate(kinds):
        if kind == "prismatic":
            names += [f"direction{i + 1}.a", f"direction{i + 1}.b"]
            units += ["rad", "rad"]
        else:
            names += [f"omega{i + 1}.a", f"omega{i + 1}.b", f"axis{i + 1}.a", f"axis{i + 1}.b"]
            units += ["rad", "rad", "m", "m"]
    names += ["home.rx", "home.ry", "home.rz", "home.dx", "home.dy", "home.dz"]
    units += ["rad"] * 3 + ["m"] * 3
    q = ca.SX.sym("q", n)
    x = ca.SX.sym("x", len(names))
    twists = []
    k = 0  # first entry of joint i in x
    for i, kind in enumerate(kinds):
        prismatic = kind == "prismatic"
        w0 = twists0[i, 3:] if prismatic else twists0[i, :3]
        w0 = w0 / np.linalg.norm(w0)
        u, w = _orthonormal_pair(w0)
        xi = x[k : k + (2 if prismatic else 4)]
        rot = twist_exponential(ca.vertcat(xi[0] * u + xi[1] * w, ca.DM.zeros(3)), 1.0)[0:3, 0:3]
        direction = rot @ ca.DM(w0)
        if prismatic:
            twists.append(ca.vertcat(ca.DM.zeros(3), direction))
        else:
            r0 = np.cross(w0, twists0[i, 3:])  # point on the axis closest to the origin
            r = ca.DM(r0) + xi[2] * u + xi[3] * w
            twists.append(ca.vertcat(direction, -ca.cross(direction, r)))
        k += xi.numel()
    dM = twist_exponential(x[k : k + 6], 1.0)
    M = ca.DM(home0) @ dM
    T = poe_fk_function(n)(model_angles(robot, q), ca.vertcat(*twists), ca.reshape(M, 16, 1))
    pose = ca.Function("pose", [q, x], [T], ["q", "x"], ["T"])
    screws = ca.Function("screws", [x], [ca.vertcat(*twists), M], ["x"], ["twists", "home"])
    return ErrorModel("poe", robot, names, units, pose, None, screws=screws)


def make_model(kind: str, robot: Robot, base: bool = False, tool: bool = False) -> ErrorModel:
    """Error model by name: ``dh``, ``mdh`` (Hayati) or ``poe`` (minimal POE).

    Parameters
    ----------
    kind : str
        One of :data:`MODEL_KINDS`.
    robot : plant.robot.Robot
        The nominal robot.
    base, tool : bool, optional
        Free the base / tool frame (DH models; ignored by ``poe``, which absorbs them;
        default False).

    Returns
    -------
    ErrorModel
        The model.

    Raises
    ------
    ValueError
        For an unknown ``kind``.
    """
    if kind == "dh":
        return dh_model(robot, base=base, tool=tool)
    if kind == "mdh":
        return dh_model(robot, base=base, tool=tool, hayati=True)
    if kind == "poe":
        return poe_model(robot)
    raise ValueError(f"unknown error model {kind!r}, expected one of {', '.join(MODEL_KINDS)}")
