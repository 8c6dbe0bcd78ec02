"""TrajectoryController FMU: :class:`controllers.trajectory.TrajectoryController` — inverse
kinematics (:mod:`controllers.ik`) and the NTSM law (:mod:`controllers.ntsm`) in one CasADi step.

IK is part of this FMU, not an FMU of its own: the IK integrates its joint reference ``q_r`` in
lock-step with the NTSM that differentiates it (``qd_r``, ``qdd_r`` come from the same call),
so splitting them would put a communication delay and a zero-order hold inside one control law.

Ports: :data:`fmus.controller_ports.TRAJECTORY` (docs/architecture.md, "The HRI scenario"),
or those of the robot the FMU was built for (:mod:`fmus.embedded`, sized to its joints). The
controller's robot model is ``robot`` with masses and inertias scaled by ``mass_scale``
(:func:`controllers.scenario.perturbed_dynamics`). Commands are computed from the ``t_k``
samples, held, and output at ``t_k + h`` (no direct feedthrough). State: the IK joint state and
the sliding variable (``TrajectoryController.get_state``). ``canInterpolateInputs``: given the
derivative of ``a_r`` the IK follows the reference of the ramping acceleration (its step
function ``trajectory_step_function(..., jerk=True)`` is built at the first such step and runs
interpreted).
"""

from __future__ import annotations

# First: checks that the host's Python has numpy and casadi before anything loads them.
import fmus.lifetime  # noqa: F401

# isort: split
from functools import partial
from pathlib import Path
from typing import Any

import casadi as ca
from pythonfmu.default_experiment import DefaultExperiment

from fmus.component_shell import ComponentShell
from fmus.controller_ports import TRAJECTORY, robot_specs
from fmus.embedded import chain_spec, embedded_robot, resolve_robot
from fmus.functions import load_function
from fmus.ports import PLANT_JOINTS

#: Packages of the project this FMU imports (bundled in its resources by the build).
PACKAGES = ("plant", "controllers", "fmus")
#: IK substeps whose step function is shipped pre-built (the port default).
SHIPPED_IK_SUBSTEPS = (2,)
#: The robot this FMU was built for (``None``: the catalog's 6-joint FMU).
EMBEDDED = embedded_robot(Path(__file__).parent)
#: The FMU's ports.
SPEC = TRAJECTORY if EMBEDDED is None else robot_specs(EMBEDDED)[1]
#: The FMU's joints.
JOINTS = SPEC.port("tau").length
#: The chain the functions are built for: the joint count (DH) or the embedded robot's structure.
CHAIN = chain_spec(EMBEDDED) if EMBEDDED is not None else JOINTS


def trajectory_step(ik_substeps: int, n: Any = PLANT_JOINTS) -> ca.Function:
    """``controllers.trajectory.trajectory_step_function(n, ik_substeps)``.

    Parameters
    ----------
    ik_substeps : int
        IK integration substeps per communication step.
    n : int or plant.structure.ChainStructure, optional
        The chain: a joint count (DH) or a structure (default :data:`fmus.ports.PLANT_JOINTS`).

    Returns
    -------
    casadi.Function
        IK and NTSM in one step (shipped pre-built for :data:`SHIPPED_IK_SUBSTEPS`).
    """
    from controllers.trajectory import trajectory_step_function

    return trajectory_step_function(n, ik_substeps)


def ntsm(n: Any = PLANT_JOINTS) -> ca.Function:
    """``controllers.ntsm.ntsm_function(n)`` (the initial command at rest).

    Parameters
    ----------
    n : int or plant.structure.ChainStructure, optional
        The chain: a joint count (DH) or a structure (default :data:`fmus.ports.PLANT_JOINTS`).

    Returns
    -------
    casadi.Function
        The NTSM law: joint torques [N·m] and the sliding variables.
    """
    from controllers.ntsm import ntsm_function

    return ntsm_function(n)


