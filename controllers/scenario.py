"""The default HRI scenario of Liu et al. (2025), values from :mod:`controllers.defaults`.

A human guides the end effector of a KUKA KR5 arc along a task trajectory ``x_d(t)`` (a small
figure eight in the world y-z plane in front of the robot); the robot runs the two-loop controller
(IOIC outer loop, IK + NTSM inner loop). See ``docs/hri_scenario.md`` for the rationale of each
value. SI units throughout.

- Plant: ``kr5_arc_true`` (the robot with the injected geometric errors of the LDPSO-BT paper).
- Controllers: kinematics *calibrated* (the true kinematic parameters, as a perfect calibration
  would give them) and dynamics *perturbed*: masses and inertias ``mass_scale = 0.9`` times the
  plant's, a deliberate 10 % model error the NTSM has to absorb.
- Start posture ``q0 = [0, -1, 1, 0, 1, 0] rad`` (tool ≈ 0.70 m in front of the base, 0.33 m up,
  Jacobian singular values 0.71/0.69/0.43 m: far from singularities and limits); IK rest posture
  ``q0``.
- Task trajectory (:class:`TaskTrajectory`): ``x_d = c + w(t) [0, A sin ωt, (A/2) sin 2ωt]``,
  ``A = 0.05 m``, period 8 s, ``w`` a quintic ramp 0 → 1 over 1 s (``x_d, v_d, a_d`` continuous,
  ``v_d(0) = a_d(0) = 0``), ``c`` the initial tool position.
- Human and outer loop: :class:`controllers.ioic.IoicParameters` defaults (``K_h = 0.2 s``,
  ``K_f = 1``, ``K_c = 500 N/m``, ``Q = diag(100, 1, 0.1)``, ``R = 0.1``, ``K₀`` = impedance
  5 kg / 50 N·s/m / 200 N/m, learning window 40 × 0.1 s, ``T_s = 1 s``) for each of 3 axes; the
  simulated human has the same constants.
- Disturbance (:class:`Disturbance`): ``τ_d,i(t) = Σ_j A_i sin(ω_j t + φ_ij)``,
  ``A = [3, 3, 1.5, 0.2, 0.2, 0.05] N·m``, ``ω = 2π·[1.1, 2.7] rad/s``, fixed phases;
  ``|τ_d,i| <= 2 A_i``.
- NTSM (:func:`ntsm_gains_for_step`), ``b/a = 0.6``, ``μ = 0.01 rad``, saturation: at 10 ms
  ``λ₁ = 5 /s``, ``λ₂ = 1``, ``η = 2 rad/s²``, ``β = 10 /s``, ``δ = 0.1 rad/s`` (low enough for
  a one-step Jacobi delay); at <= 2 ms ``λ₁ = 20``, ``λ₂ = 4``, ``η = 5``, ``β = 40``,
  ``δ = 0.05``. IK: DLS damping 0.01 m, gain 20 /s, null-space gain 1 /s, rest posture ``q0``.
- Communication step ``0.01 s`` (the paper's) or ``0.001 s``; RK4 in the plant and the human
  with one substep per 2.5 ms (4 at 10 ms, 1 at 1 ms); 12 s simulated.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cache

import casadi as ca
import numpy as np

from controllers import defaults
from controllers.ik import IkParameters
from controllers.ioic import IoicParameters
from controllers.ntsm import NtsmParameters
from plant.catalog import load_robot
from plant.kinematics import position_function
from plant.robot import Robot

Q0_DEFAULT = defaults.Q0


@cache
def task_function() -> ca.Function:
    """``task(t, c(3), A, omega, T_ramp) -> (x_d, v_d, a_d)``; derivatives by CasADi.

    Returns
    -------
    casadi.Function
        Inputs ``t`` [s], ``c`` [m], ``A`` [m], ``omega`` [rad/s], ``T_ramp`` [s]; outputs
        ``x_d`` [m], ``v_d`` [m/s], ``a_d`` [m/s²] (3 each) of the figure eight of the module
        docstring. Built once.
    """
    t, c = ca.SX.sym("t"), ca.SX.sym("c", 3)
    A, omega, T_ramp = ca.SX.sym("A"), ca.SX.sym("omega"), ca.SX.sym("T_ramp")
    tau = ca.fmin(ca.fmax(t / T_ramp, 0), 1)
    w = 10 * tau**3 - 15 * tau**4 + 6 * tau**5  # quintic ramp: C² with zero ends
    x = c + w * ca.vertcat(0, A * ca.sin(omega * t), A / 2 * ca.sin(2 * omega * t))
    v = ca.jacobian(x, t)
    a = ca.jacobian(v, t)
    return ca.Function(
        "task_trajectory",
        [t, c, A, omega, T_ramp],
        [x, v, a],
        ["t", "c", "A", "omega", "T_ramp"],
        ["x_d", "v_d", "a_d"],
    )


def task_jerk_function() -> ca.Function:
    """``task_jerk(t, c(3), A, omega, T_ramp) -> j_d``: the time derivative of ``a_d`` of
    :func:`task_function` (by CasADi, from that function).

    Returns
    -------
    casadi.Function
        The inputs of :func:`task_function`; output ``j_d`` [m/s³] (3).
    """
    t, c = ca.SX.sym("t"), ca.SX.sym("c", 3)
    A, omega, T_ramp = ca.SX.sym("A"), ca.SX.sym("omega"), ca.SX.sym("T_ramp")
    _, _, a = task_function()(t, c, A, omega, T_ramp)
    return ca.Function("task_jerk", [t, c, A, omega, T_ramp], [ca.jacobian(a, t)],
                       ["t", "c", "A", "omega", "T_ramp"], ["j_d"])


@dataclass(frozen=True, eq=False)
class TaskTrajectory:
    """Figure eight ``x_d(t)`` [m] around ``center`` in the world y-z plane (module docstring).

    ``x_d = c + w(t) [0, A sin ωt, (A/2) sin 2ωt]`` with ``ω = 2π / period`` and ``w`` the quintic
    ramp from 0 to 1 over ``ramp`` seconds. Calling it at ``t`` [s] gives
    ``(x_d [m], v_d [m/s], a_d [m/s²])``.

    Parameters
    ----------
    center : numpy.ndarray
        ``c``, the centre of the figure [m], world frame, (3,).
    amplitude : float, optional
        ``A`` [m] (default 0.05 m).
    period : float, optional
        Period [s], > 0 (default 8 s).
    ramp : float, optional
        Duration of the ramp-in [s], > 0 (default 1 s).

    Raises
    ------
    ValueError
        When ``center`` is not 3 finite values or ``period``/``ramp`` are not positive.

    Examples
    --------
    At rest on the centre at t = 0; after the ramp the closed form above:

    >>> import numpy as np
    >>> from controllers.scenario import TaskTrajectory
    >>> x_d = TaskTrajectory(center=[0.7, 0.0, 0.33])
    >>> [v.tolist() for v in x_d(0.0)]
    [[0.7, 0.0, 0.33], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    >>> w = 2 * np.pi / 8
    >>> x, v, a = x_d(3.0)
    >>> bool(np.allclose(x, [0.7, 0.05 * np.sin(3 * w), 0.33 + 0.025 * np.sin(6 * w)]))
    True
    >>> bool(np.allclose(v, [0.0, 0.05 * w * np.cos(3 * w), 0.05 * w * np.cos(6 * w)]))
    True
    """

    center: np.ndarray
    amplitude: float = defaults.TRAJECTORY["amplitude"]
    period: float = defaults.TRAJECTORY["period"]
    ramp: float = defaults.TRAJECTORY["ramp"]

    def __post_init__(self) -> None:
        c = np.array(self.center, dtype=float).ravel()
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"task trajectory center must be 3 finite values in m, got {c}")
        object.__setattr__(self, "center", c)
        for name in ("period", "ramp"):
            if not getattr(self, name) > 0:
                raise ValueError(f"task trajectory {name} must be > 0 s, got {getattr(self, name)}")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x_d [m], v_d [m/s], a_d [m/s²])`` at time ``t`` [s].

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        tuple of numpy.ndarray
            Position [m], velocity [m/s], acceleration [m/s²], (3,) each, world frame.
        """
        out = task_function()(
            t, self.center, self.amplitude, 2 * np.pi / self.period, self.ramp
        )
        return tuple(np.asarray(o).ravel() for o in out)


@dataclass(frozen=True, eq=False)
class Disturbance:
    """Bounded joint disturbance ``τ_d,i(t) = Σ_j A_i sin(ω_j t + φ_ij)`` [N·m].

    Calling it at ``t`` [s] gives ``τ_d(t)`` per joint [N·m]. The phases ``φ_ij`` [rad] (attribute
    ``phases``, shape (n, number of frequencies)) are drawn uniformly in [0, 2π) from ``seed``.

    Parameters
    ----------
    amplitude : numpy.ndarray
        ``A_i`` per joint [N·m], (n,).
    omega : numpy.ndarray, optional
        Angular frequencies ``ω_j`` [rad/s] (default ``2π·[1.1, 2.7]``).
    seed : int, optional
        Seed of the phases (default 2).

    Examples
    --------
    >>> import numpy as np
    >>> from controllers.scenario import Disturbance
    >>> tau_d = Disturbance(amplitude=[3.0, 1.5])
    >>> tau_d.bound.tolist()  # two frequencies: 2 A_i
    [6.0, 3.0]
    >>> bool(np.all([np.abs(tau_d(t)) <= tau_d.bound for t in np.arange(0.0, 10.0, 0.01)]))
    True
    """

    amplitude: np.ndarray
    omega: np.ndarray = field(
        default_factory=lambda: 2 * np.pi * np.array(defaults.DISTURBANCE["frequency"])
    )
    seed: int = defaults.DISTURBANCE["seed"]
    phases: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", np.asarray(self.amplitude, dtype=float).ravel())
        object.__setattr__(self, "omega", np.asarray(self.omega, dtype=float).ravel())
        rng = np.random.default_rng(self.seed)
        phases = rng.uniform(0, 2 * np.pi, (self.amplitude.size, self.omega.size))
        object.__setattr__(self, "phases", phases)

    @property
    def bound(self) -> np.ndarray:
        """``|τ_d,i| <= bound_i`` [N·m]."""
        return self.amplitude * self.omega.size

    def __call__(self, t: float) -> np.ndarray:
        return self.amplitude * np.sin(self.omega * t + self.phases).sum(axis=1)


def perturbed_dynamics(robot: Robot, mass_scale: float, name: str | None = None) -> Robot:
    """``robot`` with masses and inertias scaled by ``mass_scale`` (a deliberate model error).

    Parameters
    ----------
    robot : Robot
        A robot with dynamics.
    mass_scale : float
        Factor on every mass and inertia, > 0 (centres of mass, friction, armature unchanged).
    name : str or None, optional
        Name of the copy; None (default) is ``<name>_mass_x<mass_scale>``.

    Returns
    -------
    Robot
        The scaled copy.

    Raises
    ------
    ValueError
        When ``mass_scale`` is not positive.
    """
    if not mass_scale > 0:
        raise ValueError(f"mass_scale must be > 0, got {mass_scale}")
    return replace(
        robot,
        name=name or f"{robot.name}_mass_x{mass_scale:g}",
        mass=robot.mass * mass_scale,
        inertia=robot.inertia * mass_scale,
    )


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything the HRI simulation needs; build the default with :func:`default_scenario`.

    Parameters
    ----------
    plant_robot : Robot
        The simulated robot.
    controller_robot : Robot
        The controllers' model of it (same joint count).
    q0 : numpy.ndarray
        Start posture [rad], (n,).
    trajectory : TaskTrajectory
        The task trajectory ``x_d(t)`` the human intends.
    disturbance : Disturbance
        Joint disturbance of the plant (one amplitude per joint).
    ioic : IoicParameters
        Outer loop and simulated human (its axes' nominal constants).
    ntsm : NtsmParameters
        Inner-loop gains.
    ik : IkParameters
        Inverse-kinematics settings.
    step : float, optional
        Communication step [s], > 0 (default 0.01 s).
    stop_time : float, optional
        Simulated time [s] (default 12 s).
    plant_substeps : int, optional
        RK4 substeps of the plant per step (default 4).
    human_substeps : int, optional
        RK4 substeps of the human per step (default 4).

    Raises
    ------
    ValueError
        When ``step`` is not positive, the robots differ in joint count, or the disturbance
        does not have one amplitude per joint.
    """

    plant_robot: Robot
    controller_robot: Robot
    q0: np.ndarray
    trajectory: TaskTrajectory
    disturbance: Disturbance
    ioic: IoicParameters
    ntsm: NtsmParameters
    ik: IkParameters
    step: float = 0.01
    stop_time: float = 12.0
    plant_substeps: int = 4
    human_substeps: int = 4

    def __post_init__(self) -> None:
        if not self.step > 0:
            raise ValueError(f"scenario step must be > 0 s, got {self.step}")
        if self.controller_robot.n != self.plant_robot.n:
            raise ValueError("scenario: controller and plant robots have different joint counts")
        if self.disturbance.amplitude.size != self.plant_robot.n:
            raise ValueError(
                f"scenario: disturbance has {self.disturbance.amplitude.size} amplitudes, the "
                f"robot has {self.plant_robot.n} joints"
            )

    @property
    def human_constants(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(K_h [s], K_f [-], K_c [N/m])`` per axis of the simulated human, (n_axes,) each."""
        ax = self.ioic.axes
        return (
            np.array([a.K_h for a in ax]),
            np.array([a.K_f for a in ax]),
            np.array([a.K_c for a in ax]),
        )


def ntsm_gains_for_step(step: float) -> NtsmParameters:
    """NTSM gains of the 6-joint arm for the communication step.

    Soft for 10 ms (a one-step Jacobi delay must stay stable), stiff for steps of 2 ms and below
    (tighter tracking); values in :mod:`controllers.defaults` (``NTSM``, ``NTSM_FINE``).

    Parameters
    ----------
    step : float
        Communication step [s].

    Returns
    -------
    NtsmParameters
        The gains for 6 joints.
    """
    return NtsmParameters.for_step(6, step)


def default_scenario(
    step: float = defaults.STEP, stop_time: float = defaults.STOP_TIME, **overrides
) -> Scenario:
    """The documented default HRI scenario (module docstring) at communication step ``step``.

    Parameters
    ----------
    step : float, optional
        Communication step [s] (default 0.01 s, the paper's); it sets the RK4 substeps and the
        NTSM gains.
    stop_time : float, optional
        Simulated time [s] (default 12 s).
    **overrides
        Fields of :class:`Scenario` to replace (e.g. ``disturbance=...``).

    Returns
    -------
    Scenario
        The scenario; the trajectory is centred on the tool position at ``q0``.

    Raises
    ------
    ValueError
        When an override makes an inconsistent :class:`Scenario`.
    TypeError
        When an override is not a field of :class:`Scenario`.

    Examples
    --------
    >>> import numpy as np
    >>> from controllers.scenario import default_scenario
    >>> scenario = default_scenario(step=0.001)
    >>> scenario.plant_robot.name, scenario.plant_substeps, float(scenario.ntsm.lambda1[0])
    ('kr5_arc_true', 1, 20.0)
    >>> float(scenario.controller_robot.mass[0] / scenario.plant_robot.mass[0])
    0.9
    >>> scenario.trajectory.center.round(2).tolist()  # tool 0.70 m ahead, 0.33 m up
    [0.7, -0.01, 0.33]
    """
    plant_robot = load_robot(defaults.PLANT_ROBOT)
    controller_robot = perturbed_dynamics(
        plant_robot, defaults.MASS_SCALE, name=f"kr5_arc_calibrated_mass_x{defaults.MASS_SCALE:g}"
    )
    q0 = np.array(Q0_DEFAULT)
    x0 = np.asarray(position_function(6)(q0, plant_robot.kinematic_parameters())).ravel()
    substeps = defaults.substeps_for_step(step)
    values = dict(
        plant_robot=plant_robot,
        controller_robot=controller_robot,
        q0=q0,
        trajectory=TaskTrajectory(center=x0),
        disturbance=Disturbance(amplitude=np.array(defaults.DISTURBANCE["amplitude"])),
        ioic=IoicParameters.default(defaults.N_AXES),
        ntsm=ntsm_gains_for_step(step),
        ik=IkParameters(q_rest=q0),
        step=step,
        stop_time=stop_time,
        plant_substeps=substeps,
        human_substeps=substeps,
    )
    values.update(overrides)
    return Scenario(**values)
