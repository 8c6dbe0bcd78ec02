"""ImpedanceController FMU: :class:`controllers.components.ImpedanceComponent` (the IOIC of
:mod:`controllers.ioic` plus the reference integrator), the same object the monolithic
simulation steps.

Ports: :data:`fmus.controller_ports.IMPEDANCE` (docs/architecture.md, "The HRI scenario"). The
nominal human, the cost, the initial gain and the exploration amplitude are per task axis. At
``t_k``: ``X = [x_d - x, v_d - v, f]`` per axis,
``u_e = IOIC.step(t_k, X)``, ``a_r = a_d - u_e`` held and integrated exactly over the step; the
outputs are the values at ``t_k + h`` (no direct feedthrough). State: the IOIC's complete state
(learning buffers, interval index, phase, iteration history, blend start, exploration tones) and
the reference integrator, from ``IoicController.get_state``. Derivatives
(``canInterpolateInputs``, ``maxOutputDerivativeOrder`` 1): with input derivatives ``a_r`` ramps
over the step and is integrated exactly; ``x_r``, ``v_r``, ``a_r`` give their derivatives
(:class:`~controllers.components.ImpedanceComponent`).
"""

from __future__ import annotations

# First: checks that the host's Python has numpy and casadi before anything loads them.
import fmus.lifetime  # noqa: F401

# isort: split
import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from fmus.component_shell import ComponentShell
from fmus.controller_ports import IMPEDANCE

#: Packages of the project this FMU imports (bundled in its resources by the build).
PACKAGES = ("plant", "controllers", "fmus")
#: No CasADi functions to pre-build: the IOIC is numpy linear algebra.
FUNCTIONS: dict = {}


class ImpedanceController(ComponentShell):
    """FMU shell of the IOIC outer loop; IOIC messages (e.g. learning failed on an axis and K0
    is kept) are logged as warnings after the step.

    Parameters
    ----------
    **kwargs
        pythonfmu's ``Fmi2Slave`` arguments (``instance_name``, ``resources``, ...; see
        :class:`fmus.shell.Shell`).

    Examples
    --------
    In-process with the default parameters: no output depends directly on an input, and after
    initialisation the reference starts at rest at ``x0``.

    >>> import numpy as np
    >>> [p.name for p in IMPEDANCE.by_causality("output") if p.depends_on]
    []
    >>> fmu = ImpedanceController(instance_name="ioic")
    >>> fmu.setup_experiment(0.0, None, None)
    >>> fmu.enter_initialization_mode()
    >>> fmu.exit_initialization_mode()
    >>> bool(np.array_equal(fmu.values["x_r"], fmu.values["x0"])), fmu.values["v_r"].tolist()
    (True, [0.0, 0.0, 0.0])
    """

    spec = IMPEDANCE
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)
    interpolates_inputs = True
    max_output_derivative_order = 1

    def make_component(self):
        from controllers.components import ImpedanceComponent
        from controllers.ioic import AxisParameters, ExplorationParameters, IoicParameters

        v = self.values

        def scalar(name):
            return float(v[name][0])

        def integer(name):
            return int(v[name][0])

        axes = tuple(
            AxisParameters(
                K_h=float(v["K_h"][i]),
                K_f=float(v["K_f"][i]),
                K_c=float(v["K_c"][i]),
                Q=np.diag(v["Q"][3 * i : 3 * i + 3]),
                R=float(v["R"][i]),
                K0=v["K0"][3 * i : 3 * i + 3].copy(),
            )
            for i in range(3)
        )
        exploration = ExplorationParameters(
            amplitude=tuple(float(a) for a in v["exploration_amplitude"]),
            band=(scalar("band_min"), scalar("band_max")),
            n_tones=integer("n_tones"),
            seed=integer("seed"),
        )
        params = IoicParameters(
            axes=axes,
            interval=scalar("interval"),
            n_intervals=integer("n_intervals"),
            exploration=exploration,
            T_s=scalar("T_s"),
            tol=scalar("tol"),
            max_iter=integer("max_iter"),
            iterations_per_step=integer("iterations_per_step"),
            rank_rtol=scalar("rank_rtol"),
            residual_tol=scalar("residual_tol"),
            cond_warn=scalar("cond_warn"),
        )
        return ImpedanceComponent(params, v["x0"].copy())

    def step(self, t: float, h: float) -> None:
        super().step(t, h)
        messages = self.component.ioic.messages
        while messages:  # e.g. learning failed on an axis and K0 is kept
            self.log_warning(messages.pop(0))
