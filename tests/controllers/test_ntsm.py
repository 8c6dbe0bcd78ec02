"""NTSM law (Liu et al. 2025, eqs. 11-17, 26) against independent truth.

- φ (eq. 14) is C¹ at μ: values and slopes from both sides, slopes against finite differences;
- τ equals an independent numpy recomputation of eq. 17 with the closed-form M, C, G of the
  Feng, Yu & Man (2002) two-link arm, at 1e-12;
- with model mismatch and a bounded disturbance the planar arm reaches |e| < 1e-3 rad within the
  finite-time bound of eqs. 22 and 25;
- sat(s/δ) (eq. 26) gives orders of magnitude less control total variation than sign(s).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controllers.ntsm import NtsmParameters, ntsm_function, ntsm_torque, phi_function
from plant.catalog import load_robot
from plant.compiled import BufferedCall
from plant.dynamics import dynamics_functions
from plant.plant_model import plant_step_function

M1, M2, R1, R2, J1, J2, G = 0.5, 1.5, 1.0, 0.8, 5.0, 5.0, 9.8


def phi(e, ratio, mu):
    out = phi_function(np.size(e))(e, ratio, mu)
    return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()


@pytest.mark.parametrize("ratio", [0.55, 0.6, 5 / 7, 0.9])
@pytest.mark.parametrize("mu", [1e-3, 0.05])
def test_phi_is_c1_at_mu(ratio, mu):
    eps = 1e-9 * mu
    for sign in (1.0, -1.0):
        inside = sign * (mu - eps)
        outside = sign * (mu + eps)
        v_in, d_in = phi(inside, ratio, mu)
        v_out, d_out = phi(outside, ratio, mu)
        # value continuous: the jump across 2 eps is only the slope times 2 eps
        assert abs(v_out[0] - v_in[0]) <= 3 * eps * d_in[0] + 1e-15
        assert v_out[0] == pytest.approx(sign * mu**ratio, rel=1e-8)
        # slope continuous and equal to the outer branch's r |e|^(r-1)
        assert d_in[0] == pytest.approx(d_out[0], rel=1e-7)
        assert d_out[0] == pytest.approx(ratio * mu ** (ratio - 1), rel=1e-7)


def test_phi_slope_matches_finite_differences_and_is_finite_at_zero():
    ratio, mu = 0.6, 1e-2
    e = np.array([-0.3, -mu * 1.5, -mu * 0.4, -1e-9, 0.0, 1e-9, mu * 0.7, mu * 2, 0.4])
    v, d = phi(e, ratio, mu)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(d))
    h = 1e-7 * mu
    fd = (phi(e + h, ratio, mu)[0] - phi(e - h, ratio, mu)[0]) / (2 * h)
    np.testing.assert_allclose(d, fd, rtol=1e-6)
    # odd function, monotone increasing
    np.testing.assert_allclose(phi(-e, ratio, mu)[0], -v, rtol=0, atol=1e-15)
    assert np.all(d > 0)


# ----------------------------------------------------------------- closed-form check of eq. 17
def feng_model(q, qd):
    """Closed-form M, C q̇, G of Feng, Yu & Man (2002), vertical plane, gravity along -y."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array(
        [
            [
                (M1 + M2) * R1**2 + M2 * R2**2 + 2 * M2 * R1 * R2 * c2 + J1,
                M2 * R2**2 + M2 * R1 * R2 * c2,
            ],
            [M2 * R2**2 + M2 * R1 * R2 * c2, M2 * R2**2 + J2],
        ]
    )
    Cqd = np.array(
        [
            -M2 * R1 * R2 * s2 * (2 * qd[0] * qd[1] + qd[1] ** 2),
            M2 * R1 * R2 * s2 * qd[0] ** 2,
        ]
    )
    Gv = np.array(
        [
            (M1 + M2) * R1 * G * np.cos(q[0]) + M2 * R2 * G * np.cos(q[0] + q[1]),
            M2 * R2 * G * np.cos(q[0] + q[1]),
        ]
    )
    return M, Cqd, Gv


