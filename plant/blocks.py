"""Step-wise sample-and-hold blocks of the physics: robot plant, human arm, joint disturbance.

Every block follows the contract of ``docs/architecture.md`` ("The HRI scenario"), so an FMU
shell can wrap it 1:1 and the monolithic reference simulation can step the very same object:

- ``inputs`` / ``outputs``: dicts of preallocated float arrays, laid out from the block's
  :class:`plant.signals.Signal` tables (``input_signals`` / ``output_signals``); the caller
  writes inputs in place (:meth:`SampleHoldBlock.set_input`) and reads outputs;
- ``do_step(t, h)``: sample and hold. The inputs set at ``t`` are held over ``[t, t + h]``; the
  internal state advances to ``t + h`` and the outputs take their values at ``t + h``. No direct
  feedthrough: outputs change only in ``do_step``;
- ``get_state()`` / ``set_state(state)``: every value that evolves (internal state, inputs and
  outputs) as plain data (dict of numpy arrays and floats); a restored block continues
  bit-identically.
- derivatives (FMI ``canInterpolateInputs`` / ``maxOutputDerivativeOrder`` 1), optional: a
  block with ``interpolates_inputs`` reads ``input_derivatives`` (arrays like ``inputs``, the
  first time derivatives of the inputs at ``t`` [unit/s], zero unless set) in ``do_step`` and
  integrates with the extrapolated input ``u + u' (τ - t)``; with every derivative zero it
  behaves exactly as without. A block with ``max_output_derivative_order`` 1 returns the time
  derivatives of some outputs at its current time from ``output_derivatives()``.

Initial outputs (before the first step) are computed from parameters only. The plant and the
human are thin wrappers over :mod:`plant` functions, integrated with
:func:`plant.integrators.rk4_step_function`; the blocks of the controllers
(``controllers.components``, ``controllers.trajectory``) derive from the same base class.

Examples
--------
A disturbance block holds ``signal(t + h)`` after each step:

>>> import numpy as np
>>> from plant.blocks import DisturbanceComponent
>>> d = DisturbanceComponent(lambda t: np.array([t, 2 * t]), n=2)
>>> d.do_step(0.0, 0.5)
>>> d.outputs["tau_d"].tolist()
[0.5, 1.0]
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from plant.compiled import BufferedCall
from plant.human import human_force_rate_function
from plant.integrators import rk4_step_function
from plant.kinematics import jacobian_function, position_function
from plant.plant_model import input_size, plant_step_function
from plant.robot import Robot
from plant.signals import (
    DISTURBANCE_INPUTS,
    DISTURBANCE_OUTPUTS,
    HUMAN_INPUTS,
    HUMAN_OUTPUTS,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    Signal,
    port_sizes,
)
from plant.structure import as_structure

__all__ = [
    "DisturbanceComponent",
    "HumanComponent",
    "PlantComponent",
    "SampleHoldBlock",
    "check_function",
    "human_step_function",
    "plant_output_function",
]


def check_function(fn: ca.Function, inputs: list[int], outputs: list[int], what: str) -> None:
    """Check that a pre-built function has the input and output sizes a block expects.

    A pre-built (e.g. compiled) function handed to a block must be the one it would build
    itself; this catches a function of the wrong joint count, substeps aside.

    Parameters
    ----------
    fn : casadi.Function
        The function handed in.
    inputs, outputs : list of int
        Expected nonzero count of each input and each output, in order.
    what : str
        What the function is for, named in the error (e.g. ``"plant step"``).

    Raises
    ------
    ValueError
        When the sizes differ; the message names ``what``, the function and both size lists.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x", 2)
    >>> check_function(ca.Function("f", [x], [2 * x]), [2], [2], "doubler")
    >>> check_function(ca.Function("f", [x], [2 * x]), [3], [3], "doubler")
    Traceback (most recent call last):
    ...
    ValueError: doubler: pre-built function 'f' has input/output sizes ([2], [2]), expected ...
    """
    got = (
        [fn.nnz_in(i) for i in range(fn.n_in())],
        [fn.nnz_out(i) for i in range(fn.n_out())],
    )
    if got != (list(inputs), list(outputs)):
        raise ValueError(
            f"{what}: pre-built function {fn.name()!r} has input/output sizes {got}, "
            f"expected {(list(inputs), list(outputs))}"
        )


def _flat_ports(sizes: dict[str, int]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One flat zero array and the consecutive views of it named by ``sizes``, in order."""
    flat = np.zeros(sum(sizes.values()))
    ports, k = {}, 0
    for port, m in sizes.items():
        ports[port] = flat[k : k + m]
        k += m
    return flat, ports


