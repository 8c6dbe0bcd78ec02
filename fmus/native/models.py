"""The native FMUs: for each, its port table, the CasADi functions it is generated from, its
hand-written C model file and the extra tables that C file needs.

- ``RobotPlantNative`` (model ``RobotPlant``): :func:`plant.plant_model.plant_step_function`
  with 4 substeps (the default, as shipped in the Python FMU) and with 1 substep (called
  ``substeps`` times with ``h / substeps`` for any other value: the same operations as the
  ``substeps``-step function), :func:`plant.blocks.plant_output_function`, the
  Python FMU's ``plant_orientation`` and :func:`plant.plant_model.plant_ode_function` (the
  acceleration, the derivative of the output ``qd``).
- ``TrajectoryControllerNative`` (model ``TrajectoryController``):
  :func:`controllers.trajectory.trajectory_step_function` for each supported ``ik_substeps``
  (``trajectory_step_<k>``, and ``trajectory_jstep_<k>`` with ``jerk``: the IK on the
  extrapolated ``a_r`` when its input derivative is set) and
  :func:`controllers.ntsm.ntsm_function` for the initial command; the packed NTSM vector
  is laid out by :data:`controllers.trajectory.NTSM_LAYOUT`, the IK vector and the
  ``mass_scale`` perturbation as the Python code does
  (:func:`fmus.native.codegen.pack_table`, :func:`~fmus.native.codegen.scaled_indices`).
- ``HumanNative`` (model ``Human``): :func:`plant.blocks.human_step_function` (4 and
  1 substeps, as the plant) and the task trajectory of :class:`controllers.scenario.TaskTrajectory`
  (``controllers.scenario.task_function``).
- ``JointDisturbanceNative`` (model ``JointDisturbance``): the expression of
  :meth:`controllers.scenario.Disturbance.__call__` evaluated on CasADi symbols
  (:func:`disturbance_function`), and the random phases numpy draws for each seed
  ``0 .. DISTURBANCE_SEEDS - 1`` (:func:`disturbance_phases`), embedded as a table: numpy's
  generator is not reimplemented in C.
- ``ImpedanceControllerNative`` (model ``ImpedanceController``): the IOIC's CasADi functions
  (:func:`ioic_functions`), numpy's random stream of each exploration seed
  (:func:`ioic_streams`), and the numpy parts of the IOIC written in C
  (``impedance_controller.c``, ``rcs_linalg.c``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from fmus.native.codegen import (
    SRC_REAL,
    SRC_SWITCHING,
    embedded_robots,
    pack_table,
    pack_table_source,
    scaled_indices,
)
from fmus.native.tables import c_double, c_string, slots
from fmus.ports import (
    DISTURBANCE,
    DISTURBANCE_TONES,
    HUMAN,
    IMPEDANCE,
    PLANT_JOINTS,
    ROBOT_PLANT,
    TRAJECTORY,
    FmuSpec,
)

#: Plant step variants compiled (substeps); any other value loops the 1-substep function.
PLANT_SUBSTEPS = (1, 4)
#: IK substeps the native TrajectoryController supports (one generated step function each).
IK_SUBSTEPS = (1, 2, 4)


@dataclass(frozen=True)
class NativeModel:
    """One native FMU: its ports, the CasADi functions it is generated from and its C files.

    Parameters
    ----------
    spec : fmus.ports.FmuSpec
        The FMU's interface (the same port table as the Python FMU of that model).
    identifier : str
        The FMI model identifier, also the name of the shared library.
    source : str
        The hand-written C model file of this folder (``fmus/native/``).
    functions : callable
        ``functions()`` maps a C name to the CasADi function generated under it.
    extra_header : callable
        ``extra_header()`` returns the C declarations of the tables in ``model_data.c``.
    extra_source : callable
        ``extra_source()`` returns the C definitions written to ``model_data.c``.
    packages : tuple of str
        Python packages whose code generates this FMU (hashed for the up-to-date check).
    c_sources : tuple of str
        Further hand-written C files of this folder the model is compiled with (``.c`` and
        its ``.h``).
    robots : callable or None
        ``robots()`` returns the ``(name, robot)`` pairs embedded; ``None`` (default): the
        catalog robots with the spec's joint count.
    data_digest : str
        Digest of data built into the FMU besides the project files (an embedded robot);
        default empty.
    max_output_derivative_order : int
        ``maxOutputDerivativeOrder``: 1 when the C model gives output derivatives
        (``rcs_model.output_derivative``); default 0.
    interpolates_inputs : bool
        ``canInterpolateInputs``: the C model integrates with its inputs' derivatives
        (``rcs_model.interpolates_inputs``); default False.

    Examples
    --------
    >>> from fmus.native.models import MODELS
    >>> sorted(MODELS)
    ['Human', 'ImpedanceController', 'JointDisturbance', 'RobotPlant', 'TrajectoryController']
    >>> plant = MODELS["RobotPlant"]
    >>> plant.spec.name, plant.identifier, plant.source
    ('RobotPlant', 'RobotPlantNative', 'robot_plant.c')
    """

    spec: FmuSpec
    identifier: str
    source: str
    functions: Callable[[], dict[str, ca.Function]]
    extra_header: Callable[[], str]
    extra_source: Callable[[], str]
    #: Python modules whose code generates this FMU (hashed for the up-to-date check).
    packages: tuple[str, ...] = ("plant", "controllers", "fmus")
    #: Further hand-written C files of this folder the model is compiled with (``.c`` and
    #: its ``.h``).
    c_sources: tuple[str, ...] = ()
    #: ``robots()`` returns the ``(name, robot)`` pairs embedded (default ``None``: the catalog
    #: robots with the spec's joint count, :func:`fmus.native.codegen.embedded_robots`).
    robots: Callable[[], list] | None = None
    #: Digest of data that goes into the FMU besides the project files (an embedded robot).
    data_digest: str = ""
    #: maxOutputDerivativeOrder (the C model's ``output_derivative``).
    max_output_derivative_order: int = 0
    #: canInterpolateInputs (the C model's ``interpolates_inputs``).
    interpolates_inputs: bool = False

    @property
    def joints(self) -> int:
        """Joints of the robot interface (``tau`` of the plant or controller; 6 otherwise)."""
        names = [p.name for p in self.spec.ports]
        return self.spec.port("tau").length if "tau" in names else PLANT_JOINTS

    @property
    def chain(self):
        """The chain the functions are built for (:func:`fmus.embedded.chain_spec` of the first
        embedded robot; the joint count for the catalog)."""
        from fmus.embedded import chain_spec

        return chain_spec(self.embedded()[0][1]) if self.robots is not None else self.joints

    def embedded(self) -> list:
        """The ``(name, robot)`` pairs this FMU embeds (:attr:`robots`).

        Returns
        -------
        list of tuple
            ``(name, plant.robot.Robot)``, sorted by name for the catalog.
        """
        return self.robots() if self.robots is not None else embedded_robots(self.joints)


def _plant_functions(n: int = PLANT_JOINTS) -> dict[str, ca.Function]:
    from fmus.robot_plant_fmu import plant_orientation, plant_output, plant_step
    from plant.blocks import plant_tool_acceleration_function
    from plant.plant_model import plant_ode_function

    fns = {f"plant_step_{k}": plant_step(k, n) for k in PLANT_SUBSTEPS}
    fns["plant_output"] = plant_output(n)
    fns["plant_orientation"] = plant_orientation(n)
    fns["plant_ode"] = plant_ode_function(n)
    fns["plant_tool_acceleration"] = plant_tool_acceleration_function(n)
    return fns


def _variants(prefix: str, values: tuple[int, ...]) -> str:
    names = ", ".join(f"{prefix}_{k}" for k in values)
    return "\n".join(
        [
            f"const int rcs_{prefix}_variants[{len(values)}] = {{{', '.join(map(str, values))}}};",
            f"const rcs_casadi_fn rcs_{prefix}_fns[{len(values)}] = {{{names}}};",
        ]
    )


def _variants_header(prefix: str, values: tuple[int, ...]) -> str:
    return "\n".join(
        [
            f"#define RCS_N_{prefix.upper()}_VARIANTS {len(values)}",
            f"extern const int rcs_{prefix}_variants[{len(values)}];",
            f"extern const rcs_casadi_fn rcs_{prefix}_fns[{len(values)}];",
        ]
    )


_FN_TYPEDEF = "typedef int (*rcs_casadi_fn)(const double **, double **, int *, double *, int);"


def _plant_header() -> str:
    return "\n".join([_FN_TYPEDEF, _variants_header("plant_step", PLANT_SUBSTEPS)])


def _plant_source() -> str:
    return _variants("plant_step", PLANT_SUBSTEPS)


def _trajectory_functions(n: int = PLANT_JOINTS) -> dict[str, ca.Function]:
    from controllers.ntsm import ntsm_function
    from controllers.trajectory import trajectory_step_function

    fns = {f"trajectory_step_{k}": trajectory_step_function(n, k) for k in IK_SUBSTEPS}
    fns |= {f"trajectory_jstep_{k}": trajectory_step_function(n, k, True) for k in IK_SUBSTEPS}
    fns["ntsm"] = ntsm_function(n)
    return fns


def _real_ports(spec: FmuSpec, names) -> dict[str, tuple[int, int]]:
    place = slots(spec)
    out = {}
    for name in names:
        kind, first = place[name]
        assert kind == "R", name
        out[name] = (first, spec.port(name).length)
    return out


_IK_PORTS = ("ik_damping", "ik_gain", "ik_k_null", "ik_k_limit", "ik_margin", "ik_q_rest")


def ntsm_layout(spec: FmuSpec = TRAJECTORY) -> tuple[list[tuple[int, int]], dict[str, float]]:
    """Layout of ``pack_ntsm`` over the TrajectoryController ports, and the switching codes.

    Read from :data:`controllers.trajectory.NTSM_LAYOUT`: each gain is the TrajectoryController
    parameter of the same name, except ``sat``, the code of the ``switching`` string parameter.

    Parameters
    ----------
    spec : fmus.ports.FmuSpec, optional
        The TrajectoryController's ports (default :data:`fmus.ports.TRAJECTORY`, 6 joints).

    Returns
    -------
    table : list of tuple of int
        For each entry of the packed NTSM vector, ``(source, index)``: ``(SRC_REAL, k)`` for
        the k-th Real variable of the FMU (0-based), ``(SRC_SWITCHING, 0)`` for the code of
        ``switching``.
    codes : dict of str to float
        The code of each ``switching`` value (:data:`controllers.ntsm.SWITCHING`).

    Raises
    ------
    RuntimeError
        When a port's length differs from the gain's length in the layout.

    Examples
    --------
    >>> from fmus.native.models import ntsm_layout
    >>> table, codes = ntsm_layout()
    >>> len(table), codes  # 5 n + 3 entries for the 6 joints
    (33, {'sign': 0.0, 'sat': 1.0})
    """
    from controllers.ntsm import SWITCHING
    from controllers.trajectory import ntsm_slices

    slices = ntsm_slices(spec.port("tau").length)
    place = _real_ports(spec, [name for name in slices if name != "sat"])
    table: list[tuple[int, int]] = []
    for name, sl in slices.items():
        if name == "sat":
            table.append((SRC_SWITCHING, 0))
            continue
        first, length = place[name]
        if length != sl.stop - sl.start:
            raise RuntimeError(f"NTSM gain {name}: port has {length} values, layout {sl}")
        table += [(SRC_REAL, first + i) for i in range(length)]
    return table, dict(SWITCHING)


def ik_layout(spec: FmuSpec = TRAJECTORY, robot=None) -> list[tuple[int, int]]:
    """Layout of :meth:`controllers.ik.IkParameters.packed` over the TrajectoryController ports.

    Parameters
    ----------
    spec : fmus.ports.FmuSpec, optional
        The TrajectoryController's ports (default :data:`fmus.ports.TRAJECTORY`, 6 joints).
    robot : plant.robot.Robot or None, optional
        A robot of the spec's joint count (default ``None``: the first embedded catalog robot);
        only its joint count matters, the limits are markers.

    Returns
    -------
    list of tuple of int
        For each entry of the packed IK vector, where the C code reads it
        (:func:`fmus.native.codegen.pack_table`).
    """
    from dataclasses import replace

    from controllers.ik import IkParameters

    n = spec.port("tau").length
    robot = robot if robot is not None else embedded_robots(n)[0][1]

    def pack(values, lo, hi):
        ik = IkParameters(
            damping=float(values["ik_damping"][0]),
            gain=float(values["ik_gain"][0]),
            k_null=float(values["ik_k_null"][0]),
            k_limit=float(values["ik_k_limit"][0]),
            margin=float(values["ik_margin"][0]),
            q_rest=values["ik_q_rest"],
        )
        return ik.packed(replace(robot, joint_min=lo, joint_max=hi))

    return pack_table(pack, _real_ports(spec, _IK_PORTS), n)


def mass_scaled_indices(robots: list | None = None) -> list[int]:
    """Entries of ``p_dyn`` that :func:`controllers.scenario.perturbed_dynamics` scales.

    Parameters
    ----------
    robots : list of tuple or None, optional
        ``(name, robot)`` pairs (default ``None``: the embedded 6-joint catalog robots).

    Returns
    -------
    list of int
        Sorted 0-based indices into the dynamic parameter vector of the embedded robots (the
        entries multiplied by the TrajectoryController's ``mass_scale``).
    """
    from controllers.scenario import perturbed_dynamics

    found: set[int] = set()
    for _, robot in robots if robots is not None else embedded_robots(PLANT_JOINTS):
        p = robot.dynamic_parameters()
        found |= set(scaled_indices(p, perturbed_dynamics(robot, 2.0).dynamic_parameters(), 2.0))
    return sorted(found)


def ntsm_gain_offsets(n: int = PLANT_JOINTS) -> list[int]:
    """Offsets in the packed NTSM vector of the gain inputs of ``ntsm_function`` (7 ..).

    From :func:`controllers.trajectory.ntsm_slices`, checked against the sizes of the inputs
    of ``ntsm_function`` of the same names.

    Parameters
    ----------
    n : int, optional
        Joints (default :data:`fmus.ports.PLANT_JOINTS`).

    Returns
    -------
    list of int
        The 0-based offset of each gain, in the order of ``ntsm_function``'s gain inputs.

    Raises
    ------
    RuntimeError
        When an input of ``ntsm_function`` and its slice of the layout differ in size.

    Examples
    --------
    >>> from fmus.native.models import ntsm_gain_offsets
    >>> ntsm_gain_offsets()  # lambda1[6], lambda2[6], ratio, mu, eta[6], beta[6], delta[6], sat
    [0, 6, 12, 13, 14, 20, 26, 32]
    """
    from controllers.ntsm import ntsm_function
    from controllers.trajectory import ntsm_slices

    fn = ntsm_function(n)
    slices = ntsm_slices(n)
    for name, sl in slices.items():
        if fn.nnz_in(fn.index_in(name)) != sl.stop - sl.start:
            raise RuntimeError(f"ntsm input {name}: size differs from the packed layout {sl}")
    return [sl.start for sl in slices.values()]


def _trajectory_header(spec: FmuSpec = TRAJECTORY, robots: list | None = None) -> str:
    ntsm, switching = ntsm_layout(spec)
    ik = ik_layout(spec, robots[0][1] if robots else None)
    scaled = mass_scaled_indices(robots)
    return "\n".join(
        [
            _FN_TYPEDEF,
            _variants_header("trajectory_step", IK_SUBSTEPS),
            _variants_header("trajectory_jstep", IK_SUBSTEPS),
            f"#define RCS_N_PNTSM {len(ntsm)}",
            f"#define RCS_N_PIK {len(ik)}",
            f"#define RCS_N_MASS_SCALED {len(scaled)}",
            f"#define RCS_N_SWITCHING {len(switching)}",
            f"#define RCS_N_NTSM_GAINS {len(ntsm_gain_offsets(spec.port('tau').length))}",
            "extern const int rcs_pack_ntsm[RCS_N_PNTSM][2];",
            "extern const int rcs_pack_ik[RCS_N_PIK][2];",
            "extern const int rcs_mass_scaled[RCS_N_MASS_SCALED];",
            "extern const char *const rcs_switching_names[RCS_N_SWITCHING];",
            "extern const double rcs_switching_values[RCS_N_SWITCHING];",
            "extern const int rcs_ntsm_gain_offsets[RCS_N_NTSM_GAINS];",
        ]
    )


def _trajectory_source(spec: FmuSpec = TRAJECTORY, robots: list | None = None) -> str:
    ntsm, switching = ntsm_layout(spec)
    names = ", ".join(c_string(k) for k in switching)
    values = ", ".join(c_double(v) for v in switching.values())
    return "\n".join(
        [
            _variants("trajectory_step", IK_SUBSTEPS),
            _variants("trajectory_jstep", IK_SUBSTEPS),
            pack_table_source("rcs_pack_ntsm", ntsm),
            pack_table_source("rcs_pack_ik", ik_layout(spec, robots[0][1] if robots else None)),
            "const int rcs_mass_scaled[RCS_N_MASS_SCALED] = {"
            + ", ".join(map(str, mass_scaled_indices(robots)))
            + "};",
            f"const char *const rcs_switching_names[RCS_N_SWITCHING] = {{{names}}};",
            f"const double rcs_switching_values[RCS_N_SWITCHING] = {{{values}}};",
            "const int rcs_ntsm_gain_offsets[RCS_N_NTSM_GAINS] = {"
            + ", ".join(map(str, ntsm_gain_offsets(spec.port("tau").length)))
            + "};",
        ]
    )


#: Human RK4 variants compiled (substeps); any other value loops the 1-substep function.
HUMAN_SUBSTEPS = (1, 4)


def _human_functions() -> dict[str, ca.Function]:
    from controllers.scenario import task_function, task_jerk_function
    from plant.blocks import human_step_function
    from plant.human import human_force_rate_function

    fns = {f"human_step_{k}": human_step_function(k) for k in HUMAN_SUBSTEPS}
    fns["task_trajectory"] = task_function()
    fns["task_jerk"] = task_jerk_function()
    fns["human_force_rate"] = human_force_rate_function(3)
    return fns


def _human_header() -> str:
    return "\n".join([_FN_TYPEDEF, _variants_header("human_step", HUMAN_SUBSTEPS)])


def _human_source() -> str:
    return _variants("human_step", HUMAN_SUBSTEPS)


#: Seeds whose phases the native JointDisturbance embeds (``seed`` must be one of them).
DISTURBANCE_SEEDS = 1024


def disturbance_function() -> ca.Function:
    """``disturbance(t, amplitude[n], omega[m], phases[n m]) -> tau_d[n]`` [N·m]: the expression of
    :meth:`controllers.scenario.Disturbance.__call__` on symbols (``phases`` row-major, as
    ``Disturbance.phases.ravel()``), so the C code performs the same operations as numpy.

    Returns
    -------
    casadi.Function
        ``tau_d_i(t) = sum_j amplitude_i sin(omega_j t + phases_ij)`` for the 6 joints and
        2 tones; ``t`` [s], ``amplitude`` [N·m], ``omega`` [rad/s], ``phases`` [rad].

    Examples
    --------
    One tone at a quarter period (``sin(pi/2) = 1``) and one at zero frequency (``sin 0 = 0``):

    >>> import numpy as np
    >>> from fmus.native.models import disturbance_function
    >>> tau = disturbance_function()(1.0, np.arange(1, 7), [np.pi / 2, 0.0], np.zeros(12))
    >>> np.round(np.asarray(tau).ravel(), 12).tolist()
    [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    """
    import numpy as np

    from controllers.scenario import Disturbance

    n, m = PLANT_JOINTS, DISTURBANCE_TONES
    t = ca.SX.sym("t")
    amplitude, omega, phases = (
        ca.SX.sym("amplitude", n),
        ca.SX.sym("omega", m),
        ca.SX.sym("phases", n * m),
    )

    def elements(x: ca.SX, shape: tuple[int, ...]) -> np.ndarray:
        return np.array([x[i] for i in range(x.numel())], dtype=object).reshape(shape)

    signal = Disturbance(amplitude=np.zeros(n), omega=np.zeros(m), seed=0)
    object.__setattr__(signal, "amplitude", elements(amplitude, (n,)))
    object.__setattr__(signal, "omega", elements(omega, (m,)))
    object.__setattr__(signal, "phases", elements(phases, (n, m)))
    t_element = np.empty((), dtype=object)  # numpy must see t as one element, not as an array
    t_element[()] = t
    tau = ca.vertcat(*signal(t_element))
    return ca.Function(
        "disturbance",
        [t, amplitude, omega, phases],
        [tau],
        ["t", "amplitude", "omega", "phases"],
        ["tau_d"],
    )


def disturbance_phases(seeds: int = DISTURBANCE_SEEDS) -> list[list[float]]:
    """``Disturbance(seed=k).phases.ravel()`` [rad] for ``k = 0 .. seeds - 1``.

    Parameters
    ----------
    seeds : int
        How many seeds (the C table's rows); default :data:`DISTURBANCE_SEEDS`.

    Returns
    -------
    list of list of float
        One row of ``6 x 2`` phases [rad] per seed, row-major (joint, tone).
    """
    import numpy as np

    from controllers.scenario import Disturbance

    n, m = PLANT_JOINTS, DISTURBANCE_TONES
    return [
        Disturbance(amplitude=np.zeros(n), omega=np.zeros(m), seed=k).phases.ravel().tolist()
        for k in range(seeds)
    ]


def _disturbance_header() -> str:
    return "\n".join(
        [
            f"#define RCS_N_SEEDS {DISTURBANCE_SEEDS}",
            f"#define RCS_N_PHASES {PLANT_JOINTS * DISTURBANCE_TONES}",
            "extern const double rcs_phases[RCS_N_SEEDS][RCS_N_PHASES];",
        ]
    )


def _disturbance_source() -> str:
    rows = ",\n".join(
        "{" + ", ".join(c_double(v) for v in row) + "}" for row in disturbance_phases()
    )
    return f"const double rcs_phases[RCS_N_SEEDS][RCS_N_PHASES] = {{\n{rows}}};"


#: Exploration seeds whose numpy draws the native ImpedanceController embeds.
IOIC_SEEDS = 256
#: Bounds of the native ImpedanceController's buffers (an error names the parameter beyond).
IOIC_MAX_TONES = 16
IOIC_MAX_INTERVALS = 200
IOIC_MAX_ITER = 100


def ioic_functions() -> dict[str, ca.Function]:
    """The CasADi functions of the IOIC: the soft blend of 3 axes x 3 gains
    (:func:`controllers.blend.blend_function`, as ``IoicController`` evaluates it), the gain ->
    impedance map and the nominal outer loop (:mod:`controllers.ioic_model`).

    Returns
    -------
    dict of str to casadi.Function
        ``ioic_blend``, ``ioic_impedance`` and ``ioic_outer_loop``, by their C names.
    """
    from controllers.blend import blend_function
    from controllers.ioic_model import impedance_functions, outer_loop_function

    return {
        "ioic_blend": blend_function(9),
        "ioic_impedance": impedance_functions()[2],
        "ioic_outer_loop": outer_loop_function(),
    }


def ioic_streams(seeds: int = IOIC_SEEDS) -> list[list[float]]:
    """The first ``6 IOIC_MAX_TONES`` doubles of ``numpy.random.default_rng(seed)`` for each
    seed: :class:`controllers.ioic_data.Exploration` draws ``3 n_tones`` uniforms for the
    frequencies, then ``3 n_tones`` for the phases (times 2 pi), from this stream.

    Parameters
    ----------
    seeds : int
        How many exploration seeds (the C table's rows); default :data:`IOIC_SEEDS`.

    Returns
    -------
    list of list of float
        ``6 IOIC_MAX_TONES`` uniforms in [0, 1) per seed.

    Examples
    --------
    >>> import numpy as np
    >>> from fmus.native.models import ioic_streams
    >>> ioic_streams(2)[1][:3] == np.random.default_rng(1).random(3).tolist()
    True
    """
    import numpy as np

    n = 6 * IOIC_MAX_TONES
    return [np.random.default_rng(k).random(n).tolist() for k in range(seeds)]


def _ioic_header() -> str:
    return "\n".join(
        [
            f"#define RCS_IOIC_SEEDS {IOIC_SEEDS}",
            f"#define RCS_IOIC_MAX_TONES {IOIC_MAX_TONES}",
            f"#define RCS_IOIC_MAX_INTERVALS {IOIC_MAX_INTERVALS}",
            f"#define RCS_IOIC_MAX_ITER {IOIC_MAX_ITER}",
            "extern const double rcs_ioic_stream[RCS_IOIC_SEEDS][6 * RCS_IOIC_MAX_TONES];",
        ]
    )


def _ioic_source() -> str:
    rows = ",\n".join("{" + ", ".join(c_double(v) for v in row) + "}" for row in ioic_streams())
    return f"const double rcs_ioic_stream[RCS_IOIC_SEEDS][6 * RCS_IOIC_MAX_TONES] = {{\n{rows}}};"


MODELS: dict[str, NativeModel] = {
    "RobotPlant": NativeModel(
        spec=ROBOT_PLANT,
        identifier="RobotPlantNative",
        source="robot_plant.c",
        functions=_plant_functions,
        extra_header=_plant_header,
        extra_source=_plant_source,
        max_output_derivative_order=1,
    ),
    "TrajectoryController": NativeModel(
        spec=TRAJECTORY,
        identifier="TrajectoryControllerNative",
        source="trajectory_controller.c",
        functions=_trajectory_functions,
        extra_header=_trajectory_header,
        extra_source=_trajectory_source,
        interpolates_inputs=True,
    ),
    "Human": NativeModel(
        spec=HUMAN,
        identifier="HumanNative",
        source="human.c",
        functions=_human_functions,
        extra_header=_human_header,
        extra_source=_human_source,
        max_output_derivative_order=1,
        interpolates_inputs=True,
    ),
    "JointDisturbance": NativeModel(
        spec=DISTURBANCE,
        identifier="JointDisturbanceNative",
        source="joint_disturbance.c",
        functions=lambda: {"disturbance": disturbance_function()},
        extra_header=_disturbance_header,
        extra_source=_disturbance_source,
    ),
    "ImpedanceController": NativeModel(
        spec=IMPEDANCE,
        identifier="ImpedanceControllerNative",
        source="impedance_controller.c",
        functions=ioic_functions,
        extra_header=_ioic_header,
        extra_source=_ioic_source,
        c_sources=("rcs_linalg.c",),
        max_output_derivative_order=1,
        interpolates_inputs=True,
    ),
}


def robot_models(robot) -> dict[str, NativeModel]:
    """The native RobotPlant and TrajectoryController built for one robot (any joint count).

    The FMUs embed this robot alone (its packed dynamic parameters and joint limits, see
    :func:`fmus.native.codegen.robots_source`), under its name; their ports are
    :func:`fmus.ports.robot_specs`. They read no file at run time.

    Parameters
    ----------
    robot : plant.robot.Robot
        The robot, with dynamics.

    Returns
    -------
    dict of str to NativeModel
        ``RobotPlant`` and ``TrajectoryController``, as in :data:`MODELS`.

    Raises
    ------
    ValueError
        When the robot has no dynamics.

    Examples
    --------
    >>> from plant.catalog import load_robot
    >>> models = robot_models(load_robot("planar2"))
    >>> models["RobotPlant"].joints, [name for name, _ in models["TrajectoryController"].embedded()]
    (2, ['planar2'])
    """
    import hashlib
    from functools import partial

    from fmus.ports import robot_specs

    if not robot.has_dynamics:
        raise ValueError(f"robot {robot.name!r} has no dynamics (masses, inertias)")
    from fmus.embedded import chain_spec

    plant_spec, trajectory_spec = robot_specs(robot)
    robots = [(robot.name, robot)]
    digest = hashlib.sha256(robot.name.encode())
    for values in (robot.dynamic_parameters(), robot.joint_min, robot.joint_max):
        digest.update(np.asarray(values, dtype=float).tobytes())
    common = {"robots": lambda: robots, "data_digest": digest.hexdigest()}
    n = chain_spec(robot)
    return {
        "RobotPlant": NativeModel(
            spec=plant_spec,
            identifier="RobotPlantNative",
            source="robot_plant.c",
            functions=partial(_plant_functions, n),
            extra_header=_plant_header,
            extra_source=_plant_source,
            max_output_derivative_order=1,
            **common,
        ),
        "TrajectoryController": NativeModel(
            spec=trajectory_spec,
            identifier="TrajectoryControllerNative",
            source="trajectory_controller.c",
            functions=partial(_trajectory_functions, n),
            extra_header=partial(_trajectory_header, trajectory_spec, robots),
            extra_source=partial(_trajectory_source, trajectory_spec, robots),
            interpolates_inputs=True,
            **common,
        ),
    }
