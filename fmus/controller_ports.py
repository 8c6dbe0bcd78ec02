"""The ports of the controller FMUs, and every FMU's spec.

:mod:`fmus.ports` declares the plant-side FMUs (RobotPlant, Human, JointDisturbance) from
:mod:`plant` alone, so that the plant FMU carries no controller code; this module adds the
ImpedanceController and TrajectoryController, whose start values are the controllers' defaults
(:mod:`controllers.defaults`) and whose inputs and outputs are :mod:`controllers.signals`, and
gathers all five specs (:data:`SPECS`). The controller shells, the build and the docs import it.

``IMPEDANCE`` and ``SPECS`` start from the scenario's tool position and are computed on first
use (:func:`fmus.ports.scenario_x0`): importing this module costs no CasADi import.

Examples
--------
>>> from fmus.controller_ports import TRAJECTORY
>>> [p.name for p in TRAJECTORY.by_causality("output")]
['tau', 'q_r', 'e']
>>> TRAJECTORY.port("f_ext").scalar_names()[:2]
['f_ext[1]', 'f_ext[2]']
>>> TRAJECTORY.port("f_ext").units()
['N', 'N', 'N', 'N.m', 'N.m', 'N.m']
"""

from __future__ import annotations

from controllers import defaults
from controllers.signals import (
    IMPEDANCE_INPUTS,
    IMPEDANCE_OUTPUTS,
    TRAJECTORY_INPUTS,
    TRAJECTORY_OUTPUTS,
)
from fmus import ports
from fmus.ports import (
    PLANT_JOINTS,
    SCENARIO_Q0,
    FmuSpec,
    embedded_plant_spec,
    parameter,
    repeated,
    robot_start_posture,
    scenario_x0,
    signal_ports,
)

# --------------------------------------------------------------------------------------------
# ImpedanceController: IOIC outer loop (Liu et al. 2025, eqs. 1-10) + reference integrator; nominal
# human, cost, initial gain and exploration amplitude per task axis. Defaults: controllers.defaults.
# --------------------------------------------------------------------------------------------
_IOIC_INIT = ("K0", "x0")
_AX = defaults.N_AXES
_IO = defaults.IOIC
_EX = defaults.EXPLORATION


def _impedance_spec() -> FmuSpec:
    return FmuSpec(
        name="ImpedanceController",
        description=(
            "Iterative optimal impedance controller (IOIC, Liu et al. 2025, eqs. 1-10): learns the "
            "impedance from data by policy iteration, blends it in softly, and integrates the "
            "Cartesian reference a_r = a_d - u_e; nominal human, cost and initial gain per task "
            "axis."
        ),
        ports=(
            parameter(
                "K_h",
                "s",
                repeated(_AX, defaults.HUMAN["K_h"]),
                "Nominal human time constant per axis (checks K0, reports; > 0)",
                _AX,
            ),
            parameter(
                "K_f",
                "1",
                repeated(_AX, defaults.HUMAN["K_f"]),
                "Nominal human force gain per axis",
                _AX,
            ),
            parameter(
                "K_c",
                "N/m",
                repeated(_AX, defaults.HUMAN["K_c"]),
                "Nominal human arm stiffness per axis (> 0)",
                _AX,
            ),
            parameter(
                "Q",
                "1",
                defaults.COST_Q_DIAG * _AX,
                "Diagonal of the state weight Q on [e, de/dt, f], per axis (x, then y, then z)",
                3 * _AX,
            ),
            parameter(
                "R",
                "1",
                repeated(_AX, defaults.COST_R),
                "Input weight R on u_e per axis (> 0)",
                _AX,
            ),
            parameter(
                "K0",
                "1",
                defaults.K0 * _AX,
                "Initial stabilising gain [K_d/M_d, B_d/M_d, 1/M_d] per axis (x, then y, then "
                "z; default 5 kg, 50 N.s/m, 200 N/m)",
                3 * _AX,
            ),
            parameter("interval", "s", _IO["interval"], "Length of one learning interval"),
            parameter(
                "n_intervals",
                None,
                _IO["n_intervals"],
                "Learning intervals (>= 9, the rank condition)",
                type="Integer",
            ),
            parameter("T_s", "s", _IO["T_s"], "Duration of the soft gain blend (eq. 10)"),
            parameter(
                "tol", "1", _IO["tol"], "Relative stop criterion |dP| <= tol |P| of the iteration"
            ),
            parameter(
                "max_iter", None, _IO["max_iter"], "Maximum policy iterations", type="Integer"
            ),
            parameter(
                "iterations_per_step",
                None,
                _IO["iterations_per_step"],
                "Policy iterations per communication step",
                type="Integer",
            ),
            parameter(
                "rank_rtol",
                "1",
                _IO["rank_rtol"],
                "Relative singular-value tolerance of the rank check",
            ),
            parameter(
                "residual_tol",
                "1",
                _IO["residual_tol"],
                "Largest relative Bellman residual of a converged iteration",
            ),
            parameter(
                "cond_warn", "1", _IO["cond_warn"], "Data condition number above which to warn"
            ),
            parameter(
                "exploration_amplitude",
                "m/s2",
                repeated(_AX, _EX["amplitude"]),
                "Peak of the exploration signal v_e per axis",
                _AX,
            ),
            parameter("band_min", "rad/s", _EX["band"][0], "Lowest exploration frequency"),
            parameter("band_max", "rad/s", _EX["band"][1], "Highest exploration frequency"),
            parameter(
                "n_tones", None, _EX["n_tones"], "Exploration sinusoids per axis", type="Integer"
            ),
            parameter(
                "seed",
                None,
                _EX["seed"],
                "Seed of the exploration frequencies and phases",
                type="Integer",
            ),
            parameter(
                "x0",
                "m",
                scenario_x0(),
                "Initial Cartesian reference (the robot's initial tool position)",
                size=3,
            ),
            *signal_ports(IMPEDANCE_INPUTS, "input", PLANT_JOINTS),
            *signal_ports(
                IMPEDANCE_OUTPUTS,
                "output",
                PLANT_JOINTS,
                init={
                    **{k: ("x0",) for k in ("x_r", "v_r", "a_r")},
                    **{k: _IOIC_INIT for k in ("M_d", "B_d", "K_d", "phase", "fallback")},
                },
                variability={"phase": "discrete", "fallback": "discrete"},
            ),
        ),
    )