class SampleHoldBlock:
    """Base of the step-wise blocks: named float ports, input checking, the ports' state.

    A subclass declares ``input_signals`` and ``output_signals`` (tuples of
    :class:`plant.signals.Signal`) and implements ``do_step(t, h)``; one with state beyond its
    ports extends ``get_state()`` and ``set_state(state)`` (module docstring). The inputs (and
    the outputs) are views of one flat array in the declared order: one sum checks all inputs,
    one copy moves them.

    Parameters
    ----------
    n : int, optional
        Joint count that sizes the per-joint signals (:data:`plant.signals.JOINTS`); unused by a
        block without per-joint signals.

    Examples
    --------
    >>> from plant.signals import Signal
    >>> class Gain(SampleHoldBlock):
    ...     input_signals = (Signal("u", 2, "1", "input"),)
    ...     output_signals = (Signal("y", 2, "1", "output"),)
    ...     def do_step(self, t, h):
    ...         self.outputs["y"][:] = 3 * self.inputs["u"]
    >>> g = Gain()
    >>> g.set_input("u", [1.0, 2.0])
    >>> g.do_step(0.0, 0.1)
    >>> g.outputs["y"].tolist()
    [3.0, 6.0]
    """

    #: Block name used in error messages (and by the monolithic simulation's wiring).
    name = "block"
    #: Input signals, in the order of the flat input array.
    input_signals: tuple[Signal, ...] = ()
    #: Output signals, in the order of the flat output array.
    output_signals: tuple[Signal, ...] = ()
    #: Whether ``do_step`` integrates with ``input_derivatives`` (FMI canInterpolateInputs).
    interpolates_inputs: bool = False
    #: 1 when :meth:`output_derivatives` gives output derivatives (FMI
    #: maxOutputDerivativeOrder), else 0.
    max_output_derivative_order: int = 0

    def __init__(self, n: int = 0) -> None:
        self._inputs_flat, self.inputs = _flat_ports(port_sizes(self.input_signals, n))
        self._outputs_flat, self.outputs = _flat_ports(port_sizes(self.output_signals, n))
        #: First time derivatives of the inputs [unit/s], laid out as ``inputs`` (zero: held).
        self._din_flat, self.input_derivatives = _flat_ports(port_sizes(self.input_signals, n))

    def output_derivatives(self) -> dict[str, np.ndarray]:
        """The first time derivatives of outputs at the block's current time.

        Returns
        -------
        dict of str to numpy.ndarray
            Output port -> its derivative [unit/s], for the outputs that have one (none unless
            ``max_output_derivative_order`` is 1).
        """
        return {}

    def set_input(self, port: str, value: Any) -> None:
        """Write the input ``port`` in place.

        Parameters
        ----------
        port : str
            Input name.
        value : array_like
            The new values (flattened), as many as the port has.

        Raises
        ------
        ValueError
            When the block has no input ``port`` or ``value`` has the wrong size (the message
            names the block, the port and the expected size).
        """
        try:
            target = self.inputs[port]
        except KeyError:
            raise ValueError(
                f"{self.name}: no input {port!r}; inputs are {sorted(self.inputs)}"
            ) from None
        value = np.asarray(value, dtype=float).ravel()
        if value.size != target.size:
            raise ValueError(f"{self.name}.{port}: expected {target.size} values, got {value.size}")
        target[:] = value

    def _check_inputs(self, t: float) -> None:
        """ValueError naming the first input port with a NaN or infinite value."""
        if math.isfinite(self._inputs_flat.sum()):  # NaN and inf propagate into the sum
            return
        for port, value in self.inputs.items():
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{self.name}.{port} at t = {t} s is not finite: {value}")

    def get_state(self) -> dict:
        """The ports' values: the whole state of a block whose outputs are its state.

        A block with internal state beyond its ports extends this (``super().get_state()``).

        Returns
        -------
        state : dict
            ``"in.<port>"`` and ``"out.<port>"`` copies, as numpy arrays.
        """
        s = {f"in.{k}": v.copy() for k, v in self.inputs.items()}
        s.update({f"out.{k}": v.copy() for k, v in self.outputs.items()})
        if self.interpolates_inputs:
            s["input_derivatives"] = self._din_flat.copy()
        return s

    def set_state(self, state: dict) -> None:
        """Restore the ports from a :meth:`get_state` result (other entries are ignored).

        Parameters
        ----------
        state : dict
            A :meth:`get_state` result.

        Raises
        ------
        ValueError
            When a port's entry is missing (naming it).
        """
        for prefix, ports in (("in.", self.inputs), ("out.", self.outputs)):
            for k, v in ports.items():
                try:
                    v[:] = np.asarray(state[prefix + k], dtype=float).ravel()
                except KeyError:
                    raise ValueError(f"{self.name} state is missing {prefix + k!r}") from None
        if "input_derivatives" in state:
            self._din_flat[:] = np.asarray(state["input_derivatives"], dtype=float).ravel()
        else:
            self._din_flat[:] = 0.0


