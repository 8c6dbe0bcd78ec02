"""JointDisturbance FMU: :class:`plant.blocks.DisturbanceComponent` over a
:class:`controllers.scenario.Disturbance` (a bounded sum of sinusoids per joint).

Ports: :data:`fmus.ports.DISTURBANCE`. No inputs; the output ``tau_d`` [N·m] is the signal at
the end of the step (at the start time after initialisation), so a plant that samples and holds
it sees ``tau_d(t_k)`` over ``[t_k, t_k + h]``. Its clock is the FMI time (absolute).
"""

from __future__ import annotations

# First: checks that the host's Python has numpy and casadi before anything loads them.
import fmus.lifetime  # noqa: F401

# isort: split
import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from fmus.component_shell import ComponentShell
from fmus.ports import DISTURBANCE, PLANT_JOINTS
from fmus.shell import _guarded

#: Packages of the project this FMU imports (bundled in its resources by the build).
PACKAGES = ("plant", "controllers", "fmus")
FUNCTIONS: dict = {}


class JointDisturbance(ComponentShell):
    """FMU shell of the bounded joint disturbance signal.

    Parameters
    ----------
    **kwargs
        pythonfmu's ``Fmi2Slave`` arguments (``instance_name``, ``resources``, ...; see
        :class:`fmus.shell.Shell`).

    Examples
    --------
    In-process (no FMU build): a negative amplitude is refused with the variable's FMI name; with
    the defaults (two tones) the signal stays within twice each joint's amplitude.

    >>> import numpy as np
    >>> from fmus.shell import FmuParameterError
    >>> fmu = JointDisturbance(instance_name="d")
    >>> fmu.setup_experiment(0.0, None, None)
    >>> fmu.enter_initialization_mode()
    >>> fmu.values["amplitude"][1] = -1.0
    >>> try:
    ...     fmu.exit_initialization_mode()
    ... except FmuParameterError as exc:
    ...     print(exc)
    amplitude[2] = -1.0, expected a finite number >= 0
    >>> fmu = JointDisturbance(instance_name="d")
    >>> fmu.setup_experiment(0.0, None, None)
    >>> fmu.enter_initialization_mode()
    >>> fmu.exit_initialization_mode()
    >>> bound = 2 * fmu.values["amplitude"]
    >>> inside = []
    >>> for k in range(100):
    ...     stepped = fmu.do_step(0.01 * k, 0.01)
    ...     inside.append(stepped and bool(np.all(abs(fmu.values["tau_d"]) <= bound)))
    >>> all(inside)
    True
    """

    spec = DISTURBANCE
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)

    def setup(self) -> None:
        self._t0 = 0.0

    @_guarded
    def setup_experiment(self, start_time: float, *args) -> None:
        super().setup_experiment(start_time, *args)
        self._t0 = float(start_time)

    def extra_checks(self) -> list[str]:
        v = self.values
        problems = []
        for name in ("amplitude", "omega"):
            for scalar, value in zip(DISTURBANCE.port(name).scalar_names(), v[name], strict=True):
                if not (np.isfinite(value) and value >= 0):
                    problems.append(f"{scalar} = {float(value)!r}, expected a finite number >= 0")
        return problems

    def make_component(self):
        from controllers.scenario import Disturbance
        from plant.blocks import DisturbanceComponent

        v = self.values
        signal = Disturbance(
            amplitude=v["amplitude"].copy(), omega=v["omega"].copy(), seed=int(v["seed"][0])
        )
        return DisturbanceComponent(signal, PLANT_JOINTS, t0=self._t0)