# --------------------------------------------------------------------------------------------
# TrajectoryController: DLS resolved-rate IK + NTSM (Liu et al. 2025, eqs. 11-26) on the
# controller's own robot model. Defaults: controllers.defaults (the 10 ms NTSM set).
# --------------------------------------------------------------------------------------------
_NT = defaults.NTSM
_IK = defaults.IK


def trajectory_spec(
    n: int = PLANT_JOINTS,
    robot: str = defaults.PLANT_ROBOT,
    q0: tuple[float, ...] = SCENARIO_Q0,
    q_rest: tuple[float, ...] = SCENARIO_Q0,
    robot_description: str = "Controller robot model: catalog name or .toml path",
) -> FmuSpec:
    """The TrajectoryController port table for an ``n``-joint robot (:data:`TRAJECTORY` for the
    catalog).

    Parameters
    ----------
    n : int, optional
        Joints: the length of ``q0``, the per-joint NTSM gains, ``ik_q_rest``, ``q``, ``qd``,
        ``tau``, ``q_r`` and ``e`` (default :data:`PLANT_JOINTS`).
    robot : str, optional
        Start value of the ``robot`` parameter (default the scenario's plant robot).
    q0 : tuple of float, optional
        Start value of ``q0`` [rad], ``n`` entries (default :data:`SCENARIO_Q0`).
    q_rest : tuple of float, optional
        Start value of ``ik_q_rest`` [rad], ``n`` entries (default :data:`SCENARIO_Q0`).
    robot_description : str, optional
        Description of the ``robot`` parameter.

    Returns
    -------
    FmuSpec
        The ports in the order of :data:`TRAJECTORY`.

    Examples
    --------
    >>> trajectory_spec(2, "planar2", (0.0, 0.5), (0.0, 0.5)).port("eta").scalar_names()
    ['eta[1]', 'eta[2]']
    """
    return FmuSpec(
        name="TrajectoryController",
        description=(
            "Inverse kinematics (damped least squares, resolved rate) from the Cartesian reference "
            "to the joint reference, then the nonsingular terminal sliding-mode torque law (NTSM, "
            "Liu et al. (2025)) on the controller's robot model."
        ),
        ports=(
            parameter("robot", None, robot, robot_description, type="String"),
            parameter(
                "mass_scale",
                "1",
                defaults.MASS_SCALE,
                "Model error: masses and inertias times this factor (> 0)",
            ),
            parameter(
                "q0",
                "rad",
                tuple(q0),
                "Initial IK state (the plant's initial joint angles)",
                size=n,
            ),
            parameter(
                "lambda1",
                "1/s",
                repeated(n, _NT["lambda1"]),
                "Sliding surface gain lambda1 (> 0)",
                size=n,
            ),
            parameter(
                "lambda2",
                "1",
                repeated(n, _NT["lambda2"]),
                "Terminal term gain lambda2 (> 0)",
                size=n,
            ),
            parameter("ratio", "1", _NT["ratio"], "Exponent b/a, 1/2 < b/a < 1"),
            parameter("mu", "rad", _NT["mu"], "Band |e| <= mu of the nonsingular extension (> 0)"),
            parameter("eta", "rad/s2", repeated(n, _NT["eta"]), "Switching gain eta (> 0)", size=n),
            parameter(
                "beta",
                "1/s",
                repeated(n, _NT["beta"]),
                "Proportional reaching gain beta (> 0)",
                size=n,
            ),
            parameter(
                "delta",
                "rad/s",
                repeated(n, _NT["delta"]),
                "Saturation boundary layer delta (> 0)",
                size=n,
            ),
            parameter(
                "switching",
                None,
                _NT["switching"],
                "Switching function: 'sat' or 'sign'",
                type="String",
            ),
            parameter("ik_damping", "m", _IK["damping"], "IK damping lambda (> 0)"),
            parameter("ik_gain", "1/s", _IK["gain"], "IK position gain (> 0)"),
            parameter(
                "ik_k_null", "1/s", _IK["k_null"], "IK null-space gain towards q_rest (>= 0)"
            ),
            parameter("ik_k_limit", "1/s", _IK["k_limit"], "IK joint-limit repulsion gain (>= 0)"),
            parameter("ik_margin", "rad", _IK["margin"], "IK joint-limit margin (>= 0)"),
            parameter("ik_q_rest", "rad", tuple(q_rest), "IK rest posture", size=n),
            parameter(
                "ik_substeps",
                None,
                _IK["substeps"],
                "IK RK4 substeps per step (>= 1)",
                type="Integer",
            ),
            *signal_ports(TRAJECTORY_INPUTS, "input", n),
            *signal_ports(
                TRAJECTORY_OUTPUTS,
                "output",
                n,
                init={"tau": ("robot", "mass_scale", "q0"), "q_r": ("q0",), "e": ("q0",)},
            ),
        ),
    )


