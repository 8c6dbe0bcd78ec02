"""RobotPlant FMU: :class:`plant.blocks.PlantComponent` (the robot plant of
:func:`plant.plant_model.plant_step_function`, tool outputs of
:func:`plant.blocks.plant_output_function`), the same object the monolithic
simulation steps, with its functions loaded pre-built from the FMU's resources.

Ports: :data:`fmus.ports.ROBOT_PLANT` (a 6-joint robot; docs/architecture.md, "The HRI
scenario"), or those of the robot the FMU was built for (:mod:`fmus.embedded`, sized to its
joints). Parameters ``robot`` (the embedded robot's name, a catalog name or a ``.toml`` path,
:func:`fmus.embedded.resolve_robot`),
``q0``, ``qd0``, ``substeps``. Inputs ``tau``, ``f_ext``, ``tau_d`` are held over the step; the
step is ``plant_step_function(6, substeps)``, shipped compiled for ``substeps`` 1 and 4 (the HRI
scenario at 1 ms and 10 ms; other values build it at initialisation, ~0.2 s, and run it
interpreted unless the user's :mod:`plant.compiled` cache has it). Outputs ``q``, ``qd``, the
tool position ``x``, velocity ``v`` (the component's) and orientation ``R_ee`` (row-major, from
:func:`plant.kinematics.fk_function`) are the values at the end of the step (no direct
feedthrough). State: the component's (``[q; qd]`` and its ports). Output derivatives
(``maxOutputDerivativeOrder`` 1): ``q`` -> ``qd``, ``x`` -> ``v``, ``qd`` -> the acceleration of
:func:`plant.plant_model.plant_ode_function` at the current state and inputs, ``v`` -> the tool
acceleration (:func:`plant.blocks.plant_tool_acceleration_function`); ``R_ee`` has none.
"""

from __future__ import annotations

# First: checks that the host's Python has numpy and casadi before anything loads them.
import fmus.lifetime  # noqa: F401

# isort: split
from functools import cache, partial
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from fmus.component_shell import ComponentShell
from fmus.embedded import chain_spec, embedded_robot, resolve_robot
from fmus.functions import load_function
from fmus.ports import PLANT_JOINTS, ROBOT_PLANT, embedded_plant_spec

#: Packages of the project this FMU imports (bundled in its resources by the build).
PACKAGES = ("plant", "fmus")
DEFAULT_SUBSTEPS = 4
#: Substeps whose plant step is shipped pre-built (10 ms and 1 ms HRI scenarios).
SHIPPED_SUBSTEPS = (1, 4)
#: The robot this FMU was built for (``None``: the catalog's 6-joint FMU).
EMBEDDED = embedded_robot(Path(__file__).parent)
#: The FMU's ports.
SPEC = ROBOT_PLANT if EMBEDDED is None else embedded_plant_spec(EMBEDDED)
#: The FMU's joints.
JOINTS = SPEC.port("tau").length
#: The chain the functions are built for: the joint count (DH) or the embedded robot's structure.
CHAIN = chain_spec(EMBEDDED) if EMBEDDED is not None else JOINTS


def plant_step(substeps: int, n: Any = PLANT_JOINTS) -> ca.Function:
    """``plant_step_function(n, substeps)`` (plant.plant_model), named by its substeps.

    Parameters
    ----------
    substeps : int
        Integrator substeps per communication step.
    n : int or plant.structure.ChainStructure, optional
        The chain: a joint count (DH) or a structure (default :data:`fmus.ports.PLANT_JOINTS`).

    Returns
    -------
    casadi.Function
        The plant step (shipped pre-built for :data:`SHIPPED_SUBSTEPS`).
    """
    from plant.plant_model import plant_step_function

    return plant_step_function(n, substeps)


def plant_output(n: Any = PLANT_JOINTS) -> ca.Function:
    """``plant_output(x=[q; qd], p_kin) -> (x_tool, v_tool)`` of plant.blocks.

    Parameters
    ----------
    n : int or plant.structure.ChainStructure, optional
        The chain: a joint count (DH) or a structure (default :data:`fmus.ports.PLANT_JOINTS`).

    Returns
    -------
    casadi.Function
        Tool position [m] and velocity [m/s] from the state ``[q; qd]`` [rad, rad/s].
    """
    from plant.blocks import plant_output_function

    return plant_output_function(n)


@cache
def plant_orientation(n: Any = PLANT_JOINTS) -> ca.Function:
    """``plant_orientation(q, p_kin) -> R (9, row-major)`` from plant.kinematics.fk_function.

    Parameters
    ----------
    n : int or plant.structure.ChainStructure, optional
        The chain: a joint count (DH) or a structure (default :data:`fmus.ports.PLANT_JOINTS`).

    Returns
    -------
    casadi.Function
        The tool rotation, row by row, from model angles [rad] and the packed ``p_kin``.
    """
    from plant.kinematics import fk_function
    from plant.structure import as_structure

    chain = as_structure(n)
    q = ca.SX.sym("q", chain.n)
    p_kin = ca.SX.sym("p_kin", chain.n_kinematic_parameters)
    R_rows = ca.densify(ca.vec(fk_function(n)(q, p_kin)[0:3, 0:3].T))
    return ca.Function("plant_orientation", [q, p_kin], [R_rows], ["q", "p_kin"], ["R"])


def _step_name(substeps: int) -> str:
    return f"plant_step_{substeps}"


