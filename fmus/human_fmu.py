"""Human FMU: :class:`plant.blocks.HumanComponent` (the human arm of
:mod:`plant.human`, RK4 via :mod:`plant.integrators`) following a
:class:`controllers.scenario.TaskTrajectory`.

Ports: :data:`fmus.ports.HUMAN` (docs/architecture.md, "The HRI scenario"). Input ``x`` [m] is
held over the step; the force ``f`` and the trajectory ``x_d, v_d, a_d`` are the values at the
end of the step (no direct feedthrough). The trajectory clock starts at the experiment's start
time. State: the component's state (``f``, the held input, the trajectory outputs).
``canInterpolateInputs``: given the derivative of ``x`` the human holds the extrapolated
position at the middle of the step; ``maxOutputDerivativeOrder`` 1: ``f`` (its rate from the
model's equation), ``x_d``, ``v_d``, ``a_d`` (:class:`plant.blocks.HumanComponent`).
"""

from __future__ import annotations

# First: checks that the host's Python has numpy and casadi before anything loads them.
import fmus.lifetime  # noqa: F401

# isort: split
from functools import partial

import casadi as ca
import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from fmus.component_shell import ComponentShell
from fmus.functions import load_function
from fmus.ports import HUMAN
from fmus.shell import _guarded

#: Packages of the project this FMU imports (bundled in its resources by the build).
PACKAGES = ("plant", "controllers", "fmus")
#: Substeps whose human step is shipped pre-built (the HRI scenario at 1 ms and 10 ms).
SHIPPED_SUBSTEPS = (1, 4)


def human_step(substeps: int) -> ca.Function:
    """``plant.blocks.human_step_function(substeps)``.

    Parameters
    ----------
    substeps : int
        RK4 substeps per communication step.

    Returns
    -------
    casadi.Function
        The human step (shipped pre-built for :data:`SHIPPED_SUBSTEPS`).
    """
    from plant.blocks import human_step_function

    return human_step_function(substeps)


def _step_name(substeps: int) -> str:
    return f"human_step_{substeps}"


def task_trajectory() -> ca.Function:
    """``controllers.components.task_trajectory_function()`` (the task trajectory x_d(t)).

    Returns
    -------
    casadi.Function
        ``(t, c, A, omega, T_ramp) -> (x_d, v_d, a_d)``: at time ``t`` [s] the desired
        task position [m], velocity [m/s] and acceleration [m/s²].
    """
    from controllers.components import task_trajectory_function

    return task_trajectory_function()


#: Functions shipped pre-built in the FMU's resources (file key -> builder).
FUNCTIONS = {
    **{_step_name(k): partial(human_step, k) for k in SHIPPED_SUBSTEPS},
    "task_trajectory": task_trajectory,
}


class Human(ComponentShell):
    """FMU shell of the human arm model (Liu et al. 2025, eq. 2) with its task trajectory.

    Parameters
    ----------
    **kwargs
        pythonfmu's ``Fmi2Slave`` arguments (``instance_name``, ``resources``, ...; see
        :class:`fmus.shell.Shell`).

    Examples
    --------
    In-process with the default parameters: the task trajectory starts at rest at its centre
    (its ramp starts at zero) and the force starts at ``f0``.

    >>> import numpy as np
    >>> fmu = Human(instance_name="h")
    >>> fmu.setup_experiment(0.0, None, None)
    >>> fmu.enter_initialization_mode()
    >>> fmu.exit_initialization_mode()
    >>> bool(np.allclose(fmu.values["x_d"], fmu.values["center"])), fmu.values["v_d"].tolist()
    (True, [0.0, 0.0, 0.0])
    >>> bool(np.array_equal(fmu.values["f"], fmu.values["f0"]))
    True
    """

    spec = HUMAN
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)
    interpolates_inputs = True
    max_output_derivative_order = 1

    def setup(self) -> None:
        self._t0 = 0.0
        self._steps: dict[int, ca.Function] = {}
        self._trajectory_fn, _ = load_function(self.resources, "task_trajectory", task_trajectory)

    def _step_function(self, substeps: int) -> ca.Function:
        if substeps not in self._steps:
            fn, how = load_function(
                self.resources, _step_name(substeps), partial(human_step, substeps)
            )
            self._steps[substeps] = fn
            self.log_info(f"human step ({substeps} substeps) {how}", "logParameters")
        return self._steps[substeps]

    @_guarded
    def setup_experiment(self, start_time: float, *args) -> None:
        super().setup_experiment(start_time, *args)
        self._t0 = float(start_time)

    def extra_checks(self) -> list[str]:
        v = self.values
        problems = []
        for name, strict in (("K_h", True), ("K_f", True), ("K_c", False)):
            for scalar, value in zip(HUMAN.port(name).scalar_names(), v[name], strict=True):
                if not np.isfinite(value) or (value <= 0 if strict else value < 0):
                    rel = "> 0" if strict else ">= 0"
                    problems.append(f"{scalar} = {float(value)!r}, expected a finite number {rel}")
        if v["substeps"][0] < 1:
            problems.append(f"substeps = {int(v['substeps'][0])}, expected an integer >= 1")
        return problems

    def make_component(self):
        from controllers.components import buffered_trajectory
        from controllers.scenario import TaskTrajectory
        from plant.blocks import HumanComponent

        v = self.values
        trajectory = TaskTrajectory(
            center=v["center"].copy(),
            amplitude=float(v["amplitude"][0]),
            period=float(v["period"][0]),
            ramp=float(v["ramp"][0]),
        )
        return HumanComponent(
            v["K_h"].copy(),
            v["K_f"].copy(),
            v["K_c"].copy(),
            buffered_trajectory(trajectory, self._trajectory_fn),
            f0=v["f0"].copy(),
            t0=self._t0,
            substeps=int(v["substeps"][0]),
            step_fn=self._step_function(int(v["substeps"][0])),
        )