# ---------------------------------------------------------------------------- disturbance
class DisturbanceComponent(SampleHoldBlock):
    """JointDisturbance: a signal source ``tau_d(t)`` [N·m]; no inputs, output ``tau_d[n]``.

    The output at ``t_k`` is ``signal(t_k)``; ``do_step(t, h)`` sets it to ``signal(t + h)``,
    so a consumer that samples and holds it sees ``tau_d(t_k)`` over ``[t_k, t_k + h]``
    (Jacobi).

    Parameters
    ----------
    signal : callable
        ``signal(t) -> tau_d`` [N·m], ``n`` values at time ``t`` [s] (e.g.
        ``controllers.scenario.Disturbance``).
    n : int
        Joint count (length of ``tau_d``).
    t0 : float, optional
        Start time [s] of the initial output ``signal(t0)``; default 0.
    """

    name = "disturbance"
    input_signals = DISTURBANCE_INPUTS
    output_signals = DISTURBANCE_OUTPUTS

    def __init__(self, signal: Callable[[float], np.ndarray], n: int, t0: float = 0.0) -> None:
        super().__init__(n)
        self.signal = signal
        self.outputs["tau_d"][:] = signal(t0)

    def do_step(self, t: float, h: float) -> None:
        """Set the output to ``signal(t + h)``.

        Parameters
        ----------
        t : float
            Start of the step [s].
        h : float
            Step length [s].
        """
        self.outputs["tau_d"][:] = self.signal(t + h)


# ---------------------------------------------------------------------------------- plant
@cache
def plant_output_function(n: object) -> ca.Function:
    """The tool point's position and velocity from the plant state.

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).

    Returns
    -------
    plant_output : casadi.Function
        ``plant_output(x=[q; qd], p_kin) -> (x_tool [m], v [m/s])`` in the world frame;
        ``p_kin`` packed as :meth:`plant.robot.Robot.kinematic_parameters`.
    """
    chain = as_structure(n)
    n = chain.n
    xs = ca.SX.sym("x", 2 * n)
    p_kin = ca.SX.sym("p_kin", chain.n_kinematic_parameters)
    q, qd = xs[:n], xs[n:]
    pos = position_function(chain)(q, p_kin)
    vel = jacobian_function(chain)(q, p_kin)[0:3, :] @ qd
    return ca.Function("plant_output", [xs, p_kin], [pos, vel], ["x", "p_kin"], ["x_tool", "v"])


def plant_tool_acceleration_function(n: object) -> ca.Function:
    """The time derivative of the tool velocity of :func:`plant_output_function`.

    ``a = d/dt v(q, qd) = (∂v/∂[q; qd]) [qd; qdd]`` (CasADi's ``jtimes`` of that function's
    ``v``: ``J(q) qdd + J̇(q, qd) qd``).

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).

    Returns
    -------
    plant_tool_acceleration : casadi.Function
        ``plant_tool_acceleration(x=[q; qd], xdot=[qd; qdd], p_kin) -> a [m/s²]`` in the world
        frame.
    """
    chain = as_structure(n)
    xs = ca.SX.sym("x", 2 * chain.n)
    xdot = ca.SX.sym("xdot", 2 * chain.n)
    p_kin = ca.SX.sym("p_kin", chain.n_kinematic_parameters)
    _, vel = plant_output_function(chain)(xs, p_kin)
    acc = ca.jtimes(vel, xs, xdot)
    return ca.Function("plant_tool_acceleration", [xs, xdot, p_kin], [acc],
                       ["x", "xdot", "p_kin"], ["a"])


