"""The master with mock components (no FMU): orderings, time grid, multi-rate, init, loops."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.common.problems import ConfigError
from cosim.engine.master import run
from cosim.engine.mock import MockComponent, mock_system


def adder(c: float) -> MockComponent:
    """y <- u + c, evaluated in doStep (output has no direct feedthrough)."""
    return MockComponent(
        "Adder", inputs={"u": 0.0}, outputs={"y": 0.0}, step=lambda t, h, v: v.update(y=v["u"] + c)
    )


def clock() -> MockComponent:
    """y <- t + h at the end of each step (the time it has reached)."""
    return MockComponent("Clock", outputs={"y": 0.0}, step=lambda t, h, v: v.update(y=t + h))


CONSTS = [1.0, 10.0, 100.0]


def chain(algorithm: str):
    # declared out of order on purpose: the Gauss-Seidel order must come from the graph
    comps = {"c": adder(CONSTS[2]), "s": clock(), "b": adder(CONSTS[1]), "a": adder(CONSTS[0])}
    system = mock_system(
        comps,
        ["a.y -> b.u", "s.y -> a.u", "b.y -> c.u"],
        stop=1.0,
        step=0.1,
        algorithm=algorithm,
        outputs=["s.y", "a.y", "b.y", "c.y"],
    )
    return run(system, comps)


def expected_chain(n: int, delay: int) -> np.ndarray:
    """y_0(k) = t_k (clock), y_j(k) = y_{j-1}(k - delay) + c_j for k >= 1, all zero at k = 0."""
    y = np.zeros((n + 1, 4))
    for k in range(1, n + 1):
        y[k, 0] = (k - 1) * 0.1 + 0.1  # the clock computes t_{k-1} + h
        for j in range(1, 4):
            y[k, j] = y[k - delay, j - 1] + CONSTS[j - 1]
    return y


def test_jacobi_chain_delays_one_step_per_connection():
    r = chain("jacobi")
    assert r.ok
    assert np.array_equal(r.data, expected_chain(10, delay=1))


def test_gauss_seidel_chain_propagates_in_the_same_step():
    r = chain("gauss-seidel")
    assert r.ok
    exp = expected_chain(10, delay=0)
    assert np.array_equal(r.data, exp)
    # t_k + 1 + 10 + 100 at every k >= 1: no delay at all
    assert np.allclose(r.data[1:, 3], np.arange(1, 11) * 0.1 + 111.0, rtol=0, atol=1e-12)


def test_time_grid_is_exact_after_a_million_steps():
    m = MockComponent("Clock", outputs={"y": 0.0})
    m.record_times = True
    start, step, stop = 0.3, 1e-6, 1.3
    system = mock_system({"m": m}, [], start=start, stop=stop, step=step, interval=0.5)
    r = run(system, {"m": m})
    n = 1_000_000
    assert system.n_steps == n
    times = np.array(m.step_times)
    assert len(times) == n
    assert np.array_equal(times, start + np.arange(n) * step)  # t_k from k, never t += h
    assert r.times[-1] == stop  # exactly
    assert r.summary["final_time"] == stop
    assert list(r.times) == [start, start + 500_000 * step, stop]


def test_decimation_steps_every_kth_step_and_holds_outputs():
    h, n, d = 0.1, 10, 3
    seen: list[tuple[float, float, float]] = []

    def slow_step(t, hh, v):
        seen.append((t, hh, v["u"]))
        v["y"] = v["u"]

    slow = MockComponent("Sampler", inputs={"u": 0.0}, outputs={"y": 0.0}, step=slow_step)
    sink = MockComponent("Sink", inputs={"u": 0.0})
    comps = {"src": clock(), "slow": slow, "sink": sink}
    system = mock_system(
        comps,
        ["src.y -> slow.u", "slow.y -> sink.u"],
        stop=n * h,
        step=h,
        decimation={"slow": d},
        outputs=["sink.u"],
    )
    r = run(system, comps)
    assert r.ok
    # steps at k = 0, 3, 6, 9 with 3h (the last one cut to end at stop), inputs sampled at t_k
    assert [round(t / h) for t, _, _ in seen] == [0, 3, 6, 9]
    assert np.allclose([hh for _, hh, _ in seen], [3 * h, 3 * h, 3 * h, h], rtol=1e-15)
    assert np.allclose([u for _, _, u in seen], [0.0, 0.3, 0.6, 0.9], rtol=1e-15)
    # the output of the step started at t_3m is published when time reaches t_3m+3
    expected = [0.0 if k < 3 else 3 * h * (k // 3 - 1) for k in range(n + 1)]
    expected[-1] = 0.9  # k = 10: the shortened last step (from t_9, u = 0.9) ends at stop
    assert np.allclose(r.column("sink.u"), expected, rtol=0, atol=1e-15)
    assert r.summary["fmu_steps"] == {"src": 10, "slow": 4, "sink": 10}


def test_initial_values_propagate_through_feedthrough_in_dependency_order():
    src = MockComponent(
        "Source", parameters={"c": 0.0}, outputs={"y": 0.0}, compute=lambda v: v.update(y=v["c"])
    )
    dbl = MockComponent(
        "Double", inputs={"u": 0.0}, outputs={"y": 0.0}, compute=lambda v: v.update(y=2 * v["u"])
    )
    inc = MockComponent(
        "Inc", inputs={"u": 0.0}, outputs={"y": 0.0}, compute=lambda v: v.update(y=v["u"] + 1)
    )
    comps = {"inc": inc, "dbl": dbl, "src": src}  # reverse dependency order
    system = mock_system(
        comps,
        ["src.y -> dbl.u", "dbl.y -> inc.u"],
        stop=0.2,
        step=0.1,
        parameters={"src": {"c": 3.0}},
        outputs=["dbl.y", "inc.y"],
    )
    order = system.graph.exchange_order
    assert order.index(1) < order.index(0)  # dbl's inputs are set before inc reads dbl.y
    r = run(system, comps)
    assert r.ok
    assert r.data[0].tolist() == [6.0, 7.0]  # at t = start, before any step
    assert src.calls[:4] == ["instantiate", "setupExperiment", "set c", "enterInitializationMode"]
    assert src.calls[4:] == ["exitInitializationMode", "terminate", "freeInstance"]


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("in_step", [False, True])
def test_algebraic_loop_is_iterated_to_its_fixed_point(algorithm, in_step):
    # y_a = u_a + 1, y_b = u_b / 2, u_a = y_b, u_b = y_a  =>  y_a = 2, y_b = 1
    def make(f):
        if in_step:  # declared feedthrough but evaluated in doStep: needs state rollback
            return MockComponent(
                "M",
                inputs={"u": 0.0},
                outputs={"y": 0.0},
                step=lambda t, h, v: v.update(y=f(v["u"])),
                compute=lambda v: None,
            )
        return MockComponent(
            "M", inputs={"u": 0.0}, outputs={"y": 0.0}, compute=lambda v: v.update(y=f(v["u"]))
        )

    comps = {"a": make(lambda u: u + 1.0), "b": make(lambda u: 0.5 * u)}
    system = mock_system(
        comps,
        ["a.y -> b.u", "b.y -> a.u"],
        stop=0.3,
        step=0.1,
        algorithm=algorithm,
        loop_tolerance=1e-12,
    )
    assert [lp.describe(system.names) for lp in system.graph.loops] == [
        "a.y -> b.u -> b.y -> a.u -> a.y"
    ]
    r = run(system, comps)
    assert r.ok, r.error
    rows = r.data[1:] if in_step else r.data
    assert np.allclose(rows, [[2.0, 1.0]] * len(rows), rtol=1e-10)


def test_loop_without_state_access_is_a_config_error_naming_the_loop():
    def ft(f):
        return MockComponent(
            "M",
            inputs={"u": 0.0},
            outputs={"y": 0.0},
            compute=lambda v: v.update(y=f(v["u"])),
            can_get_set_state=False,
        )

    with pytest.raises(ConfigError) as e:
        mock_system(
            {"a": ft(lambda u: u), "b": ft(lambda u: u)},
            ["a.y -> b.u", "b.y -> a.u"],
            stop=1.0,
            step=0.1,
        )
    msg = str(e.value)
    assert "algebraic loop a.y -> b.u -> b.y -> a.u -> a.y" in msg
    assert "cannot get/set FMU state" in msg


def test_failure_stops_with_instance_and_time_and_keeps_results():
    def step(t, h, v):
        v["y"] = t + h
        if t >= 0.3 - 1e-12:
            return 3  # fmi2Error

    bad = MockComponent("Bad", outputs={"y": 0.0}, step=step)
    bad.log_lines.append("[fmi2Error] solver: Newton failed")
    system = mock_system({"bad": bad}, [], stop=1.0, step=0.1)
    r = run(system, {"bad": bad})
    assert not r.ok
    msg = str(r.error)
    assert "instance 'bad'" in msg and "fmi2DoStep at t = 0.3 s" in msg
    assert "returned fmi2Error" in msg and "Newton failed" in msg
    assert np.allclose(r.times, [0.0, 0.1, 0.2, 0.3])
    assert r.summary["status"] == "failed"
    assert "terminate" not in bad.calls and bad.calls[-1] == "freeInstance"


def test_warning_status_is_logged_and_the_run_goes_on(caplog):
    m = MockComponent("W", outputs={"y": 0.0}, step=lambda t, h, v: 1)
    system = mock_system({"w": m}, [], stop=0.2, step=0.1)
    r = run(system, {"w": m})
    assert r.ok and len(r.times) == 3
    assert "fmi2Warning" in caplog.text and "'w'" in caplog.text


def test_decimation_under_gauss_seidel_samples_the_fresh_value():
    h, n, d = 0.1, 10, 3
    seen: list[float] = []

    def slow_step(t, hh, v):
        seen.append(v["u"])
        v["y"] = v["u"]

    slow = MockComponent("Sampler", inputs={"u": 0.0}, outputs={"y": 0.0}, step=slow_step)
    sink = MockComponent("Sink", inputs={"u": 0.0})
    comps = {"src": clock(), "slow": slow, "sink": sink}
    system = mock_system(
        comps,
        ["src.y -> slow.u", "slow.y -> sink.u"],
        stop=n * h,
        step=h,
        decimation={"slow": d},
        outputs=["sink.u"],
        algorithm="gauss-seidel",
    )
    r = run(system, comps)
    assert r.ok
    # the slow instance steps after the clock: it samples t_{k+1} at k = 0, 3, 6, 9
    assert np.allclose(seen, [0.1, 0.4, 0.7, 1.0], rtol=1e-15)
    # published when its step ends; the sink, later in the order, sees it in that macro step
    expected = [0.0] * 3 + [0.1] * 3 + [0.4] * 3 + [0.7, 1.0]
    assert np.allclose(r.column("sink.u"), expected, rtol=0, atol=1e-15)


def test_gauss_seidel_order_in_a_feedback_loop_follows_the_config():
    # x <- x + u (plant, output from its state), u <- -y / 2 (controller, sampled in doStep)
    def plant():
        return MockComponent(
            "Plant",
            inputs={"u": 0.0},
            outputs={"x": 1.0},
            step=lambda t, h, v: v.update(x=v["x"] + v["u"]),
        )

    def ctrl():
        return MockComponent(
            "Ctrl",
            inputs={"y": 0.0},
            outputs={"u": 0.0},
            step=lambda t, h, v: v.update(u=-0.5 * v["y"]),
        )

    def sim(order):
        comps = {"plant": plant(), "ctrl": ctrl()}
        system = mock_system(
            comps,
            ["plant.x -> ctrl.y", "ctrl.u -> plant.u"],
            stop=0.4,
            step=0.1,
            algorithm="gauss-seidel",
            order=order,
            outputs=["plant.x"],
        )
        assert not system.graph.loops  # a feedback loop, not an algebraic one
        return run(system, comps).column("plant.x")

    # ctrl first: u_k = -x_k / 2 then x_{k+1} = x_k + u_k = x_k / 2
    assert np.allclose(sim(["ctrl", "plant"]), [1, 0.5, 0.25, 0.125, 0.0625], rtol=1e-15)
    # plant first: x_1 = x_0 + u_init; then the controller (stepping after it) has seen x_k when
    # the plant takes step k: x_{k+1} = x_k + u_{k-1} = x_k - x_k / 2
    x = [1.0, 1.0]
    for _ in range(3):
        x.append(x[-1] - 0.5 * x[-1])
    assert np.allclose(sim(None), x, rtol=1e-15)  # declaration order: plant, ctrl
