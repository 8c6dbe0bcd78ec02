"""Input derivatives across connections (cosim/engine/derivatives.py) against a closed form.

Two first-order lags in a loop, each an FMU that steps exactly for an input extrapolated with
its derivative (``tests/cosim/fmu_c/lag_fmu.c``): ``x_a' = -a_a x_a + b_a x_b``,
``x_b' = -a_b x_b + b_b x_a``, whose solution is ``expm(M t) z0``. The only error of the
co-simulation is the coupling; its global order at a fixed time, fitted over a range of steps,
is 1 with values held (zero-order hold) and 2 with derivatives, in Jacobi and Gauss-Seidel. The
kernel and the Python loop give the same bits with derivatives on.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from cosim.config.validate import load_and_validate
from cosim.engine import kernel
from cosim.engine.derivatives import decide
from cosim.engine.master import Master
from tests.cosim.c_fmus import build_all
from tests.cosim.conftest import write

#: x_a' = -1 x_a + 2 x_b, x_b' = -2 x_b - 3 x_a: a damped oscillation (eigenvalues -1.5 +- 2.4i)
A_A, B_A, A_B, B_B = 1.0, 2.0, 2.0, -3.0
Z0 = np.array([1.0, 0.0])
T = 2.0
STEPS = (0.04, 0.02, 0.01, 0.005)


@pytest.fixture(scope="module")
def lag() -> Path:
    return build_all("lag_fmu")["Lag"]


def exact(t: float) -> np.ndarray:
    """``[x_a, x_b](t)`` of the coupled lags (closed form)."""
    M = np.array([[-A_A, B_A], [B_B, -A_B]])
    return expm(M * t) @ Z0


def config(tmp_path: Path, lag: Path, h: float, algorithm: str, derivatives: str,
           dec_b: int = 1) -> Path:  # fmt: skip
    return write(
        tmp_path / f"lags_{algorithm}_{derivatives}_{h}_{dec_b}.toml",
        f"""
