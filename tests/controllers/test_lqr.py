"""controllers.lqr against closed forms, Riccati residuals, simulation and its bad-input rules."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from controllers.ioic_model import outer_loop_matrices
from controllers.lqr import kleinman_iteration, learned_gain_report, lqr_reference, lyapunov_cost


def test_double_integrator_closed_form():
    # x'' = u, J = ∫ q1 x² + q2 ẋ² + r u²: K = [√(q1/r), √(q2/r + 2√(q1/r))]
    q1, q2, r = 4.0, 3.0, 0.5
    A = [[0, 1], [0, 0]]
    K, P, eigs = lqr_reference(A, [[0], [1]], np.diag([q1, q2]), [[r]])
    k1 = np.sqrt(q1 / r)
    np.testing.assert_allclose(K.ravel(), [k1, np.sqrt(q2 / r + 2 * k1)], rtol=1e-12)
    np.testing.assert_allclose(
        np.sort(np.real(eigs)), np.sort(np.real(np.roots([1, K[0, 1], K[0, 0]])))
    )


def test_scalar_closed_form():
    a, b, q, r = 1.5, 2.0, 3.0, 0.7  # unstable plant
    K, P, _ = lqr_reference([[a]], [[b]], [[q]], [[r]])
    p = (a * r + np.sqrt(a**2 * r**2 + b**2 * q * r)) / b**2
    assert P[0, 0] == pytest.approx(p, rel=1e-12)
    assert K[0, 0] == pytest.approx(b * p / r, rel=1e-12)


def test_outer_loop_riccati_residual_and_optimal_impedance():
    A, B = outer_loop_matrices(0.2, 1.0, 500.0)
    Q, R = np.diag([100.0, 1.0, 0.1]), np.array([[0.1]])
    K, P, eigs = lqr_reference(A, B, Q, R)
    res = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.linalg.norm(res) < 1e-9 * np.linalg.norm(Q)
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ P), rtol=1e-10)
    assert np.all(eigs.real < 0)
    # documented default: M_d ≈ 2.09 kg, B_d ≈ 48.2 N·s/m, K_d ≈ 545 N/m
    k1, k2, k3 = K.ravel()
    assert (1 / k3, k2 / k3, k1 / k3) == pytest.approx((2.086, 48.15, 545.2), rel=2e-3)


def test_kleinman_converges_quadratically_and_monotonically():
    A, B = outer_loop_matrices(0.2, 1.0, 500.0)
    Q, R = np.diag([100.0, 1.0, 0.1]), np.array([[0.1]])
    K_opt, P_opt, _ = lqr_reference(A, B, Q, R)
    hist = kleinman_iteration(A, B, Q, R, [[40.0, 10.0, 0.2]], tol=1e-13)
    errs = [np.linalg.norm(P - P_opt) / np.linalg.norm(P_opt) for _, P in hist]
    assert errs[-1] < 1e-10
    assert np.linalg.norm(hist[-1][0] - K_opt) / np.linalg.norm(K_opt) < 1e-9
    for (_, P0), (_, P1) in zip(hist, hist[1:], strict=False):  # P_k ⪰ P_{k+1} ⪰ P*
        assert np.linalg.eigvalsh(P0 - P1).min() > -1e-9 * np.linalg.norm(P0)
    big = [(e0, e1) for e0, e1 in zip(errs, errs[1:], strict=False) if 1e-6 < e0 < 0.1]
    assert big, "no iterates in the quadratic region"
    for e0, e1 in big:  # quadratic convergence: e_{k+1} <= C e_k²
        assert e1 <= 10 * e0**2


def test_report_cost_matches_simulated_cost():
    A, B = outer_loop_matrices(0.2, 1.0, 500.0)
    Q, R = np.diag([100.0, 1.0, 0.1]), np.array([[0.1]])
    K = np.array([[200.0, 20.0, 0.4]])
    x0 = np.array([0.01, 0.0, 2.0])
    rep = learned_gain_report(A, B, Q, R, K, x0)
    Acl = A - B @ K

    def rhs(t, z):
        x = z[:3]
        u = -K @ x
        return np.r_[Acl @ x, x @ Q @ x + u @ R @ u]

    sol = scipy.integrate.solve_ivp(rhs, (0, 20), np.r_[x0, 0], rtol=1e-11, atol=1e-13)
    assert rep.cost_learned == pytest.approx(sol.y[3, -1], rel=1e-7)
    assert rep.stable and rep.cost_ratio > 1.0
    assert rep.relative_error == pytest.approx(
        np.linalg.norm(K - rep.K_optimal) / np.linalg.norm(rep.K_optimal)
    )
    md = rep.to_markdown()
    assert "| relative error" in md and "cost ratio" in md and md.count("\n") == 11


def test_report_of_optimal_and_unstable_gains():
    A, B = outer_loop_matrices(0.2, 1.0, 500.0)
    Q, R = np.diag([100.0, 1.0, 0.1]), np.array([[0.1]])
    K_opt, _, _ = lqr_reference(A, B, Q, R)
    rep = learned_gain_report(A, B, Q, R, K_opt)
    assert rep.relative_error == 0.0 and rep.cost_ratio == pytest.approx(1.0, abs=1e-10)
    bad = learned_gain_report(A, B, Q, R, [[-1.0, 0.0, 0.0]])
    assert not bad.stable and bad.cost_learned == np.inf and "NO" in str(bad)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 4), m=st.integers(1, 2))
def test_random_systems_kleinman_reaches_care(seed, n, m):
    rng = np.random.default_rng(seed)
    A = rng.uniform(-2, 2, (n, n))
    B = rng.uniform(-1, 1, (n, m)) + 0.3 * np.eye(n, m)
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    assume(np.linalg.svd(ctrb, compute_uv=False)[-1] >= 1e-2)  # well controllable
    Q = np.diag(rng.uniform(0.5, 5, n))
    R = np.diag(rng.uniform(0.5, 2, m))
    K0, _, _ = lqr_reference(A, B, np.eye(n), np.eye(m))  # stabilising, not optimal
    K_opt, P_opt, _ = lqr_reference(A, B, Q, R)
    hist = kleinman_iteration(A, B, Q, R, K0, tol=1e-13, max_iter=60)
    K_last = hist[-1][0]
    assert np.linalg.norm(K_last - K_opt) <= 1e-8 * np.linalg.norm(K_opt)
    # independent check of the Lyapunov solve: residual of the last cost matrix
    Ak = A - B @ K_last
    P = lyapunov_cost(A, B, Q, R, K_last)
    assert np.linalg.norm(Ak.T @ P + P @ Ak + Q + K_last.T @ R @ K_last) < 1e-8 * np.linalg.norm(P)
    assert scipy.linalg.norm(P - P_opt) <= 1e-7 * scipy.linalg.norm(P_opt)


A_OL, B_OL = outer_loop_matrices(0.2, 1.0, 500.0)
Q_OK, R_OK = np.diag([100.0, 1.0, 0.1]), np.array([[0.1]])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((A_OL, B_OL, np.diag([1.0, -1.0, 1.0]), R_OK), "Q must be positive semidefinite"),
        ((A_OL, B_OL, Q_OK, [[0.0]]), "R must be positive definite"),
        ((A_OL, B_OL, Q_OK, [[-1.0]]), "R must be positive definite"),
        ((A_OL, B_OL, np.triu(np.ones((3, 3))), R_OK), "Q must be symmetric"),
        ((np.diag([1.0, -1.0]), [[0.0], [1.0]], np.eye(2), [[1.0]]), "not stabilisable"),
        ((np.diag([1.0, -1.0]), [[1.0], [1.0]], np.diag([0.0, 1.0]), [[1.0]]), "not detectable"),
        ((A_OL, B_OL, np.eye(2), R_OK), "Q must be 3x3"),
        ((A_OL, np.ones((2, 1)), Q_OK, R_OK), "B must have 3 rows"),
    ],
)
def test_bad_input_messages(args, message):
    with pytest.raises(ValueError, match=message):
        lqr_reference(*args)


def test_non_stabilising_K0_message():
    with pytest.raises(ValueError, match=r"K0 = .* is not stabilising.*negative real part"):
        kleinman_iteration(A_OL, B_OL, Q_OK, R_OK, [[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="Q must be positive semidefinite"):
        kleinman_iteration(A_OL, B_OL, -Q_OK, R_OK, [[40.0, 10.0, 0.2]])
    with pytest.raises(ValueError, match="K_learned must have shape"):
        learned_gain_report(A_OL, B_OL, Q_OK, R_OK, [1.0, 2.0])
