"""Impedance ↔ gain conversions (eqs. 1, 5), the outer-loop model (eq. 4) and the blend (eq. 10)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.blend import blend
from controllers.ioic_model import (
    gain_from_impedance,
    impedance_from_gain,
    impedance_functions,
    outer_loop_matrices,
)


def test_outer_loop_matches_eq4():
    K_h, K_f, K_c = 0.3, 1.2, 700.0
    A, B = outer_loop_matrices(K_h, K_f, K_c)
    np.testing.assert_array_equal(A, [[0, 1, 0], [0, 0, 0], [K_c / K_h, 0, -K_f / K_h]])
    np.testing.assert_array_equal(B, [[0], [1], [0]])


@settings(max_examples=30, deadline=None)
@given(
    M=st.floats(0.1, 50.0),
    B=st.floats(0.0, 500.0),
    K=st.floats(0.0, 5000.0),
    X=st.lists(st.floats(-10, 10), min_size=3, max_size=3),
)
def test_conversions_round_trip_and_match_eq1(M, B, K, X):
    gain = gain_from_impedance(M, B, K)
    np.testing.assert_allclose(gain, [K / M, B / M, 1 / M], rtol=1e-14)
    back = impedance_from_gain(gain)
    np.testing.assert_allclose(back, (M, B, K), rtol=1e-12, atol=1e-12)
    # u_e = −K X reproduces eq. 1: M ë + B ė + K e = −f
    e, ed, f = X
    edd = float(-gain @ np.array(X))
    assert M * edd + B * ed + K * e == pytest.approx(-f, abs=1e-9 * (1 + abs(f) + K * abs(e)))
    acc, _, _ = impedance_functions()
    assert float(acc(X, M, B, K)) == pytest.approx(edd, rel=1e-12, abs=1e-12)


def test_vectorised_conversions():
    K = gain_from_impedance([2.0, 5.0, 1.0], [40.0, 50.0, 10.0], [500.0, 200.0, 100.0])
    assert K.shape == (3, 3)
    M, B, Kd = impedance_from_gain(K)
    np.testing.assert_allclose(M, [2.0, 5.0, 1.0])
    np.testing.assert_allclose(Kd, [500.0, 200.0, 100.0])


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: gain_from_impedance(0.0, 1.0, 1.0), "M_d must be a positive mass"),
        (lambda: impedance_from_gain([1.0, 1.0, -0.5]), "K\\[2\\] = 1/M_d must be positive"),
        (lambda: impedance_from_gain([1.0, 1.0]), "K must have shape"),
        (lambda: outer_loop_matrices(0.0, 1.0, 500.0), "K_h must be finite and > 0"),
        (lambda: outer_loop_matrices(0.2, -1.0, 500.0), "K_f must be finite and >= 0"),
        (lambda: blend([1.0], [2.0], 0.0, 0.0, 0.0), "T_s must be > 0"),
    ],
)
def test_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_blend_end_values_and_c1():
    K_old = np.array([40.0, 10.0, 0.2])
    K_new = np.array([261.0, 23.0, 0.48])
    T0, Ts = 4.0, 1.0
    for t in (T0 - 1.0, T0):
        K, Kd = blend(K_old, K_new, t, T0, Ts)
        np.testing.assert_allclose(K, K_old, rtol=1e-15)
        np.testing.assert_allclose(Kd, 0.0, atol=1e-12)
    for t in (T0 + Ts, T0 + Ts + 2.0):
        K, Kd = blend(K_old, K_new, t, T0, Ts)
        np.testing.assert_allclose(K, K_new, rtol=1e-14)
        np.testing.assert_allclose(Kd, 0.0, atol=1e-12)
    # the midpoint is the average; the rate there is the peak π/(2 T_s) · (K_new − K_old)
    K, Kd = blend(K_old, K_new, T0 + Ts / 2, T0, Ts)
    np.testing.assert_allclose(K, (K_old + K_new) / 2, rtol=1e-14)
    np.testing.assert_allclose(Kd, np.pi / (2 * Ts) * (K_new - K_old), rtol=1e-12)
    # Kdot equals the central finite difference of K everywhere, including across both ends
    d = 1e-6
    for t in np.linspace(T0 - 0.2, T0 + Ts + 0.2, 57):
        Kp, _ = blend(K_old, K_new, t + d, T0, Ts)
        Km, _ = blend(K_old, K_new, t - d, T0, Ts)
        _, Kd = blend(K_old, K_new, t, T0, Ts)
        np.testing.assert_allclose((Kp - Km) / (2 * d), Kd, atol=1e-5 * np.abs(K_new).max())
    # C¹: the rate is continuous (its jumps vanish with the step)
    ts = np.linspace(T0 - 0.1, T0 + Ts + 0.1, 2001)
    rates = np.array([blend(K_old, K_new, t, T0, Ts)[1] for t in ts])
    jump = np.abs(np.diff(rates, axis=0)).max(axis=0)
    assert np.all(jump < 2 * (np.pi / Ts) ** 2 / 2 * np.abs(K_new - K_old) * (ts[1] - ts[0]))
