"""Nonsingular terminal sliding-mode (NTSM) joint controller (Liu et al. 2025, eqs. 11-17, 26).

Joint space, ``n`` joints, SI units (rad, rad/s, rad/s², N·m). With ``e = q - q_r`` and
``ė = q̇ - q̇_r`` (eq. 12):

- sliding surface (eq. 13): ``s = ė + λ₁ e + λ₂ φ(e)`` [rad/s], ``λ₁`` [1/s] and ``λ₂`` positive
  per joint (diagonal);
- ``φ`` (eq. 14), per joint, with ``r = b/a`` (``1/2 < r < 1``) and the band ``μ`` [rad]::

      φ(e) = |e|^r sign(e)               if |e| > μ
      φ(e) = ϱ₁ e + ϱ₂ e² sign(e)         if |e| <= μ,
      ϱ₁ = (2 - r) μ^(r-1),  ϱ₂ = (r - 1) μ^(r-2)

  which makes ``φ`` C¹ at ``|e| = μ`` (no singular ``|e|^(r-1)`` near zero). The condition
  "or R̄_i = 0" of eq. 14 (the OCR is unclear) is not used: the switch is on ``|e|`` alone;
- control law (eq. 17)::

      τ = M₀(q̈_r - λ₁ ė - λ₂ φ̇) + C₀ q̇ + G₀ + F₀(q̇) - τ_ext - M₀(η w(s) + β s)

  with ``τ_ext = J(q)ᵀ f_ext`` (``f_ext = [force N; moment N·m]`` in the world frame at the tool),
  ``φ̇ = (∂φ/∂e) ė`` taken by CasADi from the same ``φ`` expression (never by hand), and the
  switching ``w(s) = sign(s)`` (eq. 17) or ``sat(s/δ)`` (eq. 26, boundary layer ``δ`` [rad/s]).

``M₀, C₀ q̇, G₀`` are :mod:`plant.dynamics` functions evaluated on the *controller's own* robot
parameters ``p_dyn`` (nominal, calibrated or deliberately perturbed), passed as an input, so one
function serves every robot with ``n`` joints. ``F₀`` is that robot's friction model
(:func:`plant.dynamics.dynamics_functions` ``.friction``); eq. 11 has no friction term, so the
nominal friction is compensated together with ``C₀ q̇ + G₀`` (zero for planar2).

Units of the gains: ``η`` [rad/s²] (must exceed the mismatch plus disturbance seen in joint
acceleration, eqs. 18-22), ``β`` [1/s]; ``μ`` [rad]; ``δ`` [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from controllers import defaults
from plant.dynamics import dynamics_functions
from plant.kinematics import jacobian_function
from plant.structure import as_structure

SWITCHING = {"sign": 0.0, "sat": 1.0}

#: Names of the inputs of :func:`ntsm_function`, in order.
NTSM_INPUTS = (
    "q",
    "qd",
    "q_r",
    "qd_r",
    "qdd_r",
    "f_ext",
    "p_dyn",
    "lambda1",
    "lambda2",
    "ratio",
    "mu",
    "eta",
    "beta",
    "delta",
    "sat",
)
#: Names of the outputs of :func:`ntsm_function`, in order.
NTSM_OUTPUTS = ("tau", "s", "e", "phi", "phi_dot")
_VECTOR_GAINS = ("lambda1", "lambda2", "eta", "beta", "delta")


def phi_expression(e: ca.SX, ratio: ca.SX, mu: ca.SX) -> ca.SX:
    """Elementwise ``φ(e)`` of eq. 14 (see the module docstring); C¹ at ``|e| = μ``.

    The outer branch uses ``max(|e|, μ)`` so that neither branch (CasADi evaluates both) nor its
    derivative produces ``inf``/``NaN`` at ``e = 0``.

    Parameters
    ----------
    e : casadi.SX
        Joint errors ``q − q_r`` [rad].
    ratio : casadi.SX
        ``r = b/a``, ``1/2 < r < 1``.
    mu : casadi.SX
        Band ``μ`` [rad] of the quadratic inner branch, > 0.

    Returns
    -------
    casadi.SX
        ``φ(e)``, elementwise, in rad^r.
    """
    abs_e = ca.fabs(e)
    sgn = ca.sign(e)
    outer = ca.fmax(abs_e, mu) ** ratio * sgn
    rho1 = (2 - ratio) * mu ** (ratio - 1)
    rho2 = (ratio - 1) * mu ** (ratio - 2)
    inner = rho1 * e + rho2 * e**2 * sgn
    return ca.if_else(abs_e > mu, outer, inner)


@cache
def phi_function(n: int = 1) -> ca.Function:
    """``phi(e(n), ratio, mu) -> (phi(n), dphi_de(n))`` (eq. 14 and its elementwise slope).

    Parameters
    ----------
    n : int, optional
        Number of joints (default 1).

    Returns
    -------
    casadi.Function
        :func:`phi_expression` and its slope ``∂φ/∂e`` taken by CasADi. Built once per ``n``.

    Examples
    --------
    At the band edge ``|e| = μ`` both branches give ``μ^r`` and the slope ``r μ^(r−1)``:

    >>> from controllers.ntsm import phi_function
    >>> phi, slope = phi_function(1)(0.01, 0.6, 0.01)
    >>> round(float(phi), 9), round(0.01**0.6, 9)
    (0.063095734, 0.063095734)
    >>> round(float(slope), 9), round(0.6 * 0.01**-0.4, 9)
    (3.785744067, 3.785744067)
    """
    e = ca.SX.sym("e", n)
    ratio, mu = ca.SX.sym("ratio"), ca.SX.sym("mu")
    phi = phi_expression(e, ratio, mu)
    slope = ca.diag(ca.jacobian(phi, e))
    return ca.Function(
        "phi", [e, ratio, mu], [phi, slope], ["e", "ratio", "mu"], ["phi", "dphi_de"]
    )


@cache
def ntsm_function(n: object) -> ca.Function:
    """The NTSM law as one CasADi function (inputs :data:`NTSM_INPUTS`, outputs
    :data:`NTSM_OUTPUTS`): ``tau`` [N·m], ``s`` [rad/s], ``e`` [rad], ``phi``, ``phi_dot``.

    ``ratio = b/a``, ``mu`` are scalars; ``lambda1, lambda2, eta, beta, delta`` have length ``n``;
    ``sat`` = 1 selects ``sat(s/δ)`` (eq. 26), 0 selects ``sign(s)`` (eq. 17).

    Parameters
    ----------
    n : int or plant.structure.ChainStructure
        The chain: a joint count (DH) or a structure (:func:`plant.structure.as_structure`).

    Returns
    -------
    casadi.Function
        The law of the module docstring; ``p_dyn`` is the *controller's* robot
        (:meth:`plant.robot.Robot.dynamic_parameters`). Built once per ``n``.

    Examples
    --------
    On the reference (``q = q_r``, ``q̇ = q̇_r``) the sliding variable is zero and, with no
    external force, the torque is the inverse dynamics of the reference acceleration:

    >>> import numpy as np
    >>> from plant.catalog import load_robot
    >>> from plant.dynamics import dynamics_functions
    >>> from controllers.ntsm import NtsmParameters, ntsm_function
    >>> p_dyn = load_robot("planar2").dynamic_parameters()
    >>> gains = NtsmParameters.for_step(2, 0.01)
    >>> q, qd, qdd_r = np.array([0.3, 0.5]), np.array([0.2, -0.1]), np.array([1.0, 2.0])
    >>> tau, s, e, phi, phi_dot = ntsm_function(2)(q, qd, q, qd, qdd_r, np.zeros(6), p_dyn,
    ...                                            *gains.arguments())
    >>> np.asarray(s).ravel().tolist(), np.asarray(e).ravel().tolist()
    ([0.0, 0.0], [0.0, 0.0])
    >>> tau_id = dynamics_functions(2).inverse_dynamics(q, qd, qdd_r, p_dyn)
    >>> bool(np.allclose(np.asarray(tau), np.asarray(tau_id), rtol=1e-12, atol=0))
    True
    """
    chain = as_structure(n)
    n = chain.n
    dyn = dynamics_functions(chain)
    jac = jacobian_function(chain)
    sym = ca.SX.sym
    q, qd, q_r, qd_r, qdd_r = (sym(name, n) for name in NTSM_INPUTS[:5])
    f_ext = sym("f_ext", 6)
    p_dyn = sym("p_dyn", chain.n_dynamic_parameters)
    lambda1, lambda2 = sym("lambda1", n), sym("lambda2", n)
    ratio, mu = sym("ratio"), sym("mu")
    eta, beta, delta = sym("eta", n), sym("beta", n), sym("delta", n)
    sat = sym("sat")

    e = q - q_r
    ed = qd - qd_r
    phi, slope = phi_function(n)(e, ratio, mu)
    phi_dot = slope * ed  # (∂φ/∂e) ė, eq. 16; ∂φ/∂e is CasADi's Jacobian of eq. 14 (diagonal)
    s = ed + lambda1 * e + lambda2 * phi
    switch = ca.if_else(sat > 0.5, ca.fmin(ca.fmax(s / delta, -1), 1), ca.sign(s))
    M0 = dyn.mass_matrix(q, p_dyn)
    bias = (
        dyn.coriolis_vector(q, qd, p_dyn) + dyn.gravity_vector(q, p_dyn) + dyn.friction(qd, p_dyn)
    )
    J = jac(q, p_dyn[: chain.n_kinematic_parameters])
    tau_ext = J.T @ f_ext
    tau = (
        M0 @ (qdd_r - lambda1 * ed - lambda2 * phi_dot)
        + bias
        - tau_ext
        - M0 @ (eta * switch + beta * s)
    )
    return ca.Function(
        "ntsm",
        [q, qd, q_r, qd_r, qdd_r, f_ext, p_dyn, lambda1, lambda2, ratio, mu, eta, beta, delta, sat],
        [tau, s, e, phi, phi_dot],
        list(NTSM_INPUTS),
        list(NTSM_OUTPUTS),
    )


def _positive_vector(value, n: int, name: str) -> np.ndarray:
    a = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"NTSM parameter {name} = {a.tolist()}: expected {n} finite values > 0")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class NtsmParameters:
    """Gains of the NTSM law for ``n`` joints (scalars are broadcast to every joint).

    Defaults: :data:`controllers.defaults.NTSM`, the HRI scenario's gains for a 10 ms step
    (``lambda1 = 5 /s``, ``lambda2 = 1``, ``b/a = 0.6``, ``mu = 0.01 rad``, ``eta = 2 rad/s²``,
    ``beta = 10 /s``, ``delta = 0.1 rad/s``, saturation); :meth:`for_step` picks the set for a
    step. The paper's values are unreadable.

    Parameters
    ----------
    n : int
        Number of joints, >= 1.
    lambda1 : numpy.ndarray or float, optional
        ``λ₁`` [1/s] per joint, > 0 (default 5).
    lambda2 : numpy.ndarray or float, optional
        ``λ₂`` per joint, > 0 (default 1).
    ratio : float, optional
        ``r = b/a``, ``1/2 < r < 1`` (default 0.6).
    mu : float, optional
        Band ``μ`` of ``φ`` [rad], > 0 (default 0.01).
    eta : numpy.ndarray or float, optional
        Switching gain ``η`` [rad/s²] per joint, > 0 (default 2).
    beta : numpy.ndarray or float, optional
        Linear reaching gain ``β`` [1/s] per joint, > 0 (default 10).
    delta : numpy.ndarray or float, optional
        Boundary layer ``δ`` [rad/s] per joint, > 0 (default 0.1), used with ``"sat"``.
    switching : str, optional
        ``"sat"`` (eq. 26, default) or ``"sign"`` (eq. 17).

    Raises
    ------
    ValueError
        When a gain is not finite or out of its range (the message names it).
    """

    n: int
    lambda1: np.ndarray | float = defaults.NTSM["lambda1"]
    lambda2: np.ndarray | float = defaults.NTSM["lambda2"]
    ratio: float = defaults.NTSM["ratio"]
    mu: float = defaults.NTSM["mu"]
    eta: np.ndarray | float = defaults.NTSM["eta"]
    beta: np.ndarray | float = defaults.NTSM["beta"]
    delta: np.ndarray | float = defaults.NTSM["delta"]
    switching: str = defaults.NTSM["switching"]

    @classmethod
    def for_step(cls, n: int, step: float) -> NtsmParameters:
        """The default gains for a communication step [s].

        See :func:`controllers.defaults.ntsm_for_step`.

        Parameters
        ----------
        n : int
            Number of joints.
        step : float
            Communication step [s]; at or below 2 ms the fine gains apply.

        Returns
        -------
        NtsmParameters
            The gains for ``n`` joints.
        """
        return cls(n, **defaults.ntsm_for_step(step))

    def __post_init__(self) -> None:
        if int(self.n) != self.n or self.n < 1:
            raise ValueError(f"NTSM parameter n = {self.n!r}: expected a positive joint count")
        for name in _VECTOR_GAINS:
            object.__setattr__(self, name, _positive_vector(getattr(self, name), self.n, name))
        if not 0.5 < self.ratio < 1:
            raise ValueError(f"NTSM parameter ratio (b/a) = {self.ratio!r}: expected 1/2 < b/a < 1")
        if not (np.isfinite(self.mu) and self.mu > 0):
            raise ValueError(f"NTSM parameter mu = {self.mu!r}: expected a band > 0 rad")
        if self.switching not in SWITCHING:
            raise ValueError(
                f"NTSM parameter switching = {self.switching!r}: expected 'sign' or 'sat'"
            )

    def arguments(self) -> list:
        """The gain inputs of :func:`ntsm_function` (``lambda1`` .. ``sat``), in order.

        Returns
        -------
        list
            ``[lambda1 (n), lambda2 (n), ratio, mu, eta (n), beta (n), delta (n), sat]`` with
            ``sat`` 1.0 for ``"sat"`` and 0.0 for ``"sign"``.
        """
        return [
            self.lambda1,
            self.lambda2,
            float(self.ratio),
            float(self.mu),
            self.eta,
            self.beta,
            self.delta,
            SWITCHING[self.switching],
        ]


def ntsm_torque(q, qd, q_r, qd_r, qdd_r, f_ext, p_dyn, params: NtsmParameters) -> np.ndarray:
    """Convenience: ``tau`` [N·m] (shape (n,)) of the NTSM law for numpy arguments (slow path).

    Parameters
    ----------
    q : array_like
        Joint angles [rad], (n,).
    qd : array_like
        Joint velocities [rad/s], (n,).
    q_r : array_like
        Reference angles [rad], (n,).
    qd_r : array_like
        Reference velocities [rad/s], (n,).
    qdd_r : array_like
        Reference accelerations [rad/s²], (n,).
    f_ext : array_like
        Measured wrench ``[force (N); moment (N·m)]`` in the world frame at the tool, (6,).
    p_dyn : array_like
        The controller's packed dynamic parameters.
    params : NtsmParameters
        The gains (``params.n`` joints).

    Returns
    -------
    numpy.ndarray
        Joint torques [N·m], (n,).
    """
    out = ntsm_function(params.n)(q, qd, q_r, qd_r, qdd_r, f_ext, p_dyn, *params.arguments())
    return np.asarray(out[0]).ravel()