def _step_name(ik_substeps: int) -> str:
    return f"trajectory_step_{ik_substeps}"


def functions_for(n: Any) -> dict:
    """The functions a TrajectoryController FMU of a chain ships pre-built.

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure.

    Returns
    -------
    dict
        File key -> builder of the CasADi function.
    """
    return {
        **{_step_name(k): partial(trajectory_step, k, n) for k in SHIPPED_IK_SUBSTEPS},
        "ntsm": partial(ntsm, n),
    }


#: Functions shipped pre-built in the FMU's resources (file key -> builder).
FUNCTIONS = functions_for(CHAIN)


class TrajectoryController(ComponentShell):
    """FMU shell of IK + NTSM.

    ``robot`` must have the FMU's joints (6 for the catalog FMU): the embedded robot, a catalog
    robot or a ``.toml`` file; its masses and inertias are scaled by ``mass_scale`` for the
    controller's model.

    Parameters
    ----------
    **kwargs
        pythonfmu's ``Fmi2Slave`` arguments (``instance_name``, ``resources``, ...; see
        :class:`fmus.shell.Shell`).

    Examples
    --------
    What the build ships pre-built, and the port table's "no direct feedthrough":

    >>> sorted(FUNCTIONS)
    ['ntsm', 'trajectory_step_2']
    >>> [p.name for p in TRAJECTORY.by_causality("output") if p.depends_on]
    []
    """

    spec = SPEC
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)
    interpolates_inputs = True

    def setup(self) -> None:
        self._ntsm_fn, self.loaded_how = load_function(self.resources, "ntsm", FUNCTIONS["ntsm"])
        self._steps: dict[int, ca.Function] = {}

    def _step_function(self, ik_substeps: int) -> ca.Function:
        if ik_substeps not in self._steps:
            fn, how = load_function(
                self.resources, _step_name(ik_substeps),
                partial(trajectory_step, ik_substeps, CHAIN),
            )
            self._steps[ik_substeps] = fn
            self.log_info(f"trajectory step ({ik_substeps} IK substeps) {how}", "logParameters")
        return self._steps[ik_substeps]

    def make_component(self):
        from controllers.ik import IkParameters
        from controllers.ntsm import NtsmParameters
        from controllers.scenario import perturbed_dynamics
        from controllers.trajectory import TrajectoryController as Controller
        v = self.values
        name = v["robot"][0]
        try:
            robot = resolve_robot(name, EMBEDDED)
        except Exception as exc:
            raise ValueError(f"robot = {name!r}: {exc}") from None
        if robot.n != JOINTS:
            raise ValueError(f"robot = {name!r} has {robot.n} joints; this FMU has {JOINTS}")
        scale = float(v["mass_scale"][0])
        if scale != 1.0:
            try:
                robot = perturbed_dynamics(robot, scale)
            except ValueError as exc:
                raise ValueError(f"mass_scale = {scale!r}: {exc}") from None
        params = NtsmParameters(
            JOINTS,
            lambda1=v["lambda1"].copy(),
            lambda2=v["lambda2"].copy(),
            ratio=float(v["ratio"][0]),
            mu=float(v["mu"][0]),
            eta=v["eta"].copy(),
            beta=v["beta"].copy(),
            delta=v["delta"].copy(),
            switching=v["switching"][0],
        )
        ik = IkParameters(
            damping=float(v["ik_damping"][0]),
            gain=float(v["ik_gain"][0]),
            k_null=float(v["ik_k_null"][0]),
            k_limit=float(v["ik_k_limit"][0]),
            margin=float(v["ik_margin"][0]),
            q_rest=v["ik_q_rest"].copy(),
            substeps=int(v["ik_substeps"][0]),
        )
        return Controller(
            robot,
            params,
            ik,
            q0=v["q0"].copy(),
            step_fn=self._step_function(ik.substeps),
            ntsm_fn=self._ntsm_fn,
        )
