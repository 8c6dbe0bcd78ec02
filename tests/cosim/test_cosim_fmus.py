"""The master driving real FMUs (built with pythonfmu, loaded through fmpy) vs closed forms."""

from __future__ import annotations

import math

import numpy as np

from cosim.config.validate import load_and_validate
from cosim.engine.master import run
from tests.cosim.conftest import write

A, B, TAU, H, N = 2.0, 0.5, 0.3, 0.05, 40


def ramp_lag_config(tmp_path, fmus, algorithm, extra=""):
    return write(
        tmp_path / f"rl_{algorithm}.toml",
        f"""
connections = ["ramp.y -> lag.u[1]", "ramp.y -> lag.u[2]", "lag.y -> lag2.u"]

[simulation]
stop = {N * H}
step = {H}
algorithm = "{algorithm}"

[instances.ramp]
fmu = "{fmus["Ramp"]}"
parameters = {{ slope = {A}, offset = {B} }}

[instances.lag]
fmu = "{fmus["Lag"]}"
parameters = {{ tau = [{TAU}, {2 * TAU}], x0 = [1.0, -1.0] }}

[instances.lag2]
fmu = "{fmus["Lag"]}"
parameters = {{ tau = [{TAU}, {TAU}] }}

[outputs]
variables = ["ramp.y", "lag.y", "lag2.y"]
{extra}
""",
    )


def zoh_lag(x0, u, tau, h):
    """Exact solution of tau x' = u - x over each step with u held: x+ = u + (x - u) e^{-h/tau}."""
    x = [x0]
    for uk in u:
        x.append(uk + (x[-1] - uk) * math.exp(-h / tau))
    return np.array(x)


def test_ramp_into_lags_matches_the_zoh_closed_form_jacobi(tmp_path, fmus):
    system = load_and_validate(ramp_lag_config(tmp_path, fmus, "jacobi"))
    r = run(system)
    assert r.ok, r.error
    t = np.arange(N + 1) * H
    assert np.allclose(r.times, t, rtol=0, atol=1e-15) and r.times[-1] == N * H
    ramp = A * t + B
    assert np.allclose(r.column("ramp.y"), ramp, rtol=1e-14)
    # Jacobi: during step k the lag holds the ramp's value at t_k
    lag1 = zoh_lag(1.0, ramp[:-1], TAU, H)
    lag2 = zoh_lag(-1.0, ramp[:-1], 2 * TAU, H)
    assert np.allclose(r.column("lag.y[1]"), lag1, rtol=1e-13)
    assert np.allclose(r.column("lag.y[2]"), lag2, rtol=1e-13)
    # and the second lag holds the first lag's value at t_k (one more step behind)
    assert np.allclose(r.column("lag2.y[1]"), zoh_lag(0.0, lag1[:-1], TAU, H), rtol=1e-13)
    assert np.allclose(r.column("lag2.y[2]"), zoh_lag(0.0, lag2[:-1], TAU, H), rtol=1e-13)


def test_ramp_into_lags_matches_the_zoh_closed_form_gauss_seidel(tmp_path, fmus):
    system = load_and_validate(ramp_lag_config(tmp_path, fmus, "gauss-seidel"))
    assert [system.names[u[0]] for u in system.graph.gs_units] == ["ramp", "lag", "lag2"]
    r = run(system)
    assert r.ok, r.error
    t = np.arange(N + 1) * H
    ramp = A * t + B
    # Gauss-Seidel: the lag steps after the ramp, with the ramp's value at t_{k+1}
    lag1 = zoh_lag(1.0, ramp[1:], TAU, H)
    assert np.allclose(r.column("lag.y[1]"), lag1, rtol=1e-13)
    assert np.allclose(r.column("lag2.y[1]"), zoh_lag(0.0, lag1[1:], TAU, H), rtol=1e-13)


def test_feedthrough_output_is_consistent_at_every_point(tmp_path, fmus):
    # y = k u + c is evaluated when read: its recorded value must use u at the same time
    cfg = write(
        tmp_path / "ft.toml",
        f"""
connections = ["ramp.y -> g.u", "g.y -> lag.u[1]"]
[simulation]
stop = 1.0
step = 0.1
[instances.ramp]
fmu = "{fmus["Ramp"]}"
parameters = {{ slope = 1.0 }}
[instances.g]
fmu = "{fmus["GainFT"]}"
parameters = {{ k = 3.0, c = 1.0 }}
[instances.lag]
fmu = "{fmus["Lag"]}"
[outputs]
variables = ["g.y", "lag.u[1]"]
""",
    )
    system = load_and_validate(cfg)
    r = run(system)
    assert r.ok, r.error
    t = np.arange(11) * 0.1
    assert np.allclose(r.column("g.y"), 3 * t + 1, rtol=1e-14)
    assert np.allclose(r.column("lag.u[1]"), 3 * t + 1, rtol=1e-14)  # no extra delay


def test_algebraic_loop_of_fmus_with_state_is_iterated(tmp_path, fmus):
    # y_a = u_a / 2 + 1, y_b = u_b / 2, closed loop: y_a = 4/3, y_b = 2/3
    cfg = write(
        tmp_path / "loop.toml",
        f"""
connections = ["a.y -> b.u", "b.y -> a.u"]
[simulation]
stop = 0.3
step = 0.1
loop_tolerance = 1e-13
[instances.a]
fmu = "{fmus["GainFT"]}"
parameters = {{ k = 0.5, c = 1.0 }}
[instances.b]
fmu = "{fmus["GainFT"]}"
parameters = {{ k = 0.5 }}
""",
    )
    system = load_and_validate(cfg)
    assert len(system.graph.loops) == 1
    r = run(system)
    assert r.ok, r.error
    assert np.allclose(r.data, [[4 / 3, 2 / 3]] * 4, rtol=1e-11)


def test_fmu_error_names_instance_time_and_log_and_keeps_results(tmp_path, fmus):
    for fatal in (False, True):
        cfg = write(
            tmp_path / f"fail{fatal}.toml",
            f"""
connections = ["bad.y -> lag.u[1]"]
[simulation]
stop = 1.0
step = 0.1
[instances.bad]
fmu = "{fmus["Failer"]}"
parameters = {{ t_fail = 0.35, fatal = {str(fatal).lower()} }}
[instances.lag]
fmu = "{fmus["Lag"]}"
""",
        )
        r = run(load_and_validate(cfg))
        assert not r.ok
        msg = str(r.error)
        assert "instance 'bad' (Failer.fmu)" in msg
        assert "fmi2DoStep at t = 0.3 s (step 0.1 s)" in msg
        assert ("fmi2Fatal" if fatal else "fmi2Discard") in msg
        assert "solver diverged at t = 0.3" in msg
        assert np.allclose(r.times, [0.0, 0.1, 0.2, 0.3])
        assert np.allclose(r.column("bad.y"), [0.0, 0.1, 0.2, 0.3])
