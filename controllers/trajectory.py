"""TrajectoryController: DLS inverse kinematics (:mod:`controllers.ik`) + NTSM law.

The step-wise inner loop of the HRI scenario (component ``ntsm`` in ``docs/architecture.md``).
Inputs ``q[n]`` rad, ``qd[n]`` rad/s, ``x_r[3]`` m, ``v_r[3]`` m/s, ``a_r[3]`` m/s², ``f_ext[6]``
(world wrench at the tool: N, N·m); outputs ``tau[n]`` N·m, ``q_r[n]`` rad, ``e[n]`` rad
(``e = q - q_r``). Internal state: the IK joint reference ``q_ik`` [rad].

``do_step(t, h)`` (sample and hold): from the inputs sampled at ``t`` and ``q_r = q_ik(t)``, the
IK gives ``q̇_r, q̈_r`` and the NTSM law the command ``tau``; the IK state is integrated to
``t + h``. The outputs ``tau, q_r, e`` are those computed from the ``t`` samples (the command is
held over the step and published at its end). Initial outputs, from parameters only: the
command at rest in the initial posture ``q0`` (``tau = G₀(q0)``), ``q_r = q0``, ``e = 0``.

The whole step is one CasADi function (:func:`trajectory_step_function`), so it can be
code-generated to C as it is.
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from controllers.components import BufferedCall, Component, check_function
from controllers.ik import IkParameters, ik_expressions, n_ik_parameters
from controllers.ntsm import NtsmParameters, ntsm_function
from plant.robot import Robot, n_dynamic_parameters, n_kinematic_parameters


def n_ntsm_parameters(n: int) -> int:
    """Length of the packed NTSM gains ``[λ₁(n), λ₂(n), b/a, μ, η(n), β(n), δ(n), sat]``."""
    return 5 * n + 3


def pack_ntsm(params: NtsmParameters) -> np.ndarray:
    """Packed NTSM gains (see :func:`n_ntsm_parameters`)."""
    return np.concatenate([np.atleast_1d(np.asarray(a, dtype=float)) for a in params.arguments()])


@cache
def trajectory_step_function(n: int, ik_substeps: int = 2) -> ca.Function:
    """``trajectory_step(q, qd, x_r, v_r, a_r, f_ext, q_ik, p_dyn, p_ntsm, p_ik, h)
    -> (tau, q_r, e, s, q_ik_next)``; ``p_dyn`` the controller's own robot (its kinematic part is
    the IK model), ``p_ntsm`` packed by :func:`pack_ntsm`, ``p_ik`` by
    :meth:`controllers.ik.IkParameters.packed`."""
    sym = ca.SX.sym
    q, qd, q_ik = sym("q", n), sym("qd", n), sym("q_ik", n)
    x_r, v_r, a_r = sym("x_r", 3), sym("v_r", 3), sym("a_r", 3)
    f_ext = sym("f_ext", 6)
    p_dyn = sym("p_dyn", n_dynamic_parameters(n))
    p_ntsm = sym("p_ntsm", n_ntsm_parameters(n))
    p_ik = sym("p_ik", n_ik_parameters(n))
    h = sym("h")
    p_kin = p_dyn[: n_kinematic_parameters(n)]
    q_r, qd_r, qdd_r, q_next = ik_expressions(q_ik, x_r, v_r, a_r, p_kin, p_ik, h, n, ik_substeps)
    gains = [
        p_ntsm[0:n],
        p_ntsm[n : 2 * n],
        p_ntsm[2 * n],
        p_ntsm[2 * n + 1],
        p_ntsm[2 * n + 2 : 3 * n + 2],
        p_ntsm[3 * n + 2 : 4 * n + 2],
        p_ntsm[4 * n + 2 : 5 * n + 2],
        p_ntsm[5 * n + 2],
    ]
    tau, s, e, _, _ = ntsm_function(n)(q, qd, q_r, qd_r, qdd_r, f_ext, p_dyn, *gains)
    return ca.Function(
        "trajectory_step",
        [q, qd, x_r, v_r, a_r, f_ext, q_ik, p_dyn, p_ntsm, p_ik, h],
        [tau, q_r, e, s, q_next],
        ["q", "qd", "x_r", "v_r", "a_r", "f_ext", "q_ik", "p_dyn", "p_ntsm", "p_ik", "h"],
        ["tau", "q_r", "e", "s", "q_ik_next"],
    )


class TrajectoryController(Component):
    """IK + NTSM for the controller's own ``robot`` model (see the module docstring).

    ``q0`` [rad] is the initial IK state (normally the plant's initial joint angles).
    ``step_fn`` / ``ntsm_fn``: optional pre-built (e.g. compiled, :mod:`plant.compiled`)
    versions of ``trajectory_step_function(n, ik.substeps)`` and
    :func:`controllers.ntsm.ntsm_function` (initial command); by default built here.
    """

    name = "ntsm"
    _ORDER = ("q", "qd", "x_r", "v_r", "a_r", "f_ext")

    def __init__(
        self,
        robot: Robot,
        ntsm: NtsmParameters,
        ik: IkParameters | None = None,
        q0=None,
        step_fn: ca.Function | None = None,
        ntsm_fn: ca.Function | None = None,
    ) -> None:
        n = robot.n
        if ntsm.n != n:
            raise ValueError(
                f"ntsm: NTSM parameters are for {ntsm.n} joints, robot {robot.name!r} has {n}"
            )
        sizes = {"q": n, "qd": n, "x_r": 3, "v_r": 3, "a_r": 3, "f_ext": 6}
        super().__init__({k: sizes[k] for k in self._ORDER}, {"tau": n, "q_r": n, "e": n})
        self.robot = robot
        self.ntsm_params = ntsm
        self.ik_params = ik or IkParameters()
        p_dyn, p_ntsm = robot.dynamic_parameters(), pack_ntsm(ntsm)
        p_ik = self.ik_params.packed(robot)
        if step_fn is None:
            step_fn = trajectory_step_function(n, self.ik_params.substeps)
        sizes = [n, n, 3, 3, 3, 6, n, p_dyn.size, p_ntsm.size, p_ik.size, 1]
        check_function(step_fn, sizes, [n, n, n, n, n], "ntsm step")
        self._call = BufferedCall(step_fn)
        self._ntsm_fn = ntsm_fn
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
        fn = ntsm_function(n) if self._ntsm_fn is None else self._ntsm_fn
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
        self._check_inputs(t)
        c = self._call
        c.args_flat[: self._inputs_flat.size] = self._inputs_flat  # arguments 0-5: _ORDER
        c.args[6][:] = self.q_ik
        c.args[10][0] = h
        c()
        self._outputs_flat[:] = c.res_flat[: self._outputs_flat.size]  # tau, q_r, e
        self.s = c.res[3].copy()
        self.q_ik = c.res[4].copy()

    def get_state(self) -> dict:
        return {"q_ik": self.q_ik.copy(), "s": self.s.copy(), **self._port_state()}

    def set_state(self, state: dict) -> None:
        try:
            self.q_ik = np.asarray(state["q_ik"], dtype=float).copy()
            self.s = np.asarray(state["s"], dtype=float).copy()
        except KeyError as exc:
            raise ValueError(f"ntsm state is missing {exc}") from None
        self._set_port_state(state)
