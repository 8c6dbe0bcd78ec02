"""TrajectoryController: DLS inverse kinematics (:mod:`controllers.ik`) + NTSM law.

The step-wise inner loop of the HRI scenario (component ``ntsm`` in ``docs/architecture.md``), a
block of :mod:`plant.blocks`' contract. Inputs :data:`controllers.signals.TRAJECTORY_INPUTS`
(``q[n]`` rad, ``qd[n]`` rad/s, ``x_r[3]`` m, ``v_r[3]`` m/s, ``a_r[3]`` m/s², ``f_ext[6]`` the
world wrench at the tool: N, N·m); outputs :data:`controllers.signals.TRAJECTORY_OUTPUTS`
(``tau[n]`` N·m, ``q_r[n]`` rad, ``e[n]`` rad with ``e = q - q_r``). Internal state: the IK joint
reference ``q_ik`` [rad].

``do_step(t, h)`` (sample and hold): from the inputs sampled at ``t`` and ``q_r = q_ik(t)``, the
IK gives ``q̇_r, q̈_r`` and the NTSM law the command ``tau``; the IK state is integrated to
``t + h``. The outputs ``tau, q_r, e`` are those computed from the ``t`` samples (the command is
held over the step and published at its end). Initial outputs, from parameters only: the
command at rest in the initial posture ``q0`` (``tau = G₀(q0)``), ``q_r = q0``, ``e = 0``.

The whole step is one CasADi function (:func:`trajectory_step_function`), so it can be
code-generated to C as it is. Its NTSM gains travel as one packed vector laid out by
:data:`NTSM_LAYOUT` (the gain inputs of :func:`controllers.ntsm.ntsm_function`, in order):
:func:`pack_ntsm` fills it, :func:`unpack_ntsm` slices it by name, and the native FMU's packing
table is read from the same layout.

Examples
--------
>>> from controllers.ntsm import NtsmParameters
>>> from controllers.trajectory import NTSM_LAYOUT, ntsm_slices, pack_ntsm
>>> [name for name, _ in NTSM_LAYOUT]
['lambda1', 'lambda2', 'ratio', 'mu', 'eta', 'beta', 'delta', 'sat']
>>> ntsm_slices(2)["eta"]
slice(6, 8, None)
>>> pack_ntsm(NtsmParameters(2, lambda1=5.0, eta=(2.0, 3.0))).tolist()
[5.0, 5.0, 1.0, 1.0, 0.6, 0.01, 2.0, 3.0, 10.0, 10.0, 0.1, 0.1, 1.0]
"""

from __future__ import annotations

from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from controllers.ik import IkParameters, ik_expressions, n_ik_parameters
from controllers.ntsm import NTSM_INPUTS, NtsmParameters, ntsm_function
from controllers.signals import TRAJECTORY_INPUTS, TRAJECTORY_OUTPUTS
from plant.blocks import SampleHoldBlock, check_function
from plant.compiled import BufferedCall
from plant.robot import Robot
from plant.signals import JOINTS
from plant.structure import as_structure

__all__ = [
    "NTSM_LAYOUT",
    "TrajectoryController",
    "n_ntsm_parameters",
    "ntsm_slices",
    "pack_ntsm",
    "trajectory_step_function",
    "unpack_ntsm",
]

_SCALAR_GAINS = ("ratio", "mu", "sat")
#: The packed NTSM gain vector: ``(name, size)`` per gain input of
#: :func:`controllers.ntsm.ntsm_function` (its names, its order), ``size`` 1 or
#: :data:`plant.signals.JOINTS`. ``sat`` is the switching code
#: (:data:`controllers.ntsm.SWITCHING`).
NTSM_LAYOUT: tuple[tuple[str, int | str], ...] = tuple(
    (name, 1 if name in _SCALAR_GAINS else JOINTS)
    for name in NTSM_INPUTS[NTSM_INPUTS.index("lambda1") :]
)


