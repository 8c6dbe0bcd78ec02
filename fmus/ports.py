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

This module declares the plant-side FMUs (RobotPlant, Human, JointDisturbance) and reads only
:mod:`plant` (its defaults, :mod:`plant.defaults`), so that the plant FMU, which imports it,
carries no controller code. The controller FMUs' ports and the list of every FMU's spec are in
:mod:`fmus.controller_ports`.

``SCENARIO_X0`` (the tool position at ``SCENARIO_Q0``), ``HUMAN``, which starts from it, and
``PLANT_SIDE_SPECS`` are computed on first use, by forward kinematics of the scenario robot
(:func:`scenario_x0`): importing this module costs no CasADi import.

Examples
--------
>>> from fmus.ports import DISTURBANCE, ROBOT_PLANT
>>> [p.name for p in DISTURBANCE.by_causality("output")]
['tau_d']
>>> ROBOT_PLANT.port("f_ext").scalar_names()[:2]
['f_ext[1]', 'f_ext[2]']
>>> ROBOT_PLANT.port("f_ext").units()
['N', 'N', 'N', 'N.m', 'N.m', 'N.m']
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache

from plant import defaults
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


def repeated(n: int, value: float) -> tuple[float, ...]:
    """``n`` copies of ``value`` as floats (the start value of a vector port).

    Parameters
    ----------
    n : int
        Vector length.
    value : float
        The value of every element.

    Returns
    -------
    tuple of float
        ``(value, ..., value)``.
    """
    return tuple([float(value)] * n)


def parameter(
    name: str,
    unit: str | None,
    start: object,
    description: str,
    size: int | None = None,
    type: str = "Real",
) -> Port:
    """A fixed parameter port with ``initial="exact"`` (arguments as :class:`Port`'s).

    Parameters
    ----------
    name : str
        Port name.
    unit : str or None
        FMI unit name.
    start : object
        Start value (a tuple for a vector).
    description : str
        What the parameter is.
    size : int or None, optional
        Vector length; None (default) for a scalar.
    type : str, optional
        FMI type (default ``"Real"``).

    Returns
    -------
    Port
        The parameter's port.
    """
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
        start = None if causality == "output" else (0.0 if size is None else repeated(m, 0.0))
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
    :data:`plant.defaults.Q0` on :data:`plant.defaults.PLANT_ROBOT`, as the scenario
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
            parameter("robot", None, robot, robot_description, type="String"),
            parameter("q0", "rad", tuple(q0), "Initial joint angles", size=n),
            parameter("qd0", "rad/s", repeated(n, 0.0), "Initial joint velocities", size=n),
            parameter(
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
# Defaults: plant.defaults (the default scenario's).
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
            parameter("K_h", "s", repeated(ax, defaults.HUMAN["K_h"]),
               "Human force time constant per axis (> 0)", ax),
            parameter("K_f", "1", repeated(ax, defaults.HUMAN["K_f"]),
               "Human force feedback gain per axis (> 0)", ax),
            parameter("K_c", "N/m", repeated(ax, defaults.HUMAN["K_c"]),
               "Human arm stiffness per axis (>= 0)", ax),
            parameter("f0", "N", repeated(ax, 0.0), "Initial human force per axis", ax),
            parameter("substeps", None, defaults.substeps_for_step(defaults.STEP),
               "RK4 substeps per communication step (>= 1)", type="Integer"),
            parameter("center", "m", scenario_x0(), "Centre c of the task trajectory (world)", 3),
            parameter("amplitude", "m", defaults.TRAJECTORY["amplitude"],
               "Figure-eight amplitude A: x_d = c + w(t) [0, A sin wt, A/2 sin 2wt]"),
            parameter("period", "s", defaults.TRAJECTORY["period"], "Figure-eight period (> 0)"),
            parameter("ramp", "s", defaults.TRAJECTORY["ramp"],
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


def embedded_plant_spec(robot) -> FmuSpec:
    """The RobotPlant port table of the FMU built for one robot.

    Sized to its ``n`` joints; the ``robot`` parameter starts at the robot's name, ``q0`` at
    :func:`robot_start_posture`.

    Parameters
    ----------
    robot : plant.robot.Robot
        The robot embedded in the FMU.

    Returns
    -------
    FmuSpec
        :func:`robot_plant_spec` for the robot.
    """
    about = f"Robot embedded in this FMU ({robot.name!r}); RobotPlant.fmu also reads a path"
    return robot_plant_spec(robot.n, robot.name, robot_start_posture(robot), about)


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
        parameter("amplitude", "N.m", defaults.DISTURBANCE["amplitude"], "Amplitude A_i per joint",
           PLANT_JOINTS),
        parameter("omega", "rad/s",
                  tuple(2 * math.pi * f for f in defaults.DISTURBANCE["frequency"]),
                  "Angular frequencies omega_j of the tones", DISTURBANCE_TONES),
        parameter("seed", None, defaults.DISTURBANCE["seed"], "Seed of the random phases phi_ij",
           type="Integer"),
        *signal_ports(
            DISTURBANCE_OUTPUTS,
            "output",
            PLANT_JOINTS,
            init={"tau_d": ("amplitude", "omega", "seed")},
        ),
    ),
)


def _plant_side_specs() -> dict[str, FmuSpec]:
    human = __getattr__("HUMAN")  # a module's own names skip its __getattr__
    return {s.name: s for s in (human, ROBOT_PLANT, DISTURBANCE)}


#: Names computed on first use (they need forward kinematics, hence CasADi): name -> builder.
_LAZY = {
    "SCENARIO_X0": scenario_x0,  # tool position of the scenario robot at SCENARIO_Q0 [m]
    "HUMAN": _human_spec,
    "PLANT_SIDE_SPECS": _plant_side_specs,  # the specs of the FMUs that run no controller code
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
