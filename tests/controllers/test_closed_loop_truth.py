"""The co-simulated HRI loop (five FMUs, Jacobi, 10 ms) against a closed-form truth written apart
from the components.

Truth: with an ideal inner loop (``x = x_r``) the outer loop is linear. Per axis the state
``z = [x_r, v_r, f]`` obeys ``ż = F z + G w`` over each step with the held input
``w = [a_r, x_d(t_k) − x_r(t_k)]`` (the reference integrator's acceleration, the human's held
position error), so one matrix exponential gives the exact step. The controller is eq. 5 with
``u_e = −K(t) X + v_e(t)``: ``K₀`` and the exploration tones (re-derived here from the documented
generator) while learning, the blend of eq. 10 written in numpy, then the learned gain (read off
the run's impedance outputs: the truth checks the trajectory, not the learning).

Tolerance: the real inner loop tracks ``x_r`` only to ``δ = x − x_r`` (measured in the run). The
outer loop is a stable linear map from ``(δ, δ̇)`` to the task error and the force; its ℓ1 gains
(sums of the absolute impulse responses, under ``K₀`` and the learned gain) times the measured
``max |δ|``, ``max |δ̇|`` bound the difference. That bound is loose, so the same truth is also
run with the measured ``δ`` injected (``x = x_r + δ``): then it must reproduce the co-simulated
task error and force to 1e-6 relative (the human's RK4 against the exact exponential). A sign
error in eq. 5, eq. 10, the human or the reference integrator breaks that.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import tomli_w

from controllers import defaults

pytestmark = pytest.mark.fmu

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "hri_kr5.toml"
FMU_OF = {"disturbance": "JointDisturbance", "human": "Human", "ioic": "ImpedanceController",
          "ntsm": "TrajectoryController", "plant": "RobotPlant"}
STOP = 7.0


def cosimulate(built_fmus, tmp_path):
    from cosim.config.schema import config_from_dict
    from cosim.config.validate import validate
    from cosim.engine.master import run

    data = tomllib.loads(CONFIG.read_text())
    for name, inst in data["instances"].items():
        inst["fmu"] = str(built_fmus[FMU_OF[name]])
    data["simulation"]["stop"] = STOP
    data["outputs"].pop("variables")
    data["outputs"]["interval"] = data["simulation"]["step"]
    path = tmp_path / "hri.toml"
    path.write_text(tomli_w.dumps(data))
    cfg, problems = config_from_dict(data, path)
    problems.raise_if_errors()
    result = run(validate(cfg, problems))
    assert result.ok, result.error
    return result, data["simulation"]["step"]


def exploration(t: float) -> np.ndarray:
    """v_e(t) per axis from the documented generator (docs/hri_scenario.md, IOIC step 2)."""
    ex = defaults.EXPLORATION
    rng = np.random.default_rng(ex["seed"])
    lo, hi = ex["band"]
    n = ex["n_tones"]
    edges = np.linspace(lo, hi, n + 1)
    omega = edges[:-1] + rng.uniform(size=(3, n)) * np.diff(edges)
    phase = rng.uniform(0.0, 2 * np.pi, size=(3, n))
    return (ex["amplitude"] / n * np.sin(omega * t + phase)).sum(axis=1)


def step_matrix(h: float) -> np.ndarray:
    """Exact step of ż = F z + G w, w held: z⁺ = S [z; w] (z = [x_r, v_r, f])."""
    K_h, K_f, K_c = (defaults.HUMAN[k] for k in ("K_h", "K_f", "K_c"))
    M = np.zeros((5, 5))
    M[0, 1] = 1.0  # ẋ_r = v_r
    M[1, 3] = 1.0  # v̇_r = a_r
    M[2, 2], M[2, 4] = -K_f / K_h, K_c / K_h  # K_h ḟ = K_c (x_d − x) − K_f f
    return scipy.linalg.expm(M * h)[:3]


def truth(res, h, K0, K1, T0, T_s, x_r0, delta=None):
    """Task error, force and gains of the ideal-inner-loop loop; ``delta`` (N, 3, 2) optionally
    adds an inner-loop error ``(x − x_r, v − v_r)`` (for the impulse responses)."""
    col = lambda name: np.stack([res.column(f"{name}[{i + 1}]") for i in range(3)], 1)  # noqa: E731
    x_d, v_d, a_d = col("human.x_d"), col("human.v_d"), col("human.a_d")
    S = step_matrix(h)
    N = len(res.times)
    z = np.zeros((3, 3))
    z[:, 0] = x_r0
    e, f, gains = np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3, 3))
    for k in range(N):
        t = k * h
        d = np.zeros((3, 2)) if delta is None else delta[k]
        x, v = z[:, 0] + d[:, 0], z[:, 1] + d[:, 1]
        X = np.stack([x_d[k] - x, v_d[k] - v, z[:, 2]], axis=1)
        if t < T0 - h / 2:
            K, v_e = np.tile(K0, (3, 1)), exploration(t)
        else:
            s = min(max((t - T0) / T_s, 0.0), 1.0)
            K, v_e = (K0 + K1) / 2 + (K0 - K1) / 2 * np.cos(np.pi * s), 0.0
        e[k], f[k], gains[k] = x_d[k] - x, z[:, 2], K
        u = -np.sum(K * X, axis=1) + v_e
        a_r = a_d[k] - u
        for a in range(3):
            z[a] = S @ np.r_[z[a], a_r[a], x_d[k, a] - x[a]]
    return e, f, gains


def test_task_error_force_and_impedance_match_the_ideal_inner_loop(built_fmus, tmp_path):
    res, h = cosimulate(built_fmus, tmp_path)
    col = lambda name: np.stack([res.column(f"{name}[{i + 1}]") for i in range(3)], 1)  # noqa: E731
    M, B, Kd = col("ioic.M_d"), col("ioic.B_d"), col("ioic.K_d")
    K_run = np.stack([Kd / M, B / M, 1 / M], axis=2)  # (N, 3 axes, 3)
    phase = res.column("ioic.phase")
    T0 = res.times[np.argmax(phase >= 2)] - h  # the call that finished the iteration
    K0, K1 = np.array(defaults.K0), K_run[-1]
    x_r0 = col("ioic.x_r")[0]
    e, f, gains = truth(res, h, K0, K1, T0, defaults.IOIC["T_s"], x_r0)

    e_run = col("human.x_d") - col("plant.x")
    f_run = col("human.f")
    delta = np.stack([col("plant.x") - col("ioic.x_r"), col("plant.v") - col("ioic.v_r")], 2)
    d_max, dv_max = np.abs(delta[..., 0]).max(), np.abs(delta[..., 1]).max()

    # ℓ1 gains of (δ, δ̇) -> (e, f): impulse responses of the truth loop (linear in δ)
    N = len(res.times)
    g = np.zeros((2, 2))  # rows: δ, δ̇; columns: e, f
    e0, f0, _ = truth(res, h, K0, K1, T0, defaults.IOIC["T_s"], x_r0)
    for j in range(2):
        for k0 in (50, 450):  # under K0 (learning) and under the learned gain
            imp = np.zeros((N, 3, 2))
            imp[k0, :, j] = 1e-6
            ei, fi, _ = truth(res, h, K0, K1, T0, defaults.IOIC["T_s"], x_r0, imp)
            g[j, 0] = max(g[j, 0], np.abs(ei - e0).sum(axis=0).max() / 1e-6)
            g[j, 1] = max(g[j, 1], np.abs(fi - f0).sum(axis=0).max() / 1e-6)
    tol_e = 1.5 * (g[0, 0] * d_max + g[1, 0] * dv_max)
    tol_f = 1.5 * (g[0, 1] * d_max + g[1, 1] * dv_max)

    err_e, err_f = np.abs(e_run - e).max(), np.abs(f_run - f).max()
    assert err_e <= tol_e, (err_e, tol_e, d_max, dv_max)
    assert err_f <= tol_f, (err_f, tol_f)
    # measured: max |δ| 3.0 mm, |δ̇| 22 mm/s; error 1.4 mm / 0.36 N within 36 mm / 9.3 N (ℓ1
    # bounds are loose). The sharp check: with the measured δ injected, the truth is the
    # co-simulated outer loop itself (the borrowed δ is the only non-closed-form signal)
    e2, f2, _ = truth(res, h, K0, K1, T0, defaults.IOIC["T_s"], x_r0, delta)
    assert np.abs(e_run - e2).max() <= 1e-6 * np.abs(e_run).max()
    assert np.abs(f_run - f2).max() <= 1e-6 * np.abs(f_run).max()
    # the impedance schedule (K0, blend of eq. 10, learned gain) at every communication point
    np.testing.assert_allclose(K_run[1:], gains[:-1], rtol=1e-9, atol=1e-9)
    assert not res.column("ioic.fallback[1]").any()