#: The TrajectoryController of the catalog's 6-joint robots.
TRAJECTORY = trajectory_spec()


def robot_specs(robot) -> tuple[FmuSpec, FmuSpec]:
    """The RobotPlant and TrajectoryController port tables of the FMUs built for one robot.

    Sized to its ``n`` joints; the ``robot`` parameter starts at the robot's name, ``q0`` and
    ``ik_q_rest`` at :func:`fmus.ports.robot_start_posture`.

    Parameters
    ----------
    robot : plant.robot.Robot
        The robot embedded in the FMUs.

    Returns
    -------
    plant : FmuSpec
        :func:`fmus.ports.embedded_plant_spec` for the robot.
    trajectory : FmuSpec
        :func:`trajectory_spec` for the robot.
    """
    q0 = robot_start_posture(robot)
    about = f"Robot embedded in this FMU ({robot.name!r}); the Python FMU also reads a path"
    return embedded_plant_spec(robot), trajectory_spec(robot.n, robot.name, q0, q0, about)


def _specs() -> dict[str, FmuSpec]:
    side = ports.PLANT_SIDE_SPECS
    impedance = __getattr__("IMPEDANCE")  # a module's own names skip its __getattr__
    controllers = {impedance.name: impedance, TRAJECTORY.name: TRAJECTORY}
    order = (
        "Human",
        "RobotPlant",
        "ImpedanceController",
        "TrajectoryController",
        "JointDisturbance",
    )
    return {name: {**side, **controllers}[name] for name in order}


#: Names computed on first use (they need forward kinematics, hence CasADi): name -> builder.
_LAZY = {
    "IMPEDANCE": _impedance_spec,
    "SPECS": _specs,  # every FMU spec by model name (the build adds those whose models import)
}


def __getattr__(name: str) -> object:
    """Build a name of ``_LAZY`` on first use and keep it as a module attribute."""
    if name in globals():
        return globals()[name]
    try:
        build = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = build()
    globals()[name] = value
    return value
