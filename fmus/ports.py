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
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
}

CAUSALITIES = ("parameter", "input", "output", "local")
VARIABILITIES = ("constant", "fixed", "tunable", "discrete", "continuous")
TYPES = ("Real", "Integer", "Boolean", "String")


@dataclass(frozen=True)
class Port:
    """One FMU port (a scalar, or a vector expanded to ``name[1]..name[size]``).

    ``start`` is a float/int/bool/str for a scalar, or a tuple of ``size`` values for a vector
    (a single value is repeated). Outputs have no start (``initial="calculated"``).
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
        """Number of FMI scalar variables of this port."""
        return 1 if self.size is None else self.size

    def scalar_names(self) -> list[str]:
        """The FMI variable names: ``[name]`` or ``[name[1], ..., name[size]]``."""
        if self.size is None:
            return [self.name]
        return [f"{self.name}[{i + 1}]" for i in range(self.size)]

    def units(self) -> list[str | None]:
        """The unit of each scalar (a tuple ``unit`` gives one per element)."""
        if isinstance(self.unit, tuple):
            return list(self.unit)
        return [self.unit] * self.length

    def start_values(self) -> list:
        """The start value of each scalar (``None`` for outputs)."""
        if isinstance(self.start, tuple):
            return list(self.start)
        return [self.start] * self.length


@dataclass(frozen=True)
class FmuSpec:
    """The whole interface of one FMU: its model name, a description and its ports."""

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
        """The port called ``name`` (KeyError naming the FMU if there is none)."""
        for p in self.ports:
            if p.name == name:
                return p
        raise KeyError(f"FMU {self.name} has no port {name!r}")

    def by_causality(self, causality: str) -> list[Port]:
        """Ports of one causality, in declaration order."""
        return [p for p in self.ports if p.causality == causality]

    def scalar_names(self) -> list[str]:
        """All FMI variable names in value-reference order."""
        return [s for p in self.ports for s in p.scalar_names()]


def _vec(n: int, value: float) -> tuple[float, ...]:
    return tuple([float(value)] * n)


# --------------------------------------------------------------------------------------------
# Human (seed 002 eq. 2): K_h fdot + K_f f = K_c (x_d - x) per task axis, following the task
# trajectory x_d(t) of controllers.scenario (docs/architecture.md, "The HRI scenario").
# Defaults are the default scenario's (controllers/scenario.py).
# --------------------------------------------------------------------------------------------
HUMAN_AXES = 3
#: Tool position of kr5_arc_true at q0 = [0, -1, 1, 0, 1, 0] rad (the scenario's centre) [m].
SCENARIO_X0 = (0.7046643914627151, -0.008091383038611849, 0.3276545929806066)
SCENARIO_Q0 = (0.0, -1.0, 1.0, 0.0, 1.0, 0.0)

HUMAN = FmuSpec(
    name="Human",
    description=(
        "Human arm of seed 002 (eq. 2) per task axis, K_h df/dt + K_f f = K_c (x_d - x), "
        "following a figure-eight task trajectory x_d(t); RK4, inputs held over the step."
    ),
    ports=(
        Port("K_h", "parameter", "fixed", "s", _vec(HUMAN_AXES, 0.2),
             "Human force time constant per axis (> 0)", size=HUMAN_AXES, initial="exact"),
        Port("K_f", "parameter", "fixed", "1", _vec(HUMAN_AXES, 1.0),
             "Human force feedback gain per axis (> 0)", size=HUMAN_AXES, initial="exact"),
        Port("K_c", "parameter", "fixed", "N/m", _vec(HUMAN_AXES, 500.0),
             "Human arm stiffness per axis (>= 0)", size=HUMAN_AXES, initial="exact"),
        Port("f0", "parameter", "fixed", "N", _vec(HUMAN_AXES, 0.0),
             "Initial human force per axis", size=HUMAN_AXES, initial="exact"),
        Port("substeps", "parameter", "fixed", None, 4,
             "RK4 substeps per communication step (>= 1)", type="Integer", initial="exact"),
        Port("center", "parameter", "fixed", "m", SCENARIO_X0,
             "Centre c of the task trajectory (world)", size=3, initial="exact"),
        Port("amplitude", "parameter", "fixed", "m", 0.05,
             "Figure-eight amplitude A: x_d = c + w(t) [0, A sin wt, A/2 sin 2wt]",
             initial="exact"),
        Port("period", "parameter", "fixed", "s", 8.0, "Figure-eight period (> 0)",
             initial="exact"),
        Port("ramp", "parameter", "fixed", "s", 1.0,
             "Duration of the quintic start ramp w: 0 -> 1 (> 0)", initial="exact"),
        Port("x", "input", "continuous", "m", _vec(3, 0.0),
             "End-effector position (world)", size=3),
        Port("f", "output", "continuous", "N", None,
             "Force the human applies on the end effector (world)", size=3,
             init_depends_on=("f0",)),
        Port("x_d", "output", "continuous", "m", None, "Task trajectory position", size=3,
             init_depends_on=("center", "amplitude", "period", "ramp")),
        Port("v_d", "output", "continuous", "m/s", None, "Task trajectory velocity", size=3,
             init_depends_on=("center", "amplitude", "period", "ramp")),
        Port("a_d", "output", "continuous", "m/s2", None, "Task trajectory acceleration",
             size=3, init_depends_on=("center", "amplitude", "period", "ramp")),
    ),
)

# --------------------------------------------------------------------------------------------
# RobotPlant: M(q) qdd + C(q, qd) qd + G(q) = tau + J^T f_ext + tau_d (seed 002 eq. 11), RK4.
# The port vectors are sized for a 6-joint robot (the FMI interface is fixed at build time).
# --------------------------------------------------------------------------------------------
PLANT_JOINTS = 6
_WRENCH_UNITS = ("N", "N", "N", "N.m", "N.m", "N.m")

ROBOT_PLANT = FmuSpec(
    name="RobotPlant",
    description=(
        "Rigid-body robot plant (plant.plant_model): x = [q; qd], inputs tau, f_ext (wrench at "
        "the tool point, base frame), tau_d; RK4 over each communication step, inputs held."
    ),
    ports=(
        Port("robot", "parameter", "fixed", None, "kr5_arc_true",
             "Robot catalog name (plant/robots) or path to a robot .toml file", type="String",
             initial="exact"),
        Port("q0", "parameter", "fixed", "rad", SCENARIO_Q0,
             "Initial joint angles", size=PLANT_JOINTS, initial="exact"),
        Port("qd0", "parameter", "fixed", "rad/s", _vec(PLANT_JOINTS, 0.0),
             "Initial joint velocities", size=PLANT_JOINTS, initial="exact"),
        Port("substeps", "parameter", "fixed", None, 4,
             "RK4 substeps per communication step (>= 1)", type="Integer", initial="exact"),
        Port("tau", "input", "continuous", "N.m", _vec(PLANT_JOINTS, 0.0),
             "Joint torques commanded", size=PLANT_JOINTS),
        Port("f_ext", "input", "continuous", _WRENCH_UNITS, _vec(6, 0.0),
             "External wrench [fx, fy, fz, mx, my, mz] at the tool point, base frame", size=6),
        Port("tau_d", "input", "continuous", "N.m", _vec(PLANT_JOINTS, 0.0),
             "Joint disturbance torques", size=PLANT_JOINTS),
        Port("q", "output", "continuous", "rad", None, "Joint angles", size=PLANT_JOINTS,
             init_depends_on=("q0",)),
        Port("qd", "output", "continuous", "rad/s", None, "Joint velocities", size=PLANT_JOINTS,
             init_depends_on=("qd0",)),
        Port("x", "output", "continuous", "m", None,
             "Tool-point position (world)", size=3, init_depends_on=("robot", "q0")),
        Port("v", "output", "continuous", "m/s", None,
             "Tool-point linear velocity (world)", size=3,
             init_depends_on=("robot", "q0", "qd0")),
        Port("R_ee", "output", "continuous", "1", None,
             "Tool orientation matrix (world), row-major (R11, R12, ..., R33)", size=9,
             init_depends_on=("robot", "q0")),
    ),
)

#: Every FMU spec by model name (the build adds the FMUs whose models are importable).
SPECS: dict[str, FmuSpec] = {HUMAN.name: HUMAN, ROBOT_PLANT.name: ROBOT_PLANT}