def ntsm_slices(n: int) -> dict[str, slice]:
    """Where each gain sits in the packed NTSM vector for ``n`` joints.

    Parameters
    ----------
    n : int
        Joint count.

    Returns
    -------
    slices : dict of str to slice
        Gain name (:data:`NTSM_LAYOUT`) -> its slice of the packed vector, in order.
    """
    out, k = {}, 0
    for name, size in NTSM_LAYOUT:
        m = n if size == JOINTS else size
        out[name] = slice(k, k + m)
        k += m
    return out


def n_ntsm_parameters(n: int) -> int:
    """Length of the packed NTSM gains ``[λ₁(n), λ₂(n), b/a, μ, η(n), β(n), δ(n), sat]``.

    Parameters
    ----------
    n : int
        Joint count.

    Returns
    -------
    length : int
        ``5 n + 3`` (:data:`NTSM_LAYOUT`).
    """
    return list(ntsm_slices(n).values())[-1].stop


def pack_ntsm(params: NtsmParameters) -> np.ndarray:
    """The packed NTSM gains, laid out by :data:`NTSM_LAYOUT`.

    Parameters
    ----------
    params : controllers.ntsm.NtsmParameters
        The gains; :meth:`~controllers.ntsm.NtsmParameters.arguments` gives them in the order
        of ``ntsm_function``'s gain inputs, which the layout names.

    Returns
    -------
    packed : numpy.ndarray
        ``n_ntsm_parameters(params.n)`` floats.

    Raises
    ------
    ValueError
        When a gain does not have the size the layout gives it.
    """
    gains = dict(zip((name for name, _ in NTSM_LAYOUT), params.arguments(), strict=True))
    packed = np.empty(n_ntsm_parameters(params.n))
    for name, sl in ntsm_slices(params.n).items():
        value = np.atleast_1d(np.asarray(gains[name], dtype=float))
        if value.size != sl.stop - sl.start:
            raise ValueError(
                f"NTSM gain {name}: {value.size} values, the layout has {sl.stop - sl.start}"
            )
        packed[sl] = value
    return packed


def unpack_ntsm(p_ntsm: Any, n: int) -> dict[str, Any]:
    """The gains of a packed NTSM vector by name (the inverse of :func:`pack_ntsm`).

    Parameters
    ----------
    p_ntsm : casadi.SX or numpy.ndarray
        The packed vector (symbolic inside :func:`trajectory_step_function`).
    n : int
        Joint count.

    Returns
    -------
    gains : dict
        Gain name (:data:`NTSM_LAYOUT`) -> its slice of ``p_ntsm``, as keyword arguments of
        :func:`controllers.ntsm.ntsm_function`.
    """
    return {name: p_ntsm[sl] for name, sl in ntsm_slices(n).items()}


