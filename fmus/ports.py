"""FMU ports declared once, as data.

Every FMU's interface is one :class:`FmuSpec`: a tuple of :class:`Port` rows (name, causality,
variability, unit, start, description, initial, vector length, direct-feedthrough dependencies).
The shell (:mod:`fmus.shell`) registers its FMI variables from it, the build
(:mod:`fmus.build`) writes units, ``<Outputs>`` and ``<InitialUnknowns>`` from it, the doc pages
(:mod:`fmus.docs`) are generated from it and the tests read it.

Conventions:

- A vector port of length ``m`` becomes the FMI structured names ``name[1]`` .. ``name[m]``
  (1-based, as FMI's structured naming convention says); a scalar port keeps its plain name.
- Units are FMI unit names (``rad``, ``rad/s``, ``N.m``, ``m``, ``N``, ``s``, ``N/m``, ``1``),
  each declared in :data:`UNITS` with its SI base-unit exponents so that the
  ``<UnitDefinitions>`` written by the build are complete.
- ``depends_on`` of an output lists the input ports that feed it *directly* within one
  communication point (direct feedthrough); ``()`` means the output only changes in ``doStep``.
  ``init_depends_on`` lists the parameters an output's initial value is computed from.

The inputs and outputs of the FMUs that wrap a step-wise block are not written here: they are
the block's own signal tables (:mod:`plant.signals`, :mod:`controllers.signals`: name, size,
unit, description), turned into rows by :func:`signal_ports`, which adds only what is FMI's
(causality, variability, start values, initial dependencies). This module declares the FMU
parameters and the FMI-only extras (the plant's ``R_ee``).

``SCENARIO_X0`` (the tool position at ``SCENARIO_Q0``) and the two specs that start from it
(``HUMAN``, ``IMPEDANCE``, and ``SPECS``) are computed on first use, by forward kinematics of
the scenario robot (:func:`scenario_x0`): importing this module costs no CasADi import.

Examples
--------
>>> from fmus.ports import TRAJECTORY
>>> [p.name for p in TRAJECTORY.by_causality("output")]
['tau', 'q_r', 'e']
>>> TRAJECTORY.port("f_ext").scalar_names()[:2]
['f_ext[1]', 'f_ext[2]']
>>> TRAJECTORY.port("f_ext").units()
['N', 'N', 'N', 'N.m', 'N.m', 'N.m']
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

from controllers import defaults
from controllers.signals import (
    IMPEDANCE_INPUTS,
    IMPEDANCE_OUTPUTS,
    TRAJECTORY_INPUTS,
    TRAJECTORY_OUTPUTS,
)
from plant.signals import (
    DISTURBANCE_OUTPUTS,
    HUMAN_INPUTS,
    HUMAN_OUTPUTS,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    Signal,
)

#: FMI unit name -> SI base-unit exponents (kg, m, s, A, K, mol, cd, rad).
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "s": {"s": 1},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "kg": {"kg": 1},
    "1/s": {"s": -1},
    "rad/s2": {"rad": 1, "s": -2},
}

CAUSALITIES = ("parameter", "input", "output", "local")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
TYPES = ("Real", "Integer", "Boolean", "String")


@dataclass(frozen=True)
class Port:
    """One FMU port (a scalar, or a vector expanded to ``name[1]..name[size]``).

    Parameters
    ----------
    name : str
        Port name (the FMI name of a scalar, the base of a vector's structured names).
    causality : str
        One of :data:`CAUSALITIES`.
    variability : str
        One of :data:`VARIABILITIES`.
    unit : str or tuple of str or None
        FMI unit name (declared in :data:`UNITS`) of every element, one per element, or None.
    start : object
        A float/int/bool/str for a scalar, or a tuple of ``size`` values for a vector (a single
        value is repeated). Outputs have no start (None; ``initial="calculated"``).
    description : str
        What the port is, with frame and convention.
    size : int or None, optional
        Vector length (>= 1); None (default) for a scalar.
    type : str, optional
        FMI type, one of :data:`TYPES` (default ``"Real"``).
    initial : str or None, optional
        FMI ``initial`` attribute (``"exact"`` for parameters); None leaves FMI's default.
    depends_on : tuple of str, optional
        Inputs that feed this output directly within one communication point; default none.
    init_depends_on : tuple of str, optional
        Parameters (or inputs) this output's initial value is computed from; default none.

    Raises
    ------
    ValueError
        When a causality, variability, type or unit is unknown, the unit or start tuple has the
        wrong length, ``size < 1``, or an output has a start value.

    Examples
    --------
    >>> Port("q", "output", "continuous", "rad", None, "Joint angles", size=2).scalar_names()
    ['q[1]', 'q[2]']
    """

    name: str
    causality: str
    variability: str
    unit: str | tuple[str, ...] | None
    start: object
    description: str
    size: int | None = None
    type: str = "Real"
    initial: str | None = None
    depends_on: tuple[str, ...] = ()
    init_depends_on: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        where = f"port {self.name!r}"
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{where}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.variability not in VARIABILITIES:
            raise ValueError(f"{where}: variability {self.variability!r} not in {VARIABILITIES}")
        if self.type not in TYPES:
            raise ValueError(f"{where}: type {self.type!r} not in {TYPES}")
        units = self.unit if isinstance(self.unit, tuple) else (self.unit,)
        for unit in units:
            if unit is not None and unit not in UNITS:
                raise ValueError(f"{where}: unit {unit!r} is not declared in fmus.ports.UNITS")
        if isinstance(self.unit, tuple) and len(self.unit) != (self.size or 1):
            raise ValueError(f"{where}: {len(self.unit)} units given, expected {self.size or 1}")
        if self.size is not None and self.size < 1:
            raise ValueError(f"{where}: size must be >= 1, got {self.size}")
        if self.causality == "output" and self.start is not None:
            raise ValueError(f"{where}: outputs are calculated and take no start value")
        if isinstance(self.start, tuple) and len(self.start) != (self.size or 1):
            raise ValueError(
                f"{where}: start has {len(self.start)} values, expected {self.size or 1}"
            )

    @property
    def length(self) -> int:
        """Number of FMI scalar variables of this port (1 for a scalar, else ``size``)."""
        return 1 if self.size is None else self.size

    def scalar_names(self) -> list[str]:
        """The FMI variable names of this port.

        Returns
        -------
        names : list of str
            ``[name]`` or ``[name[1], ..., name[size]]``.
        """
        if self.size is None:
            return [self.name]
        return [f"{self.name}[{i + 1}]" for i in range(self.size)]

    def units(self) -> list[str | None]:
        """The unit of each scalar (a tuple ``unit`` gives one per element).

        Returns
        -------
        units : list of str or None
            One FMI unit name (or None) per scalar variable.
        """
        if isinstance(self.unit, tuple):
            return list(self.unit)
        return [self.unit] * self.length

    def start_values(self) -> list:
        """The start value of each scalar.

        Returns
        -------
        starts : list
            One value per scalar variable (``None`` for outputs).
        """
        if isinstance(self.start, tuple):
            return list(self.start)
        return [self.start] * self.length


@dataclass(frozen=True)
class FmuSpec:
    """The whole interface of one FMU: its model name, a description and its ports.

    Parameters
    ----------
    name : str
        FMI model name.
    description : str
        The model's description (``modelDescription.xml`` and the doc page).
    ports : tuple of Port
        Every port, in value-reference order.
    log_categories : dict of str to str, optional
        FMI log category -> its description; default none.

    Raises
    ------
    ValueError
        When two ports share a name, or a ``depends_on`` / ``init_depends_on`` entry names no
        input / parameter.

    Examples
    --------
    >>> spec = FmuSpec("Gain", "y = 2 u", (
    ...     Port("u", "input", "continuous", "1", 0.0, "Input"),
    ...     Port("y", "output", "continuous", "1", None, "Output", depends_on=("u",)),
    ... ))
    >>> [p.name for p in spec.by_causality("output")]
    ['y']
    """

    name: str
    description: str
    ports: tuple[Port, ...]
    log_categories: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [p.name for p in self.ports]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"FMU {self.name}: duplicate port names {sorted(dup)}")
        for p in self.ports:
            for dep in p.depends_on:
                if dep not in names or self.port(dep).causality != "input":
                    raise ValueError(f"FMU {self.name}: {p.name}.depends_on {dep!r} is no input")
            for dep in p.init_depends_on:
                if dep not in names or self.port(dep).causality not in ("parameter", "input"):
                    raise ValueError(
                        f"FMU {self.name}: {p.name}.init_depends_on {dep!r} is no parameter"
                    )

    def port(self, name: str) -> Port:
        """The port called ``name``.

        Parameters
        ----------
        name : str
            Port name.

        Returns
        -------
        port : Port
            The port.

        Raises
        ------
        KeyError
            When there is none (the message names the FMU).
        """
        for p in self.ports:
            if p.name == name:
                return p
        raise KeyError(f"FMU {self.name} has no port {name!r}")

    def by_causality(self, causality: str) -> list[Port]:
        """Ports of one causality, in declaration order.

        Parameters
        ----------
        causality : str
            One of :data:`CAUSALITIES`.

        Returns
        -------
        ports : list of Port
            The matching ports.
        """
        return [p for p in self.ports if p.causality == causality]

    def scalar_names(self) -> list[str]:
        """All FMI variable names in value-reference order.

        Returns
        -------
        names : list of str
            Every port's :meth:`Port.scalar_names`, in port order.
        """
        return [s for p in self.ports for s in p.scalar_names()]


def _vec(n: int, value: float) -> tuple[float, ...]:
    return tuple([float(value)] * n)


def _p(name, unit, start, description, size=None, type="Real"):
    return Port(
        name, "parameter", "fixed", unit, start, description, size=size, type=type, initial="exact"
    )


def signal_ports(
    signals: tuple[Signal, ...],
    causality: str,
    n: int,
    init: dict[str, tuple[str, ...]] | None = None,
    variability: dict[str, str] | None = None,
) -> tuple[Port, ...]:
    """The FMU ports of a block's signals (inputs start at 0, outputs are calculated).

    A signal of size 1 becomes a scalar variable (its plain name), any other a vector port
    ``name[1..size]``; name, unit and description are the signal's.

    Parameters
    ----------
    signals : tuple of plant.signals.Signal
        The block's inputs or outputs, in order.
    causality : str
        ``"input"`` or ``"output"``.
    n : int
        Joint count that sizes the per-joint signals (the FMU's fixed interface).
    init : dict of str to tuple of str, optional
        Output name -> the parameters its initial value is computed from; default none.
    variability : dict of str to str, optional
        Output name -> FMI variability when not ``"continuous"`` (e.g. ``"discrete"``).

    Returns
    -------
    ports : tuple of Port
        One row per signal, in order.

    Raises
    ------
    ValueError
        When ``causality`` is neither input nor output, or ``init`` / ``variability`` name a
        signal that is not in ``signals``.

    Examples
    --------
    >>> from plant.signals import HUMAN_INPUTS
    >>> signal_ports(HUMAN_INPUTS, "input", 6)[0].start
    (0.0, 0.0, 0.0)
    """
    if causality not in ("input", "output"):
        raise ValueError(f"signal ports: causality {causality!r}, expected input or output")
    init, variability = init or {}, variability or {}
    names = [s.name for s in signals]
    for key in (*init, *variability):
        if key not in names:
            raise ValueError(f"signal ports: {key!r} is none of the signals {names}")
    ports = []
    for s in signals:
        m = s.length(n)
        size = None if m == 1 else m
        start = None if causality == "output" else (0.0 if size is None else _vec(m, 0.0))
        ports.append(
            Port(
                s.name,
                causality,
                variability.get(s.name, "continuous"),
                s.unit,
                start,
                s.description,
                size=size,
                init_depends_on=init.get(s.name, ()),
            )
        )
    return tuple(ports)


# --------------------------------------------------------------------------------------------
# RobotPlant: M(q) qdd + C(q, qd) qd + G(q) = tau + J^T f_ext + tau_d (Liu et al. 2025, eq. 11),
# RK4.
# The port vectors are sized for a 6-joint robot (the FMI interface is fixed at build time).
# --------------------------------------------------------------------------------------------
PLANT_JOINTS = 6
SCENARIO_Q0 = defaults.Q0


@cache
def scenario_x0() -> tuple[float, float, float]:
    """The tool position of the scenario's plant robot at the start posture.

    Forward kinematics (:func:`plant.kinematics.position_function`) of
    :data:`controllers.defaults.Q0` on :data:`controllers.defaults.PLANT_ROBOT`, as the scenario
    (:func:`controllers.scenario.default_scenario`) centres its task trajectory; computed once.

    Returns
    -------
    x0 : tuple of float
        ``(x, y, z)`` [m] in the world frame (about 0.70 m in front of the base, 0.33 m up).
    """
    from fmus.lifetime import forget_stale_modules

    # In an FMU host this may run from modules an earlier FMU imported from its (deleted)
    # resources folder: take plant and its robot catalog from the live FMU's (fmus.lifetime).
    forget_stale_modules()
    from plant.catalog import load_robot
    from plant.kinematics import position_function

    robot = load_robot(defaults.PLANT_ROBOT)
    x0 = position_function(robot.n)(SCENARIO_Q0, robot.kinematic_parameters())
    return tuple(float(v) for v in x0.full().ravel())


def robot_plant_spec(
    n: int = PLANT_JOINTS,
    robot: str = defaults.PLANT_ROBOT,
    q0: tuple[float, ...] = SCENARIO_Q0,
    robot_description: str = (
        "Robot catalog name (plant/robots); RobotPlant.fmu also reads a robot .toml path"
    ),
) -> FmuSpec:
    """The RobotPlant port table for an ``n``-joint robot (:data:`ROBOT_PLANT` for the catalog).

    Parameters
    ----------
    n : int, optional
        Joints: the length of ``q0``, ``qd0``, ``tau``, ``tau_d``, ``q`` and ``qd`` (default
        :data:`PLANT_JOINTS`).
    robot : str, optional
        Start value of the ``robot`` parameter (default the scenario's plant robot).
    q0 : tuple of float, optional
        Start value of ``q0`` [rad], ``n`` entries (default :data:`SCENARIO_Q0`).
    robot_description : str, optional
        Description of the ``robot`` parameter.

    Returns
    -------
    FmuSpec
        The ports in the order of :data:`ROBOT_PLANT`.

    Examples
    --------
    >>> spec = robot_plant_spec(2, "planar2", (0.0, 0.5))
    >>> spec.port("tau").scalar_names(), spec.port("f_ext").length
    (['tau[1]', 'tau[2]'], 6)
    """
    return FmuSpec(
        name="RobotPlant",
        description=(
            "Rigid-body robot plant (plant.plant_model): x = [q; qd], inputs tau, f_ext (wrench at "
            "the tool point, base frame), tau_d; RK4 over each communication step, inputs held."
        ),
        ports=(
            _p("robot", None, robot, robot_description, type="String"),
            _p("q0", "rad", tuple(q0), "Initial joint angles", size=n),
            _p("qd0", "rad/s", _vec(n, 0.0), "Initial joint velocities", size=n),
            _p(
                "substeps",
                None,
                defaults.substeps_for_step(defaults.STEP),
                "RK4 substeps per communication step (>= 1)",
                type="Integer",
            ),
            *signal_ports(PLANT_INPUTS, "input", n),
            *signal_ports(
                PLANT_OUTPUTS,
                "output",
                n,
                init={
                    "q": ("q0",),
                    "qd": ("qd0",),
                    "x": ("robot", "q0"),
                    "v": ("robot", "q0", "qd0"),
                },
            ),
            # the FMU's own output (not the block's): the tool orientation
            Port(
                "R_ee",
                "output",
                "continuous",
                "1",
                None,
                "Tool orientation matrix (world), row-major (R11, R12, ..., R33)",
                size=9,
                init_depends_on=("robot", "q0"),
            ),
        ),
    )


#: The RobotPlant of the catalog's 6-joint robots.
ROBOT_PLANT = robot_plant_spec()


# --------------------------------------------------------------------------------------------
# Human (Liu et al. 2025, eq. 2): K_h fdot + K_f f = K_c (x_d - x) per task axis, following the task
# trajectory x_d(t) of controllers.scenario (docs/architecture.md, "The HRI scenario").
# Defaults: controllers.defaults (the default scenario's).
# --------------------------------------------------------------------------------------------
HUMAN_AXES = defaults.N_AXES
_TRAJECTORY_PARAMETERS = ("center", "amplitude", "period", "ramp")


def _human_spec() -> FmuSpec:
    ax = HUMAN_AXES
    return FmuSpec(
        name="Human",
        description=(
            "Human arm of Liu et al. (2025), eq. 2, per task axis: K_h df/dt + K_f f = "
            "K_c (x_d - x), "
            "following a figure-eight task trajectory x_d(t); RK4, inputs held over the step."
        ),
        ports=(
            _p("K_h", "s", _vec(ax, defaults.HUMAN["K_h"]),
               "Human force time constant per axis (> 0)", ax),
            _p("K_f", "1", _vec(ax, defaults.HUMAN["K_f"]),
               "Human force feedback gain per axis (> 0)", ax),
            _p("K_c", "N/m", _vec(ax, defaults.HUMAN["K_c"]),
               "Human arm stiffness per axis (>= 0)", ax),
            _p("f0", "N", _vec(ax, 0.0), "Initial human force per axis", ax),
            _p("substeps", None, defaults.substeps_for_step(defaults.STEP),
               "RK4 substeps per communication step (>= 1)", type="Integer"),
            _p("center", "m", scenario_x0(), "Centre c of the task trajectory (world)", 3),
            _p("amplitude", "m", defaults.TRAJECTORY["amplitude"],
               "Figure-eight amplitude A: x_d = c + w(t) [0, A sin wt, A/2 sin 2wt]"),
            _p("period", "s", defaults.TRAJECTORY["period"], "Figure-eight period (> 0)"),
            _p("ramp", "s", defaults.TRAJECTORY["ramp"],
               "Duration of the quintic start ramp w: 0 -> 1 (> 0)"),
            *signal_ports(HUMAN_INPUTS, "input", PLANT_JOINTS),
            *signal_ports(
                HUMAN_OUTPUTS,
                "output",
                PLANT_JOINTS,
                init={
                    "f": ("f0",),
                    **{k: _TRAJECTORY_PARAMETERS for k in ("x_d", "v_d", "a_d")},
                },
            ),
        ),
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
            _p("K_h", "s", _vec(_AX, defaults.HUMAN["K_h"]),
               "Nominal human time constant per axis (checks K0, reports; > 0)", _AX),
            _p("K_f", "1", _vec(_AX, defaults.HUMAN["K_f"]), "Nominal human force gain per axis",
               _AX),
            _p("K_c", "N/m", _vec(_AX, defaults.HUMAN["K_c"]),
               "Nominal human arm stiffness per axis (> 0)", _AX),
            _p("Q", "1", defaults.COST_Q_DIAG * _AX,
               "Diagonal of the state weight Q on [e, de/dt, f], per axis (x, then y, then z)",
               3 * _AX),
            _p("R", "1", _vec(_AX, defaults.COST_R), "Input weight R on u_e per axis (> 0)",
               _AX),
            _p(
                "K0",
                "1",
                defaults.K0 * _AX,
                "Initial stabilising gain [K_d/M_d, B_d/M_d, 1/M_d] per axis (x, then y, then "
                "z; default 5 kg, 50 N.s/m, 200 N/m)",
                3 * _AX,
            ),
            _p("interval", "s", _IO["interval"], "Length of one learning interval"),
            _p("n_intervals", None, _IO["n_intervals"],
               "Learning intervals (>= 9, the rank condition)", type="Integer"),
            _p("T_s", "s", _IO["T_s"], "Duration of the soft gain blend (eq. 10)"),
            _p("tol", "1", _IO["tol"], "Relative stop criterion |dP| <= tol |P| of the iteration"),
            _p("max_iter", None, _IO["max_iter"], "Maximum policy iterations", type="Integer"),
            _p("iterations_per_step", None, _IO["iterations_per_step"],
               "Policy iterations per communication step", type="Integer"),
            _p("rank_rtol", "1", _IO["rank_rtol"],
               "Relative singular-value tolerance of the rank check"),
            _p("residual_tol", "1", _IO["residual_tol"],
               "Largest relative Bellman residual of a converged iteration"),
            _p("cond_warn", "1", _IO["cond_warn"], "Data condition number above which to warn"),
            _p("exploration_amplitude", "m/s2", _vec(_AX, _EX["amplitude"]),
               "Peak of the exploration signal v_e per axis", _AX),
            _p("band_min", "rad/s", _EX["band"][0], "Lowest exploration frequency"),
            _p("band_max", "rad/s", _EX["band"][1], "Highest exploration frequency"),
            _p("n_tones", None, _EX["n_tones"], "Exploration sinusoids per axis",
               type="Integer"),
            _p("seed", None, _EX["seed"], "Seed of the exploration frequencies and phases",
               type="Integer"),
            _p(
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
            _p("robot", None, robot, robot_description, type="String"),
            _p("mass_scale", "1", defaults.MASS_SCALE,
               "Model error: masses and inertias times this factor (> 0)"),
            _p("q0", "rad", tuple(q0), "Initial IK state (the plant's initial joint angles)",
               size=n),
            _p("lambda1", "1/s", _vec(n, _NT["lambda1"]),
               "Sliding surface gain lambda1 (> 0)", size=n),
            _p("lambda2", "1", _vec(n, _NT["lambda2"]), "Terminal term gain lambda2 (> 0)", size=n),
            _p("ratio", "1", _NT["ratio"], "Exponent b/a, 1/2 < b/a < 1"),
            _p("mu", "rad", _NT["mu"], "Band |e| <= mu of the nonsingular extension (> 0)"),
            _p("eta", "rad/s2", _vec(n, _NT["eta"]), "Switching gain eta (> 0)", size=n),
            _p("beta", "1/s", _vec(n, _NT["beta"]), "Proportional reaching gain beta (> 0)",
               size=n),
            _p("delta", "rad/s", _vec(n, _NT["delta"]),
               "Saturation boundary layer delta (> 0)", size=n),
            _p("switching", None, _NT["switching"],
               "Switching function: 'sat' or 'sign'", type="String"),
            _p("ik_damping", "m", _IK["damping"], "IK damping lambda (> 0)"),
            _p("ik_gain", "1/s", _IK["gain"], "IK position gain (> 0)"),
            _p("ik_k_null", "1/s", _IK["k_null"], "IK null-space gain towards q_rest (>= 0)"),
            _p("ik_k_limit", "1/s", _IK["k_limit"], "IK joint-limit repulsion gain (>= 0)"),
            _p("ik_margin", "rad", _IK["margin"], "IK joint-limit margin (>= 0)"),
            _p("ik_q_rest", "rad", tuple(q_rest), "IK rest posture", size=n),
            _p("ik_substeps", None, _IK["substeps"], "IK RK4 substeps per step (>= 1)",
               type="Integer"),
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

def robot_start_posture(robot) -> tuple[float, ...]:
    """Default ``q0`` of a robot's FMUs: zero, moved into the joint limits where it is outside.

    Parameters
    ----------
    robot : plant.robot.Robot
        The robot (its ``joint_min`` and ``joint_max`` [rad]).

    Returns
    -------
    tuple of float
        ``clip(0, joint_min, joint_max)`` [rad], one per joint.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> robot_start_posture(SimpleNamespace(joint_min=[-1.0, 0.5], joint_max=[1.0, 2.0]))
    (0.0, 0.5)
    """
    limits = zip(robot.joint_min, robot.joint_max, strict=True)
    return tuple(float(min(max(0.0, lo), hi)) for lo, hi in limits)


def robot_specs(robot) -> tuple[FmuSpec, FmuSpec]:
    """The RobotPlant and TrajectoryController port tables of the FMUs built for one robot.

    Sized to its ``n`` joints; the ``robot`` parameter starts at the robot's name, ``q0`` and
    ``ik_q_rest`` at :func:`robot_start_posture`.

    Parameters
    ----------
    robot : plant.robot.Robot
        The robot embedded in the FMUs.

    Returns
    -------
    plant : FmuSpec
        :func:`robot_plant_spec` for the robot.
    trajectory : FmuSpec
        :func:`trajectory_spec` for the robot.
    """
    q0 = robot_start_posture(robot)
    about = f"Robot embedded in this FMU ({robot.name!r})"
    return (
        robot_plant_spec(robot.n, robot.name, q0, about + "; RobotPlant.fmu also reads a path"),
        trajectory_spec(robot.n, robot.name, q0, q0, about + "; the Python FMU also reads a path"),
    )


# --------------------------------------------------------------------------------------------
# JointDisturbance: a bounded joint-torque disturbance signal for the plant's tau_d input,
# tau_d_i(t) = sum_j A_i sin(omega_j t + phi_ij) (controllers.scenario.Disturbance; the phases
# phi come from `seed`). Defaults: the HRI scenario's.
# --------------------------------------------------------------------------------------------
DISTURBANCE_TONES = 2
DISTURBANCE = FmuSpec(
    name="JointDisturbance",
    description=(
        "Bounded joint-torque disturbance tau_d_i(t) = sum_j A_i sin(omega_j t + phi_ij), phases "
        "from a seeded generator; a signal source for RobotPlant.tau_d."
    ),
    ports=(
        _p("amplitude", "N.m", defaults.DISTURBANCE["amplitude"], "Amplitude A_i per joint",
           PLANT_JOINTS),
        _p("omega", "rad/s", tuple(2 * math.pi * f for f in defaults.DISTURBANCE["frequency"]),
           "Angular frequencies omega_j of the tones", DISTURBANCE_TONES),
        _p("seed", None, defaults.DISTURBANCE["seed"], "Seed of the random phases phi_ij",
           type="Integer"),
        *signal_ports(
            DISTURBANCE_OUTPUTS,
            "output",
            PLANT_JOINTS,
            init={"tau_d": ("amplitude", "omega", "seed")},
        ),
    ),
)


def _specs() -> dict[str, FmuSpec]:
    lazy = [__getattr__(name) for name in ("HUMAN", "IMPEDANCE")]  # a module's own names skip it
    return {s.name: s for s in (lazy[0], ROBOT_PLANT, lazy[1], TRAJECTORY, DISTURBANCE)}


#: Names computed on first use (they need forward kinematics, hence CasADi): name -> builder.
_LAZY = {
    "SCENARIO_X0": scenario_x0,  # tool position of the scenario robot at SCENARIO_Q0 [m]
    "HUMAN": _human_spec,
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
