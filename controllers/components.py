"""Step-wise blocks of the HRI controllers without FMI: the impedance controller and the
buffered task trajectory the human block follows.

:class:`ImpedanceComponent` follows the block contract of :mod:`plant.blocks` (sample and hold,
named float ports laid out from :data:`controllers.signals.IMPEDANCE_INPUTS` /
:data:`~controllers.signals.IMPEDANCE_OUTPUTS`, state as plain data), so the ImpedanceController
FMU wraps it 1:1. It wraps :class:`controllers.ioic.IoicController` (the outer loop, eqs. 1-10)
with the reference integrator that turns its ``u_e`` into the robot's Cartesian reference:
``a_r = a_d - u_e`` held over the step and integrated exactly,
``x_r(t+h) = x_r + v_r h + a_r h²/2``, ``v_r(t+h) = v_r + a_r h``.

:func:`buffered_trajectory` gives :class:`plant.blocks.HumanComponent` its trajectory callable:
a :class:`controllers.scenario.TaskTrajectory` evaluated on buffers through its own CasADi
function (:func:`task_trajectory_function`), the same numbers as calling it.

Examples
--------
>>> import numpy as np
>>> from controllers.components import buffered_trajectory
>>> from controllers.scenario import TaskTrajectory
>>> trajectory = TaskTrajectory(center=np.array([0.5, 0.0, 0.3]))
>>> x_d, v_d, a_d = buffered_trajectory(trajectory)(0.0)
>>> x_d.tolist(), v_d.tolist()
([0.5, 0.0, 0.3], [0.0, 0.0, 0.0])
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from controllers.ioic_model import impedance_functions
from controllers.signals import IMPEDANCE_INPUTS, IMPEDANCE_OUTPUTS
from plant.blocks import SampleHoldBlock, check_function
from plant.compiled import BufferedCall

if TYPE_CHECKING:  # controllers.ioic imports python-control (~1 s): only where it is needed
    from controllers.ioic import IoicParameters

__all__ = [
    "BufferedTaskTrajectory",
    "ImpedanceComponent",
    "buffered_trajectory",
    "task_trajectory_function",
]


def task_trajectory_function() -> ca.Function:
    """The CasADi function a :class:`controllers.scenario.TaskTrajectory` evaluates.

    Returns
    -------
    task_trajectory : casadi.Function
        ``task_trajectory(t [s], c [m], A [m], omega [rad/s], T_ramp [s]) -> (x_d [m],
        v_d [m/s], a_d [m/s²])`` (:func:`controllers.scenario.task_function`).
    """
    from controllers.scenario import task_function

    return task_function()


class BufferedTaskTrajectory:
    """A task trajectory evaluated through ``Function.buffer``.

    The same CasADi function with the same arguments as
    :meth:`controllers.scenario.TaskTrajectory.__call__` (so the same numbers), without its
    per-call numpy/DM conversions (~40 µs). Calling it returns the same three arrays each time,
    overwritten in place.

    Parameters
    ----------
    trajectory : controllers.scenario.TaskTrajectory
        The trajectory (centre [m], amplitude [m], period [s], ramp [s]).
    fn : casadi.Function
        :func:`task_trajectory_function` or a pre-built (compiled) version of it.

    Raises
    ------
    ValueError
        When ``fn`` does not have the sizes of :func:`task_trajectory_function`.
    """

    def __init__(self, trajectory: Any, fn: ca.Function) -> None:
        check_function(fn, [1, 3, 1, 1, 1], [3, 2, 2], "task trajectory")
        self._call = BufferedCall(fn)
        a = self._call.args
        a[1][:] = trajectory.center
        a[2][0] = trajectory.amplitude
        a[3][0] = 2 * np.pi / trajectory.period  # as TaskTrajectory.__call__
        a[4][0] = trajectory.ramp
        # outputs may be structurally sparse (x_d's first entry is constant): scatter them
        self._rows = [np.array(fn.sparsity_out(i).row(), dtype=int) for i in range(fn.n_out())]
        self._dense = [np.zeros(fn.size1_out(i)) for i in range(fn.n_out())]
        self._jerk: BufferedCall | None = None  # task_jerk_function, built when first asked

    def jerk(self, t: float) -> np.ndarray:
        """``da_d/dt`` [m/s³] at time ``t`` [s] (:func:`controllers.scenario.task_jerk_function`).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        numpy.ndarray
            3 values (a new array).
        """
        if self._jerk is None:
            from controllers.scenario import task_jerk_function

            fn = task_jerk_function()
            self._jerk = BufferedCall(fn)
            self._jerk_rows = np.array(fn.sparsity_out(0).row(), dtype=int)
            for k in (1, 2, 3, 4):
                self._jerk.args[k][:] = self._call.args[k]
        self._jerk.args[0][0] = t
        self._jerk()
        out = np.zeros(3)
        out[self._jerk_rows] = self._jerk.res[0]  # structurally sparse, as the trajectory
        return out

    def __call__(self, t: float) -> list[np.ndarray]:
        """``[x_d [m], v_d [m/s], a_d [m/s²]]`` at time ``t`` [s].

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        values : list of numpy.ndarray
            Position, velocity and acceleration, 3 values each (reused buffers).
        """
        self._call.args[0][0] = t
        self._call()
        for dense, rows, res in zip(self._dense, self._rows, self._call.res, strict=True):
            dense[rows] = res
        return self._dense


def buffered_trajectory(
    trajectory: Callable[[float], tuple], fn: ca.Function | None = None
) -> Callable[[float], tuple]:
    """The fastest callable giving the same numbers as ``trajectory(t)``.

    Parameters
    ----------
    trajectory : callable
        ``trajectory(t) -> (x_d, v_d, a_d)``; a :class:`controllers.scenario.TaskTrajectory`
        is wrapped in a :class:`BufferedTaskTrajectory`, any other callable is returned as it
        is.
    fn : casadi.Function, optional
        Pre-built :func:`task_trajectory_function` (e.g. compiled); default: built here.

    Returns
    -------
    evaluate : callable
        ``evaluate(t) -> (x_d [m], v_d [m/s], a_d [m/s²])``.

    Raises
    ------
    ValueError
        When ``fn`` does not have the sizes of :func:`task_trajectory_function`.
    """
    from controllers.scenario import TaskTrajectory

    if type(trajectory) is not TaskTrajectory:
        return trajectory
    return BufferedTaskTrajectory(trajectory, task_trajectory_function() if fn is None else fn)


# ---------------------------------------------------------------------------- impedance
class ImpedanceComponent(SampleHoldBlock):
    """ImpedanceController: IOIC (:class:`controllers.ioic.IoicController`) + reference integrator.

    Inputs :data:`controllers.signals.IMPEDANCE_INPUTS` (``x, v, f, x_d, v_d, a_d``, 3 each:
    m, m/s, N, m, m/s, m/s²); outputs :data:`controllers.signals.IMPEDANCE_OUTPUTS` (``x_r, v_r,
    a_r`` the Cartesian reference, ``M_d, B_d, K_d`` the impedance in use, ``phase`` the IOIC
    phase number and ``fallback``, 1 on an axis where learning failed and ``K₀`` is kept, else
    0). At ``t_k``: ``X = [x_d - x, v_d - v, f]`` per axis, ``u_e = IOIC.step(t_k, X)``,
    ``a_r = a_d - u_e`` held and integrated exactly over the step (module docstring). Given
    input derivatives (``input_derivatives``), ``a_r`` ramps over the step with the jerk
    ``j = a_d' - u_e(X')`` (:meth:`jerk`; the gain and the exploration held, as the sample is),
    integrated exactly: ``x_r`` gains ``j h³/6``, ``v_r`` ``j h²/2``, and ``a_r`` is published at
    ``t + h``. Output derivatives: ``x_r' = v_r``, ``v_r' = a_r``, ``a_r' = j``.

    Parameters
    ----------
    params : controllers.ioic.IoicParameters
        The outer loop's parameters (3 task axes).
    x0 : array_like
        Initial reference [m] (the robot's initial tool position), 3 values.

    Raises
    ------
    ValueError
        When ``params`` does not have 3 axes, or the IOIC gain gives no valid impedance.
    """

    name = "ioic"
    input_signals = IMPEDANCE_INPUTS
    output_signals = IMPEDANCE_OUTPUTS
    interpolates_inputs = True
    max_output_derivative_order = 1

    def __init__(self, params: IoicParameters, x0: Any) -> None:
        from controllers.ioic import IoicController

        super().__init__()
        if params.n_axes != 3:
            raise ValueError(f"ioic: the HRI scenario needs 3 task axes, got {params.n_axes}")
        self.ioic = IoicController(params)
        self._gain_seen: np.ndarray | None = None
        self._inverse = BufferedCall(impedance_functions()[2])  # ioic.impedance()'s function
        self.outputs["x_r"][:] = x0
        self._update_impedance()

    def _update_impedance(self) -> None:
        gain = self.ioic.gain
        if self._gain_seen is not None and np.array_equal(gain, self._gain_seen):
            self.outputs["phase"][0] = float(self.ioic.phase)
            self.outputs["fallback"][:] = self.ioic.learning_failed
            return  # impedance unchanged (learning and converged phases): skip the conversion
        self._gain_seen = np.array(gain, dtype=float)
        if not (np.all(np.isfinite(gain)) and np.all(gain[:, 2] > 0)):
            self.ioic.impedance()  # raises the ValueError that says what is wrong
        o, inv = self.outputs, self._inverse
        for axis in range(3):  # = ioic.impedance() (impedance_from_gain), on buffers
            inv.args[0][:] = gain[axis]
            inv()
            o["M_d"][axis], o["B_d"][axis], o["K_d"][axis] = inv.res[0]
        o["phase"][0] = float(self.ioic.phase)
        o["fallback"][:] = self.ioic.learning_failed

    def do_step(self, t: float, h: float) -> None:
        """One IOIC step at ``t`` and the reference integrated to ``t + h``.

        Parameters
        ----------
        t : float
            Start of the step [s].
        h : float
            Step length [s].

        Raises
        ------
        ValueError
            When an input is not finite (naming it).
        """
        self._check_inputs(t)
        i = self.inputs
        X = np.empty((3, 3))
        np.subtract(i["x_d"], i["x"], out=X[:, 0])
        np.subtract(i["v_d"], i["v"], out=X[:, 1])
        X[:, 2] = i["f"]
        u_e = self.ioic.step(t, X)
        o = self.outputs
        a_r = i["a_d"] - u_e
        jerk = self.jerk()
        if not jerk.any():
            o["x_r"][:] = o["x_r"] + o["v_r"] * h + a_r * (h * h / 2)
            o["v_r"][:] = o["v_r"] + a_r * h
            o["a_r"][:] = a_r
        else:
            o["x_r"][:] = o["x_r"] + o["v_r"] * h + a_r * (h * h / 2) + jerk * (h * h * h / 6)
            o["v_r"][:] = o["v_r"] + a_r * h + jerk * (h * h / 2)
            o["a_r"][:] = a_r + jerk * h
        self._update_impedance()

    def jerk(self) -> np.ndarray:
        """``da_r/dt`` [m/s³] from the input derivatives: ``a_d' - u_e'``, ``u_e'`` the feedback
        of the gain in use on ``X' = [x_d' - x', v_d' - v', f']`` (zero when none is set).

        Returns
        -------
        numpy.ndarray
            One value per task axis (3).
        """
        d = self.input_derivatives
        dX = np.empty((3, 3))
        np.subtract(d["x_d"], d["x"], out=dX[:, 0])
        np.subtract(d["v_d"], d["v"], out=dX[:, 1])
        dX[:, 2] = d["f"]
        if not dX.any():
            return d["a_d"].copy()
        return d["a_d"] - (-np.sum(self.ioic.gain * dX, axis=1))

    def output_derivatives(self) -> dict[str, np.ndarray]:
        """``x_r' = v_r``, ``v_r' = a_r`` (exact: the reference integrates its acceleration),
        ``a_r' =`` :meth:`jerk`, and 0 for ``M_d, B_d, K_d`` (the impedance of the gain in use,
        held over a step as the sample is).

        Returns
        -------
        dict of str to numpy.ndarray
            ``"x_r"`` [m/s], ``"v_r"`` [m/s²], ``"a_r"`` [m/s³], ``"M_d"``, ``"B_d"``, ``"K_d"``.
        """
        o = self.outputs
        held = {k: np.zeros_like(o[k]) for k in ("M_d", "B_d", "K_d")}
        return {"x_r": o["v_r"].copy(), "v_r": o["a_r"].copy(), "a_r": self.jerk(), **held}

    def get_state(self) -> dict:
        """The IOIC's state (keys ``"ioic.<key>"``) and the ports' values.

        Returns
        -------
        state : dict
            Plain data: numpy arrays, floats and the IOIC's own entries.
        """
        return {**{f"ioic.{k}": v for k, v in self.ioic.get_state().items()}, **super().get_state()}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` result.

        Parameters
        ----------
        state : dict
            A :meth:`get_state` result.

        Raises
        ------
        ValueError
            When a port entry is missing.
        """
        self.ioic.set_state({k[5:]: v for k, v in state.items() if k.startswith("ioic.")})
        super().set_state(state)
        self._gain_seen = None