@cache
def trajectory_step_function(n: object, ik_substeps: int = 2, jerk: bool = False) -> ca.Function:
    """One step of the trajectory controller (IK + NTSM) as one CasADi function.

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).
    ik_substeps : int, optional
        RK4 substeps of the IK state per step (default 2).
    jerk : bool, optional
        ``True``: one more input, ``j_r`` (3) after ``h``, the derivative of ``a_r``
        [m/s³] (an FMI input derivative): the IK integrates the reference of the extrapolated
        acceleration ``a_r + j_r τ`` (:func:`controllers.ik.ik_expressions`); default
        ``False``. The command ``tau`` is the sampled law's either way.

    Returns
    -------
    trajectory_step : casadi.Function
        ``trajectory_step(q, qd, x_r, v_r, a_r, f_ext, q_ik, p_dyn, p_ntsm, p_ik, h) -> (tau,
        q_r, e, s, q_ik_next)``; ``p_dyn`` the controller's own robot (its kinematic part is the
        IK model), ``p_ntsm`` packed by :func:`pack_ntsm`, ``p_ik`` by
        :meth:`controllers.ik.IkParameters.packed`; the first six inputs are
        :data:`controllers.signals.TRAJECTORY_INPUTS`, the first three outputs
        :data:`~controllers.signals.TRAJECTORY_OUTPUTS`.
    """
    chain = as_structure(n)
    n = chain.n
    sym = ca.SX.sym
    q, qd, q_ik = sym("q", n), sym("qd", n), sym("q_ik", n)
    x_r, v_r, a_r = sym("x_r", 3), sym("v_r", 3), sym("a_r", 3)
    f_ext = sym("f_ext", 6)
    p_dyn = sym("p_dyn", chain.n_dynamic_parameters)
    p_ntsm = sym("p_ntsm", n_ntsm_parameters(n))
    p_ik = sym("p_ik", n_ik_parameters(n))
    h = sym("h")
    j_r = sym("j_r", 3) if jerk else None
    p_kin = p_dyn[: chain.n_kinematic_parameters]
    q_r, qd_r, qdd_r, q_next = ik_expressions(q_ik, x_r, v_r, a_r, p_kin, p_ik, h, chain,
                                              ik_substeps, j_r)
    law = ntsm_function(chain)(
        q=q, qd=qd, q_r=q_r, qd_r=qd_r, qdd_r=qdd_r, f_ext=f_ext, p_dyn=p_dyn,
        **unpack_ntsm(p_ntsm, n),
    )
    names = ["q", "qd", "x_r", "v_r", "a_r", "f_ext", "q_ik", "p_dyn", "p_ntsm", "p_ik", "h"]
    inputs = [q, qd, x_r, v_r, a_r, f_ext, q_ik, p_dyn, p_ntsm, p_ik, h]
    return ca.Function(
        "trajectory_step",
        inputs + ([j_r] if jerk else []),
        [law["tau"], q_r, law["e"], law["s"], q_next],
        names + (["j_r"] if jerk else []),
        ["tau", "q_r", "e", "s", "q_ik_next"],
    )