def functions_for(n: Any) -> dict:
    """The functions a RobotPlant FMU of a chain ships pre-built.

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
        **{_step_name(k): partial(plant_step, k, n) for k in SHIPPED_SUBSTEPS},
        "plant_output": partial(plant_output, n),
        "plant_orientation": partial(plant_orientation, n),
    }


#: Functions shipped pre-built in the FMU's resources (file key -> builder).
FUNCTIONS = functions_for(CHAIN)


def check_robot(name_or_path: str, n: int, embedded: Any = None) -> tuple[Any, list[str]]:
    """Load the robot of the ``robot`` parameter and check it fits the FMU.

    Parameters
    ----------
    name_or_path : str
        The embedded robot's name, a catalog name or a ``.toml`` path
        (:func:`fmus.embedded.resolve_robot`).
    n : int
        The FMU's number of joints.
    embedded : plant.robot.Robot or None, optional
        The FMU's embedded robot (default ``None``: none).

    Returns
    -------
    robot : plant.robot.Robot or None
        The robot (``None`` when it cannot be loaded).
    problems : list of str
        Messages naming the parameter ``robot``: unloadable, wrong joint count, or no
        ``[dynamics]``; empty when it fits.

    Examples
    --------
    The ``robot`` parameter is checked when the parameters are: the FMU has 6 joints.

    >>> robot, problems = check_robot("kr5_arc", PLANT_JOINTS)
    >>> robot.name, problems
    ('kr5_arc', [])
    >>> check_robot("planar2", PLANT_JOINTS)[1]
    ["robot = 'planar2' has 2 joints; this FMU has 6"]
    """
    try:
        robot = resolve_robot(name_or_path, embedded)
    except Exception as exc:  # unknown name, unreadable or invalid file (negative mass, ...)
        return None, [f"robot = {name_or_path!r}: {exc}"]
    problems = []
    if robot.n != n:
        problems.append(f"robot = {name_or_path!r} has {robot.n} joints; this FMU has {n}")
    elif not robot.has_dynamics:
        problems.append(f"robot = {name_or_path!r} has no [dynamics] (masses, inertias)")
    return robot, problems


class RobotPlant(ComponentShell):
    """FMU shell of the rigid-body robot plant (wraps PlantComponent 1:1, plus ``R_ee``).

    A ``q0`` outside the robot's joint limits is allowed and logged under ``logParameters``.

    Parameters
    ----------
    **kwargs
        pythonfmu's ``Fmi2Slave`` arguments (``instance_name``, ``resources``, ...; see
        :class:`fmus.shell.Shell`).
    """

    spec = SPEC
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)
    max_output_derivative_order = 1

    def setup(self) -> None:
        from plant.compiled import BufferedCall

        self._out_fn, self.loaded_how = load_function(
            self.resources, "plant_output", FUNCTIONS["plant_output"]
        )
        rot, _ = load_function(self.resources, "plant_orientation", FUNCTIONS["plant_orientation"])
        self._rot = BufferedCall(rot)
        self._steps: dict[int, ca.Function] = {}
        self._robot = None
        self._rate = None  # plant_tool_acceleration, built at the first derivative asked

    def extra_checks(self) -> list[str]:
        v = self.values
        robot, problems = check_robot(v["robot"][0], JOINTS, EMBEDDED)
        for name in ("q0", "qd0"):
            for scalar, value in zip(SPEC.port(name).scalar_names(), v[name], strict=True):
                if not np.isfinite(value):
                    problems.append(f"{scalar} = {float(value)!r}, expected a finite number")
        if v["substeps"][0] < 1:
            problems.append(f"substeps = {int(v['substeps'][0])}, expected an integer >= 1")
        if not problems:
            self._robot = (v["robot"][0], robot)
            if not robot.in_limits(v["q0"]):
                self.log_info(
                    f"q0 = {v['q0'].tolist()} rad is outside the joint limits of {robot.name}",
                    "logParameters",
                )
        return problems

    def _step_function(self, substeps: int) -> ca.Function:
        if substeps not in self._steps:
            fn, how = load_function(
                self.resources, _step_name(substeps), partial(plant_step, substeps, CHAIN)
            )
            self._steps[substeps] = fn
            self.log_info(f"plant step ({substeps} substeps) {how}", "logParameters")
        return self._steps[substeps]

    def make_component(self):
        from plant.blocks import PlantComponent

        v = self.values
        if self._robot is None or self._robot[0] != v["robot"][0]:  # e.g. restoring a state
            problems = self.extra_checks()
            if problems:
                raise ValueError("; ".join(problems))
        substeps = int(v["substeps"][0])
        return PlantComponent(
            self._robot[1],
            v["q0"].copy(),
            v["qd0"].copy(),
            substeps=substeps,
            step_fn=self._step_function(substeps),
            output_fn=self._out_fn,
        )

    def _copy_outputs(self) -> None:
        super()._copy_outputs()
        r = self._rot
        r.args[0][:] = self.component.state[:JOINTS]
        r.args[1][:] = self.component._out.args[1]
        r()
        self.values["R_ee"][:] = r.res[0]

    def output_derivatives(self) -> dict[str, np.ndarray]:
        """Those of the block (``q``, ``qd``, ``x``) and of ``v``, the tool acceleration
        (:func:`plant.blocks.plant_tool_acceleration_function` along ``[qd; qdd]``, as
        RobotPlantNative); ``R_ee`` has none.

        Returns
        -------
        dict of str to numpy.ndarray
            Output port -> its first time derivative.
        """
        from plant.blocks import plant_tool_acceleration_function
        from plant.compiled import BufferedCall

        out = super().output_derivatives()
        if not out:
            return out
        if self._rate is None:
            self._rate = BufferedCall(plant_tool_acceleration_function(CHAIN))
        rate = self._rate
        rate.args[0][:] = self.component.state
        rate.args[1][:JOINTS] = out["q"]
        rate.args[1][JOINTS:] = out["qd"]
        rate.args[2][:] = self.component._out.args[1]
        rate()
        return {**out, "v": rate.res[0].copy()}
