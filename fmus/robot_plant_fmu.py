"""RobotPlant FMU: :func:`plant.plant_model.plant_step_function` and the tool outputs of
:func:`controllers.components.plant_output_function`, from pre-built CasADi functions.

Ports: :data:`fmus.ports.ROBOT_PLANT` (a 6-joint robot; docs/architecture.md, "The HRI
scenario"). Parameters ``robot`` (catalog name or ``.toml`` path, :func:`plant.catalog.load_robot`),
``q0``, ``qd0``, ``substeps``. Inputs ``tau``, ``f_ext``, ``tau_d`` are held over the step; the
step is ``plant_step_function(6, substeps)`` — the very function
:class:`controllers.components.PlantComponent` calls, shipped pre-built for the default
``substeps = 4`` (other values build it at initialisation, ~0.2 s). Outputs ``q``, ``qd``, the
tool position ``x``, velocity ``v`` and orientation ``R_ee`` (row-major) are the values at the
end of the step (no direct feedthrough). Internal state: ``[q; qd]`` (the outputs) and the
robot's packed dynamic parameters ``p_dyn``.
"""

from __future__ import annotations

from functools import cache, partial
from typing import Any

import casadi as ca
import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from fmus.functions import BufferedFunction, load_function
from fmus.ports import PLANT_JOINTS, ROBOT_PLANT
from fmus.shell import Shell

#: Packages of the project this FMU imports (bundled in its resources by the build).
PACKAGES = ("plant", "controllers", "fmus")
DEFAULT_SUBSTEPS = 4


def plant_step(substeps: int, n: int = PLANT_JOINTS) -> ca.Function:
    """``plant_step_function(n, substeps)`` (plant.plant_model), named by its substeps."""
    from plant.plant_model import plant_step_function

    return plant_step_function(n, substeps)


def plant_output(n: int = PLANT_JOINTS) -> ca.Function:
    """``plant_output(x=[q; qd], p_kin) -> (x_tool, v_tool)`` of controllers.components."""
    from controllers.components import plant_output_function

    return plant_output_function(n)


@cache
def plant_orientation(n: int = PLANT_JOINTS) -> ca.Function:
    """``plant_orientation(q, p_kin) -> R (9, row-major)`` from plant.kinematics.fk_function."""
    from plant.kinematics import fk_function
    from plant.robot import n_kinematic_parameters

    q = ca.SX.sym("q", n)
    p_kin = ca.SX.sym("p_kin", n_kinematic_parameters(n))
    R_rows = ca.densify(ca.vec(fk_function(n)(q, p_kin)[0:3, 0:3].T))
    return ca.Function("plant_orientation", [q, p_kin], [R_rows], ["q", "p_kin"], ["R"])


def _step_name(substeps: int) -> str:
    return f"plant_step_{substeps}"


#: Functions shipped pre-built in the FMU's resources (file name -> builder).
FUNCTIONS = {
    "plant_step_4": partial(plant_step, DEFAULT_SUBSTEPS),
    "plant_output": plant_output,
    "plant_orientation": plant_orientation,
}


def check_robot(name_or_path: str, n: int) -> tuple[Any, list[str]]:
    """Load the robot; returns ``(robot or None, problems)`` naming the parameter ``robot``."""
    from plant.catalog import load_robot

    try:
        robot = load_robot(name_or_path)
    except Exception as exc:  # unknown name, unreadable or invalid file (negative mass, ...)
        return None, [f"robot = {name_or_path!r}: {exc}"]
    problems = []
    if robot.n != n:
        problems.append(f"robot = {name_or_path!r} has {robot.n} joints; this FMU has {n}")
    elif not robot.has_dynamics:
        problems.append(f"robot = {name_or_path!r} has no [dynamics] (masses, inertias)")
    return robot, problems


class RobotPlant(Shell):
    """FMU shell of the rigid-body robot plant."""

    spec = ROBOT_PLANT
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)

    def setup(self) -> None:
        out, self.loaded_how = load_function(self.resources, "plant_output", plant_output)
        rot, _ = load_function(self.resources, "plant_orientation", plant_orientation)
        self._out = BufferedFunction(out)
        self._rot = BufferedFunction(rot)
        self._step: BufferedFunction | None = None
        self._p_dyn = np.zeros(0)

    def check_parameters(self) -> list[str]:
        v = self.values
        robot, problems = check_robot(v["robot"][0], PLANT_JOINTS)
        for name in ("q0", "qd0"):
            for scalar, value in zip(ROBOT_PLANT.port(name).scalar_names(), v[name], strict=True):
                if not np.isfinite(value):
                    problems.append(f"{scalar} = {float(value)!r}, expected a finite number")
        if v["substeps"][0] < 1:
            problems.append(f"substeps = {int(v['substeps'][0])}, expected an integer >= 1")
        if not problems:
            self._robot = robot
            if not robot.in_limits(v["q0"]):
                self.log_info(
                    f"q0 = {v['q0'].tolist()} rad is outside the joint limits of {robot.name}",
                    "logParameters",
                )
        return problems

    def _load_step(self, substeps: int) -> None:
        fn, how = load_function(self.resources, _step_name(substeps), partial(plant_step, substeps))
        self._step = BufferedFunction(fn)
        self._step_substeps = substeps
        self.log_info(f"plant step ({substeps} substeps) {how}", "logParameters")

    def initialize(self) -> None:
        v = self.values
        substeps = int(v["substeps"][0])
        if self._step is None or self._step_substeps != substeps:
            self._load_step(substeps)
        self._p_dyn = self._robot.dynamic_parameters()
        v["q"][:] = v["q0"]
        v["qd"][:] = v["qd0"]
        self._update_outputs()

    def _update_outputs(self) -> None:
        v = self.values
        n_kin = self._out.inputs[1].size
        self._out.inputs[0][:PLANT_JOINTS] = v["q"]
        self._out.inputs[0][PLANT_JOINTS:] = v["qd"]
        self._out.inputs[1][:] = self._p_dyn[:n_kin]
        self._out()
        v["x"][:] = self._out.outputs[0]
        v["v"][:] = self._out.outputs[1]
        self._rot.inputs[0][:] = v["q"]
        self._rot.inputs[1][:] = self._p_dyn[:n_kin]
        self._rot()
        v["R_ee"][:] = self._rot.outputs[0]

    def step(self, t: float, h: float) -> None:
        v = self.values
        b = self._step
        n = PLANT_JOINTS
        b.inputs[0][:n] = v["q"]
        b.inputs[0][n:] = v["qd"]
        b.inputs[1][:n] = v["tau"]
        b.inputs[1][n : n + 6] = v["f_ext"]
        b.inputs[1][n + 6 :] = v["tau_d"]
        b.inputs[2][:] = self._p_dyn
        b.inputs[3][0] = h
        b()
        v["q"][:] = b.outputs[0][:n]
        v["qd"][:] = b.outputs[0][n:]
        self._update_outputs()

    def internal_state(self) -> dict[str, Any]:
        return {"p_dyn": self._p_dyn.copy()}

    def set_internal_state(self, state: dict[str, Any]) -> None:
        self._p_dyn = np.array(state["p_dyn"], dtype=float)
        substeps = int(self.values["substeps"][0])
        if self._step is None or self._step_substeps != substeps:
            self._load_step(substeps)