connections = ["a.y -> b.u", "b.y -> a.u"]
[simulation]
stop = {T}
step = {h}
algorithm = "{algorithm}"
input_derivatives = "{derivatives}"
[instances.a]
fmu = "{lag}"
parameters = {{ a = {A_A}, b = {B_A}, x0 = {Z0[0]} }}
[instances.b]
fmu = "{lag}"
decimation = {dec_b}
parameters = {{ a = {A_B}, b = {B_B}, x0 = {Z0[1]} }}
[outputs]
variables = ["a.y", "b.y"]
""",
    )


def run(cfg: Path, use_kernel: bool = True):
    m = Master(load_and_validate(cfg))
    m.kernel = use_kernel
    r = m.run()
    assert r.ok, r.error
    return m, r


def fitted_order(errors: list[float]) -> float:
    return float(np.polyfit(np.log(STEPS), np.log(errors), 1)[0])


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_derivatives_raise_the_coupling_order_from_1_to_2(tmp_path, lag, algorithm):
    truth = exact(T)
    errors: dict[str, list[float]] = {}
    for mode in ("off", "auto"):
        errors[mode] = []
        for h in STEPS:
            _, r = run(config(tmp_path, lag, h, algorithm, mode))
            assert r.times[-1] == T
            errors[mode].append(float(np.max(np.abs(r.data[-1] - truth))))
    orders = {mode: fitted_order(e) for mode, e in errors.items()}
    print(algorithm, errors, orders)
    assert errors["auto"][-1] < 0.05 * errors["off"][-1]  # far smaller at the smallest step
    assert orders["off"] == pytest.approx(1.0, abs=0.15), orders
    assert orders["auto"] == pytest.approx(2.0, abs=0.15), orders


def test_validate_says_which_connections_pass_derivatives(tmp_path, lag):
    system = load_and_validate(config(tmp_path, lag, 0.1, "jacobi", "auto", dec_b=2))
    by_source = {system.names[lk.src]: d for lk, d in zip(system.links, decide(system),
                                                            strict=True)}
    assert by_source["a"].order == 1
    assert by_source["b"].order == 0 and by_source["b"].reason == "source b is decimated"
    off = load_and_validate(config(tmp_path, lag, 0.1, "jacobi", "off"))
    assert {d.reason for d in decide(off)} == {"input_derivatives = 'off'"}


@pytest.mark.skipif(kernel.library() is None, reason="no compiled kernel here")
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("dec_b", [1, 3])
def test_kernel_and_python_loop_agree_bit_for_bit_with_derivatives(tmp_path, lag, algorithm,
                                                                    dec_b):  # fmt: skip
    cfg = config(tmp_path, lag, 0.0125, algorithm, "auto", dec_b=dec_b)
    mk, rk = run(cfg, True)
    mp, rp = run(cfg, False)
    assert mk.stepping == "kernel" and mp.stepping == "python"
    assert any(a[0] == "setder" for a in mk.schedule(algorithm))
    assert rk.data.tobytes() == rp.data.tobytes()
    assert rk.times.tobytes() == rp.times.tobytes()
    # and the derivatives changed the numbers
    _, r_off = run(config(tmp_path, lag, 0.0125, algorithm, "off", dec_b=dec_b))
    assert not np.array_equal(r_off.data, rk.data)


def test_validate_command_reports_each_connection(tmp_path, lag, capsys):
    from cosim.cli import main

    assert main(["validate", str(config(tmp_path, lag, 0.1, "jacobi", "auto", dec_b=2))]) == 0
    out = capsys.readouterr().out
    assert "input derivatives: a.y -> b.u: derivative order 1" in out
    assert "input derivatives: b.y -> a.u: values only (source b is decimated)" in out


def test_a_bad_input_derivatives_value_names_the_key(tmp_path, lag):
    from cosim.common.problems import ConfigError

    cfg = config(tmp_path, lag, 0.1, "jacobi", "sometimes")
    with pytest.raises(ConfigError, match=r"simulation\.input_derivatives: expected one of"):
        load_and_validate(cfg)


@pytest.mark.parametrize("mode", ["off", "auto"])
def test_error_estimate_matches_the_true_error(tmp_path, lag, capsys, mode):
    """``robocosim run --error-estimate`` on the lags: the Richardson estimate (order 1 with
    values held, 2 with derivatives) against the error from the closed form."""
    import json

    from cosim.cli import main

    cfg = config(tmp_path, lag, 0.01, "jacobi", mode)
    out = tmp_path / f"out_{mode}"
    assert main(["run", str(cfg), "--out", str(out), "--error-estimate"]) == 0
    console = capsys.readouterr().out
    assert "error estimate (Richardson" in console and "a.y" in console
    est = json.loads((out / "summary.json").read_text())["error_estimate"]
    assert est["order"] == (1 if mode == "off" else 2)
    _, r = run(cfg)
    truth = np.array([exact(t) for t in r.times])
    for c, name in enumerate(r.names):
        error = np.abs(r.data[:, c] - truth[:, c])
        got = est["signals"][name]
        assert got["max"] == pytest.approx(error.max(), rel=0.1), name
        assert got["rms"] == pytest.approx(np.sqrt(np.mean(error**2)), rel=0.1), name
        assert abs(got["time_of_max"] - r.times[np.argmax(error)]) <= 0.1, name


def test_a_target_gets_derivatives_of_all_its_inputs_or_of_none():
    """Truth by construction: a target with one input from a source with derivatives and one
    from a source without gets none (a held and an extrapolated input would disagree over the
    step); with the second input unconnected (a constant) the first passes its derivative."""
    from cosim.engine.mock import MockComponent, mock_system

    def parts():
        smooth = MockComponent("Smooth", outputs={"y": 1.0})
        smooth.info.max_output_derivative_order = 1
        held = MockComponent("Held", outputs={"y": 2.0})
        target = MockComponent("Target", inputs={"u1": 0.0, "u2": 0.0}, outputs={"x": 0.0})
        target.info.can_interpolate_inputs = True
        return {"smooth": smooth, "held": held, "dst": target}

    both = mock_system(parts(), ["smooth.y -> dst.u1", "held.y -> dst.u2"], stop=1.0,
                       step=0.1, input_derivatives="auto")
    assert [(d.order, d.reason) for d in decide(both)] == [
        (0, "target dst holds its input u2 beside it: source held has maxOutputDerivativeOrder 0"),
        (0, "source held has maxOutputDerivativeOrder 0"),
    ]
    one = mock_system(parts(), ["smooth.y -> dst.u1"], stop=1.0, step=0.1,
                      input_derivatives="auto")
    assert [d.order for d in decide(one)] == [1]