def feng_jacobian(q):
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    return np.array(
        [
            [-R1 * s1 - R2 * s12, -R2 * s12],
            [R1 * c1 + R2 * c12, R2 * c12],
            [0.0, 0.0],
            [0.0, 0.0],
            [0.0, 0.0],
            [1.0, 1.0],
        ]
    )


def eq17_numpy(q, qd, q_r, qd_r, qdd_r, f_ext, p: NtsmParameters):
    """Independent recomputation of eq. 17 with hand-written φ and φ' (eq. 14)."""
    r, mu = p.ratio, p.mu
    e, ed = q - q_r, qd - qd_r
    a = np.abs(e)
    dphi = np.where(
        a > mu,
        r * np.maximum(a, mu) ** (r - 1),
        (2 - r) * mu ** (r - 1) + 2 * (r - 1) * mu ** (r - 2) * a,
    )
    ph = np.where(
        a > mu,
        np.maximum(a, mu) ** r * np.sign(e),
        (2 - r) * mu ** (r - 1) * e + (r - 1) * mu ** (r - 2) * e**2 * np.sign(e),
    )
    s = ed + p.lambda1 * e + p.lambda2 * ph
    w = np.clip(s / p.delta, -1, 1) if p.switching == "sat" else np.sign(s)
    M, Cqd, Gv = feng_model(q, qd)
    tau_ext = feng_jacobian(q).T @ f_ext
    return (
        M @ (qdd_r - p.lambda1 * ed - p.lambda2 * dphi * ed)
        + Cqd
        + Gv
        - tau_ext
        - M @ (p.eta * w + p.beta * s)
    )


@pytest.mark.parametrize("switching", ["sat", "sign"])
def test_tau_equals_numpy_recomputation_of_eq17_for_feng_arm(switching):
    robot = load_robot("planar2")
    p_dyn = robot.dynamic_parameters()
    params = NtsmParameters(
        2,
        lambda1=[4.0, 6.0],
        lambda2=[1.5, 2.5],
        ratio=5 / 7,
        mu=0.02,
        eta=[3.0, 4.0],
        beta=[7.0, 9.0],
        delta=[0.3, 0.5],
        switching=switching,
    )
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(50):
        q, qd, q_r, qd_r, qdd_r = (rng.uniform(-2, 2, 2) for _ in range(5))
        if rng.random() < 0.4:  # exercise the |e| <= mu branch
            q_r = q + rng.uniform(-0.02, 0.02, 2)
        f_ext = rng.uniform(-20, 20, 6)
        tau = ntsm_torque(q, qd, q_r, qd_r, qdd_r, f_ext, p_dyn, params)
        ref = eq17_numpy(q, qd, q_r, qd_r, qdd_r, f_ext, params)
        worst = max(worst, np.max(np.abs(tau - ref) / np.maximum(1.0, np.abs(ref))))
    assert worst < 1e-12


def test_bad_parameters_name_the_parameter():
    with pytest.raises(ValueError, match="ratio"):
        NtsmParameters(2, ratio=1.2)
    with pytest.raises(ValueError, match="eta"):
        NtsmParameters(2, eta=[1.0, -1.0])
    with pytest.raises(ValueError, match="switching"):
        NtsmParameters(2, switching="tanh")


# ------------------------------------------------------------------ closed-loop simulations
def _reference(t):
    q_r = np.array([0.6 + 0.3 * np.sin(t), -0.4 + 0.2 * np.cos(1.5 * t)])
    qd_r = np.array([0.3 * np.cos(t), -0.3 * np.sin(1.5 * t)])
    qdd_r = np.array([-0.3 * np.sin(t), -0.45 * np.cos(1.5 * t)])
    return q_r, qd_r, qdd_r


def _disturbance(t):
    return np.array([1.0 * np.sin(3 * t) + 0.5 * np.cos(7 * t), 0.8 * np.cos(5 * t)])