class PlantComponent(SampleHoldBlock):
    """RobotPlant: the (true) robot of :func:`plant.plant_model.plant_step_function`, RK4.

    State ``x = [q; qd]`` [rad, rad/s]. Inputs :data:`plant.signals.PLANT_INPUTS` (``tau[n]``
    N·m, ``f_ext[6]`` the world wrench at the tool, ``tau_d[n]`` N·m), held over the step;
    outputs :data:`plant.signals.PLANT_OUTPUTS` (``q, qd, x[3], v[3]``) at the end of the step.

    Parameters
    ----------
    robot : plant.robot.Robot
        The plant robot (with dynamics).
    q0 : array_like
        Initial joint angles [rad], ``robot.n`` values.
    qd0 : array_like, optional
        Initial joint velocities [rad/s]; default zero.
    substeps : int, optional
        RK4 substeps per communication step (default 4).
    step_fn : casadi.Function, optional
        Pre-built (e.g. compiled, :mod:`plant.compiled`) ``plant_step_function(n, substeps)``;
        default: built here and interpreted.
    output_fn : casadi.Function, optional
        Pre-built :func:`plant_output_function` ``(n)``; default: built here.

    Raises
    ------
    ValueError
        When ``q0`` / ``qd0`` do not have ``robot.n`` entries or a pre-built function has the
        wrong sizes.
    """

    name = "plant"
    input_signals = PLANT_INPUTS
    output_signals = PLANT_OUTPUTS
    max_output_derivative_order = 1

    def __init__(
        self,
        robot: Robot,
        q0: Any,
        qd0: Any = None,
        substeps: int = 4,
        step_fn: ca.Function | None = None,
        output_fn: ca.Function | None = None,
    ) -> None:
        n = robot.n
        super().__init__(n)
        self.robot = robot
        p_dyn, p_kin = robot.dynamic_parameters(), robot.kinematic_parameters()
        if step_fn is None:
            step_fn = plant_step_function(robot.structure, substeps)
        check_function(step_fn, [2 * n, input_size(n), p_dyn.size, 1], [2 * n], "plant step")
        if output_fn is None:
            output_fn = plant_output_function(robot.structure)
        check_function(output_fn, [2 * n, p_kin.size], [3, 3], "plant output")
        self._step = BufferedCall(step_fn)
        self._out = BufferedCall(output_fn)
        self._step.args[2][:] = p_dyn
        self._out.args[1][:] = p_kin
        self._ode: BufferedCall | None = None  # plant_ode, built at the first derivative asked
        qd0 = np.zeros(n) if qd0 is None else qd0
        self.state = np.concatenate([np.asarray(q0, float).ravel(), np.asarray(qd0, float).ravel()])
        if self.state.size != 2 * n:
            raise ValueError(f"plant: q0 and qd0 must have {n} entries each")
        self._update_outputs()

    def _update_outputs(self) -> None:
        n2 = self.state.size
        self._out.args[0][:] = self.state
        self._out()
        self._outputs_flat[:n2] = self.state  # q, qd
        self._outputs_flat[n2:] = self._out.res_flat  # x, v

    def do_step(self, t: float, h: float) -> None:
        """Advance ``[q; qd]`` from ``t`` to ``t + h`` with the inputs held.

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
        FloatingPointError
            When the state is not finite after the step.
        """
        self._check_inputs(t)
        b = self._step
        b.args[0][:] = self.state
        b.args[1][:] = self._inputs_flat  # u = [tau; f_ext; tau_d], the inputs' order
        b.args[3][0] = h
        b()
        if not np.all(np.isfinite(b.res[0])):
            raise FloatingPointError(f"plant: state not finite after the step at t = {t} s")
        self.state = b.res[0].copy()
        self._update_outputs()

    def output_derivatives(self) -> dict[str, np.ndarray]:
        """``dq/dt = qd``, ``dqd/dt`` the forward-dynamics acceleration of
        :func:`plant.plant_model.plant_ode_function` at the current state and inputs, and
        ``dx/dt = v`` (the tool velocity).

        Returns
        -------
        dict of str to numpy.ndarray
            ``"q"`` [rad/s], ``"qd"`` [rad/s²], ``"x"`` [m/s].
        """
        if self._ode is None:
            from plant.plant_model import plant_ode_function

            self._ode = BufferedCall(plant_ode_function(self.robot.structure))
            self._ode.args[2][:] = self._step.args[2]
        ode = self._ode
        ode.args[0][:] = self.state
        ode.args[1][:] = self._inputs_flat
        ode()
        n = self.robot.n
        return {
            "q": self.outputs["qd"].copy(),
            "qd": ode.res[0][n:].copy(),
            "x": self.outputs["v"].copy(),
        }

    def get_state(self) -> dict:
        """The state ``x = [q; qd]`` and the ports' values.

        Returns
        -------
        state : dict
            ``"x"`` [rad, rad/s] and ``"in.<port>"`` / ``"out.<port>"`` arrays.
        """
        return {"x": self.state.copy(), **super().get_state()}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` result.

        Parameters
        ----------
        state : dict
            A :meth:`get_state` result.

        Raises
        ------
        ValueError
            When ``"x"`` or a port entry is missing.
        """
        if "x" not in state:
            raise ValueError("plant state is missing 'x' ([q; qd])")
        self.state = np.asarray(state["x"], dtype=float).copy()
        super().set_state(state)


# ---------------------------------------------------------------------------------- human
@cache
def human_step_function(substeps: int = 4) -> ca.Function:
    """One communication step of the human arm of :mod:`plant.human` (3 axes, RK4).

    Parameters
    ----------
    substeps : int, optional
        RK4 substeps per step (default 4).

    Returns
    -------
    human_step : casadi.Function
        ``human_step(f [N], [x_d; x] [m], [K_h; K_f; K_c], h [s]) -> f_next [N]``, the inputs
        held over the step.
    """
    rate = human_force_rate_function(3)
    f, u, p = ca.SX.sym("f", 3), ca.SX.sym("u", 6), ca.SX.sym("p", 9)
    ode = ca.Function(
        "human_ode",
        [f, u, p],
        [rate(f, u[:3], u[3:], p[:3], p[3:6], p[6:])],
        ["x", "u", "p"],
        ["xdot"],
    )
    return rk4_step_function(ode, substeps, name="human_step")


class HumanComponent(SampleHoldBlock):
    """Human: ``K_h ḟ + K_f f = K_c (x_d - x)`` per axis (:mod:`plant.human`) on a trajectory.

    Input ``x[3]`` [m] (:data:`plant.signals.HUMAN_INPUTS`); outputs ``f[3]`` [N] and the task
    trajectory ``x_d, v_d, a_d`` it follows (:data:`plant.signals.HUMAN_OUTPUTS`). Over a step
    the human uses its own ``x_d(t_k)`` and the input ``x(t_k)``, both held (as a Human FMU
    with ``x_d`` as a held input); given the derivative ``x'`` (``input_derivatives``) it holds
    ``x(t_k) + x' h/2`` and ``x_d(t_k) + v_d h/2`` on the axes that have one, the middle of the
    step (second order in the coupling, as HumanNative).

    Parameters
    ----------
    K_h, K_f, K_c : float or array_like
        The human's constants per axis: time constant [s], force feedback gain [1], arm
        stiffness [N/m]; a scalar serves all 3 axes.
    trajectory : callable
        ``trajectory(t) -> (x_d [m], v_d [m/s], a_d [m/s²])``, arrays of 3 at time ``t`` [s]
        (e.g. ``controllers.components.buffered_trajectory`` of a task trajectory).
    f0 : array_like, optional
        Initial force [N]; default zero.
    t0 : float, optional
        Start time [s] of the initial trajectory outputs; default 0.
    substeps : int, optional
        RK4 substeps per step (default 4).
    step_fn : casadi.Function, optional
        Pre-built :func:`human_step_function` ``(substeps)``; default: built here.

    Raises
    ------
    ValueError
        When ``step_fn`` has the wrong sizes.
    """

    name = "human"
    input_signals = HUMAN_INPUTS
    output_signals = HUMAN_OUTPUTS
    interpolates_inputs = True
    max_output_derivative_order = 1

    def __init__(
        self,
        K_h: Any,
        K_f: Any,
        K_c: Any,
        trajectory: Callable[[float], tuple],
        f0: Any = None,
        t0: float = 0.0,
        substeps: int = 4,
        step_fn: ca.Function | None = None,
    ) -> None:
        super().__init__()
        if step_fn is None:
            step_fn = human_step_function(substeps)
        check_function(step_fn, [3, 6, 9, 1], [3], "human step")
        self._step = BufferedCall(step_fn)
        self._step.args[2][:] = np.concatenate(
            [np.broadcast_to(np.asarray(k, float), (3,)) for k in (K_h, K_f, K_c)]
        )
        self.trajectory = trajectory
        self._rate: BufferedCall | None = None  # human_force_rate, built when first asked
        self._h_last = 0.0  # the last step [s]
        self.outputs["f"][:] = 0.0 if f0 is None else f0
        self._set_trajectory(t0)

    def output_derivatives(self) -> dict[str, np.ndarray]:
        """``f' = (K_c (x_d - x) - K_f f) / K_h`` (:func:`plant.human.human_force_rate_function`)
        at the current force and trajectory and the input extrapolated over the last step,
        ``x + x' h``; ``x_d' = v_d``, ``v_d' = a_d`` and, when
        the trajectory has a ``jerk(t)`` method (a buffered task trajectory), ``a_d'``.

        Returns
        -------
        dict of str to numpy.ndarray
            ``"f"`` [N/s], ``"x_d"`` [m/s], ``"v_d"`` [m/s²], ``"a_d"`` [m/s³].
        """
        if self._rate is None:
            self._rate = BufferedCall(human_force_rate_function(3))
        r, o = self._rate, self.outputs
        r.args[0][:] = o["f"]
        r.args[1][:] = o["x_d"]
        # the input position extrapolated over the last step (x as set at its start), as
        # HumanNative
        r.args[2][:] = self.inputs["x"] + self.input_derivatives["x"] * self._h_last
        p = self._step.args[2]
        r.args[3][:], r.args[4][:], r.args[5][:] = p[:3], p[3:6], p[6:]
        r()
        out = {"f": r.res[0].copy(), "x_d": o["v_d"].copy(), "v_d": o["a_d"].copy()}
        jerk = getattr(self.trajectory, "jerk", None)
        if jerk is not None:
            out["a_d"] = jerk(self._t)
        return out

    def _set_trajectory(self, t: float) -> None:
        self._t = t
        x_d, v_d, a_d = self.trajectory(t)
        self.outputs["x_d"][:] = x_d
        self.outputs["v_d"][:] = v_d
        self.outputs["a_d"][:] = a_d

    def do_step(self, t: float, h: float) -> None:
        """Advance the force from ``t`` to ``t + h``; the trajectory outputs go to ``t + h``.

        Parameters
        ----------
        t : float
            Start of the step [s].
        h : float
            Step length [s].

        Raises
        ------
        ValueError
            When the input ``x`` is not finite.
        """
        self._check_inputs(t)
        b = self._step
        b.args[0][:] = self.outputs["f"]
        b.args[1][:3] = self.outputs["x_d"]
        b.args[1][3:] = self.inputs["x"]
        dx = self.input_derivatives["x"]
        if dx.any():  # as HumanNative: x and x_d extrapolated to the middle of the step
            moving = dx != 0.0
            b.args[1][3:][moving] = (self.inputs["x"] + dx * (0.5 * h))[moving]
            b.args[1][:3][moving] = (self.outputs["x_d"] + self.outputs["v_d"] * (0.5 * h))[moving]
        b.args[3][0] = h
        b()
        self.outputs["f"][:] = b.res[0]
        self._set_trajectory(t + h)
        self._h_last = h

    def get_state(self) -> dict:
        """The ports' values and the time of the trajectory outputs.

        Returns
        -------
        state : dict
            ``"t"`` [s], ``"h_last"`` [s] and ``"in.<port>"`` / ``"out.<port>"`` arrays.
        """
        return {"t": self._t, "h_last": self._h_last, **super().get_state()}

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
        super().set_state(state)
        self._t = float(state.get("t", self._t))
        self._h_last = float(state.get("h_last", 0.0))