class TrajectoryController(SampleHoldBlock):
    """IK + NTSM for the controller's own ``robot`` model (see the module docstring).

    Parameters
    ----------
    robot : plant.robot.Robot
        The controller's robot model (dynamics for the NTSM law, kinematics for the IK).
    ntsm : controllers.ntsm.NtsmParameters
        The NTSM gains, for ``robot.n`` joints.
    ik : controllers.ik.IkParameters, optional
        The IK settings; default :class:`controllers.ik.IkParameters` ``()``.
    q0 : array_like, optional
        Initial IK state [rad] (normally the plant's initial joint angles); default zero.
    step_fn : casadi.Function, optional
        Pre-built (e.g. compiled, :mod:`plant.compiled`) ``trajectory_step_function(n,
        ik.substeps)``; default: built here.
    ntsm_fn : casadi.Function, optional
        Pre-built :func:`controllers.ntsm.ntsm_function` ``(n)`` for the initial command;
        default: built here.
    jerk_fn : casadi.Function, optional
        Pre-built ``trajectory_step_function(n, ik.substeps, jerk=True)``, the step used when
        ``input_derivatives["a_r"]`` is not zero (the IK follows the ramping acceleration);
        default: built at the first such step.

    Raises
    ------
    ValueError
        When the gains are for another joint count, ``q0`` has the wrong size or lies outside
        the joint limits, or a pre-built function has the wrong sizes.
    """

    name = "ntsm"
    input_signals = TRAJECTORY_INPUTS
    output_signals = TRAJECTORY_OUTPUTS
    interpolates_inputs = True

    def __init__(
        self,
        robot: Robot,
        ntsm: NtsmParameters,
        ik: IkParameters | None = None,
        q0: Any = None,
        step_fn: ca.Function | None = None,
        ntsm_fn: ca.Function | None = None,
        jerk_fn: ca.Function | None = None,
    ) -> None:
        n = robot.n
        if ntsm.n != n:
            raise ValueError(
                f"ntsm: NTSM parameters are for {ntsm.n} joints, robot {robot.name!r} has {n}"
            )
        super().__init__(n)
        self.robot = robot
        self.ntsm_params = ntsm
        self.ik_params = ik or IkParameters()
        p_dyn, p_ntsm = robot.dynamic_parameters(), pack_ntsm(ntsm)
        p_ik = self.ik_params.packed(robot)
        if step_fn is None:
            step_fn = trajectory_step_function(robot.structure, self.ik_params.substeps)
        sizes = [*(v.size for v in self.inputs.values()), n, p_dyn.size, p_ntsm.size, p_ik.size, 1]
        check_function(step_fn, sizes, [n, n, n, n, n], "ntsm step")
        self._call = BufferedCall(step_fn)
        self._ntsm_fn = ntsm_fn
        self._jerk_fn = jerk_fn
        self._jerk: BufferedCall | None = None
        a = self._call.args
        a[7][:] = p_dyn
        a[8][:] = p_ntsm
        a[9][:] = p_ik
        q0 = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float).ravel()
        if q0.size != n:
            raise ValueError(f"ntsm: q0 has {q0.size} entries, expected {n}")
        if np.any(q0 < robot.joint_min) or np.any(q0 > robot.joint_max):
            raise ValueError(
                f"ntsm: q0 = {q0.tolist()} rad is outside the joint limits of robot {robot.name!r}"
            )
        self.q_ik = q0.copy()
        self.s = np.zeros(n)
        self._initial_outputs(q0)

    def _initial_outputs(self, q0: np.ndarray) -> None:
        """Command at rest in ``q0`` with the reference at rest there (tau = G₀(q0))."""
        n = self.robot.n
        fn = ntsm_function(self.robot.structure) if self._ntsm_fn is None else self._ntsm_fn
        out = fn(
            q0,
            np.zeros(n),
            q0,
            np.zeros(n),
            np.zeros(n),
            np.zeros(6),
            self._call.args[7],
            *self.ntsm_params.arguments(),
        )
        self.outputs["tau"][:] = np.asarray(out[0]).ravel()
        self.outputs["q_r"][:] = q0
        self.outputs["e"][:] = 0.0

    def do_step(self, t: float, h: float) -> None:
        """One IK + NTSM step from the inputs sampled at ``t``; the IK state goes to ``t + h``.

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
        jerk = self.input_derivatives["a_r"]
        c = self._call if not jerk.any() else self._jerk_call()
        c.args_flat[: self._inputs_flat.size] = self._inputs_flat  # arguments 0-5: the inputs
        c.args[6][:] = self.q_ik
        c.args[10][0] = h
        if c is not self._call:
            c.args[11][:] = jerk
        c()
        self._outputs_flat[:] = c.res_flat[: self._outputs_flat.size]  # tau, q_r, e
        self.s = c.res[3].copy()
        self.q_ik = c.res[4].copy()

    def _jerk_call(self) -> BufferedCall:
        """The step with the derivative of ``a_r`` (``trajectory_step_function(..., jerk=True)``),
        built at the first step that has one."""
        if self._jerk is None:
            fn = self._jerk_fn or trajectory_step_function(
                self.robot.structure, self.ik_params.substeps, jerk=True
            )
            self._jerk = BufferedCall(fn)
            for k in (7, 8, 9):
                self._jerk.args[k][:] = self._call.args[k]
        return self._jerk

    def get_state(self) -> dict:
        """The IK state, the sliding variable and the ports' values.

        Returns
        -------
        state : dict
            ``"q_ik"`` [rad], ``"s"`` [rad/s] and ``"in.<port>"`` / ``"out.<port>"`` arrays.
        """
        return {"q_ik": self.q_ik.copy(), "s": self.s.copy(), **super().get_state()}

    def set_state(self, state: dict) -> None:
        """Restore a :meth:`get_state` result.

        Parameters
        ----------
        state : dict
            A :meth:`get_state` result.

        Raises
        ------
        ValueError
            When an entry is missing.
        """
        try:
            self.q_ik = np.asarray(state["q_ik"], dtype=float).copy()
            self.s = np.asarray(state["s"], dtype=float).copy()
        except KeyError as exc:
            raise ValueError(f"ntsm state is missing {exc}") from None
        super().set_state(state)