def simulate_planar(params: NtsmParameters, h: float, stop: float, e0):
    """Closed loop: true planar2 plant, controller with perturbed masses, bounded τ_d, ZOH."""
    true = load_robot("planar2")
    model = replace(true, mass=true.mass * np.array([1.3, 0.75]))  # +30 %, -25 %
    p_true, p_model = true.dynamic_parameters(), model.dynamic_parameters()
    law = BufferedCall(ntsm_function(2))
    law.args[6][:] = p_model
    for i, value in enumerate(params.arguments()):
        law.args[7 + i][:] = value
    step = BufferedCall(plant_step_function(2, 1))
    step.args[2][:] = p_true
    step.args[3][0] = h
    fd = BufferedCall(dynamics_functions(2).forward_dynamics)
    fd.args[3][:], fd.args[5][:] = 0.0, p_true
    n = int(round(stop / h))
    q_r, qd_r, _ = _reference(0.0)
    x = np.concatenate([q_r + e0, qd_r])
    out = {k: np.empty((n, 2)) for k in ("e", "s", "tau", "delta")}
    for k in range(n):
        t = k * h
        q_r, qd_r, qdd_r = _reference(t)
        tau_d = _disturbance(t)
        law.args[0][:], law.args[1][:] = x[:2], x[2:]
        law.args[2][:], law.args[3][:], law.args[4][:] = q_r, qd_r, qdd_r
        law()
        tau, s, e = law.res[0].copy(), law.res[1].copy(), law.res[2].copy()
        # Δ' = ṡ + η w(s) + β s along the trajectory, with ṡ from the TRUE dynamics (eqs. 15-16)
        fd.args[0][:], fd.args[1][:], fd.args[2][:], fd.args[4][:] = x[:2], x[2:], tau, tau_d
        fd()
        qdd = fd.res[0]
        ed = x[2:] - qd_r
        s_dot = qdd - qdd_r + params.lambda1 * ed + params.lambda2 * law.res[4]
        w = np.clip(s / params.delta, -1, 1) if params.switching == "sat" else np.sign(s)
        out["delta"][k] = s_dot + params.eta * w + params.beta * s
        out["e"][k], out["s"][k], out["tau"][k] = e, s, tau
        step.args[0][:] = x
        step.args[1][:2], step.args[1][2:8], step.args[1][8:] = tau, 0.0, tau_d
        step()
        x = step.res[0].copy()
    out["time"] = np.arange(n) * h
    return out


def test_finite_time_convergence_within_bound_of_eqs_22_and_25():
    """Assumptions: continuous-time bound applied to a 0.1 ms ZOH loop; ρ = η − sup‖Δ'‖ with Δ'
    (mismatch + disturbance in ṡ) taken along this trajectory; |e(t_r)| bounded by the largest
    |e_i| before t_r; μ < 1e-3 rad so reaching the band |e| <= μ means |e| < 1e-3 rad."""
    eta = 12.0
    params = NtsmParameters(
        2, lambda1=4.0, lambda2=2.0, ratio=0.6, mu=5e-4, eta=eta, beta=2.0, switching="sign"
    )
    h, stop = 1e-4, 3.0
    e0 = np.array([0.4, -0.3])
    r = simulate_planar(params, h, stop, e0)
    sup_delta = np.max(np.linalg.norm(r["delta"], axis=1))
    rho = eta - sup_delta
    assert rho > 0, f"η = {eta} does not dominate the mismatch sup‖Δ'‖ = {sup_delta}"
    V0 = 0.5 * float(r["s"][0] @ r["s"][0])
    t_r = 2 * np.sqrt(V0) / rho  # eq. 22
    ratio = params.ratio
    e_tr = np.max(np.abs(r["e"][r["time"] <= t_r]), axis=0)
    lam1, lam2 = params.lambda1, params.lambda2
    t_s = t_r + np.max(
        1 / (lam1 * (1 - ratio)) * np.log((lam1 * e_tr ** (1 - ratio) + lam2) / lam2)
    )  # eq. 25
    assert t_s < stop - 0.5
    inside = np.all(np.abs(r["e"]) < 1e-3, axis=1)
    last_outside = np.flatnonzero(~inside)
    t_reach = r["time"][last_outside[-1] + 1] if last_outside.size else 0.0
    assert inside[-1]
    assert t_reach <= t_s, f"|e| < 1e-3 rad from t = {t_reach:.3f} s, bound t_s = {t_s:.3f} s"
    # the sliding surface itself is reached within t_r (up to the ZOH chattering band)
    band = 2 * (eta + sup_delta) * h
    after = r["time"] >= t_r
    assert np.max(np.abs(r["s"][after])) <= band


def test_saturation_removes_chattering():
    common = dict(lambda1=4.0, lambda2=2.0, ratio=0.6, mu=5e-3, eta=8.0, beta=5.0)
    h, stop, e0 = 1e-3, 3.0, np.array([0.2, -0.1])
    tv = {}
    for switching, delta in (("sign", 0.05), ("sat", 0.05)):
        params = NtsmParameters(2, delta=delta, switching=switching, **common)
        r = simulate_planar(params, h, stop, e0)
        tv[switching] = np.sum(np.abs(np.diff(r["tau"], axis=0)))
        assert np.max(np.abs(r["e"][r["time"] > 2.0])) < 5e-3
    assert tv["sign"] > 100 * tv["sat"], tv


def eq17_on_robot(q, qd, q_r, qd_r, qdd_r, f_ext, robot, p: NtsmParameters):
    """Eq. 17 in numpy on any robot: ``τ = ID(q, q̇, a) − Jᵀ f_ext`` with the commanded
    acceleration ``a = q̈_r − λ₁ė − λ₂φ̇ − η w(s) − β s``, ``ID`` the plant's inverse dynamics
    (``M a + C q̇ + G + F``): the law is rebuilt from its definition, not from the NTSM's terms."""
    from plant.kinematics import jacobian_function

    r, mu = p.ratio, p.mu
    e, ed = q - q_r, qd - qd_r
    a = np.abs(e)
    ph = np.where(a > mu, a**r * np.sign(e), (2 - r) * mu ** (r - 1) * e
                  + (r - 1) * mu ** (r - 2) * e**2 * np.sign(e))
    dphi = np.where(a > mu, r * np.maximum(a, 1e-300) ** (r - 1),
                    (2 - r) * mu ** (r - 1) + 2 * (r - 1) * mu ** (r - 2) * a)
    s = ed + p.lambda1 * e + p.lambda2 * ph
    w = np.clip(s / p.delta, -1, 1) if p.switching == "sat" else np.sign(s)
    acc = qdd_r - p.lambda1 * ed - p.lambda2 * dphi * ed - p.eta * w - p.beta * s
    dyn = dynamics_functions(robot.n)
    tau_id = np.asarray(dyn.inverse_dynamics(q, qd, acc, robot.dynamic_parameters())).ravel()
    J = np.asarray(jacobian_function(robot.n)(q, robot.kinematic_parameters()))
    return tau_id - J.T @ f_ext


def test_tau_equals_eq17_rebuilt_on_the_kr5():
    robot = load_robot("kr5_arc_true")
    params = NtsmParameters.for_step(6, 0.01)
    rng = np.random.default_rng(7)
    q0 = np.array([0.0, -1.0, 1.0, 0.0, 1.0, 0.0])
    worst = 0.0
    for i in range(40):
        q = q0 + rng.uniform(-0.3, 0.3, 6)
        q_r = q + rng.uniform(-0.05, 0.05, 6) * (0.1 if i % 3 == 0 else 1.0)  # both φ branches
        qd, qd_r, qdd_r = (rng.uniform(-1, 1, 6) for _ in range(3))
        f_ext = rng.uniform(-10, 10, 6)
        tau = ntsm_torque(q, qd, q_r, qd_r, qdd_r, f_ext, robot.dynamic_parameters(), params)
        ref = eq17_on_robot(q, qd, q_r, qd_r, qdd_r, f_ext, robot, params)
        worst = max(worst, np.max(np.abs(tau - ref)) / np.max(np.abs(ref)))
    assert worst < 1e-12
