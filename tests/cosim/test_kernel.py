"""The stepping kernel (cosim/common/kernel.c) against closed forms, scipy, and the Python loop.

The small C FMUs (tests/cosim/fmu_c/small_fmu.c) are checked on their own first (feedthrough
outputs equal their inputs; Van der Pol against scipy's solve_ivp), then every configuration
runs twice, through the kernel and through the Python loop, and the two must agree bit for bit:
times, every recorded value, the error message and the macro step of a failure.
"""

from __future__ import annotations

import logging
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from cosim.config.validate import load_and_validate
from cosim.engine import kernel
from cosim.engine.master import Master
from cosim.engine.observers import Observer
from tests.cosim.c_fmus import build_all
from tests.cosim.conftest import write

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

pytestmark = pytest.mark.skipif(kernel.library() is None, reason="no compiled kernel here")


@pytest.fixture(scope="module")
def kfmus() -> dict[str, Path]:
    return build_all("small_fmu")


def run_master(cfg: Path, use_kernel: bool, observers=None):
    m = Master(load_and_validate(cfg), observers=observers)
    m.kernel = use_kernel
    r = m.run()
    return m, r


def both(cfg: Path, observers=None):
    """Run ``cfg`` through the kernel and the Python loop; assert they agree bit for bit."""
    mk, rk = run_master(cfg, True, observers() if observers else None)
    mp, rp = run_master(cfg, False, observers() if observers else None)
    assert mk.stepping == "kernel" and mp.stepping == "python"
    assert rk.names == rp.names
    np.testing.assert_array_equal(rk.times, rp.times)
    np.testing.assert_array_equal(rk.data, rp.data)
    assert rk.data.tobytes() == rp.data.tobytes()  # bit for bit (signed zeros, NaN payloads)
    assert rk.times.tobytes() == rp.times.tobytes()
    assert str(rk.error) == str(rp.error)
    assert rk.terminated == rp.terminated
    assert rk.summary["macro_steps"] == rp.summary["macro_steps"]
    assert rk.summary["final_time"] == rp.summary["final_time"]
    return rk


def chain(tmp_path, kfmus, algorithm="gauss-seidel", dec=1, stop=1.0, step=1e-3, extra="",
          b_params="", outputs='variables = ["vdp.x1", "vdp.x2", "a.y", "b.y"]'):  # fmt: skip
    """Van der Pol -> feedthrough a (x1) and b (x2), b's output back into the oscillator."""
    return write(
        tmp_path / f"chain_{algorithm}_{dec}_{abs(hash((extra, b_params, outputs)))}.toml",
        f"""
connections = ["vdp.x1 -> a.u", "vdp.x2 -> b.u", "b.y -> vdp.u"]
[simulation]
stop = {stop}
step = {step}
algorithm = "{algorithm}"
[instances.vdp]
fmu = "{kfmus["VanDerPol"]}"
decimation = {dec}
parameters = {{ mu = 1.5 }}
[instances.a]
fmu = "{kfmus["Feedthrough"]}"
[instances.b]
fmu = "{kfmus["Feedthrough"]}"
{b_params}
[outputs]
{outputs}
{extra}
""",
    )


# ---- the C FMUs on their own ---------------------------------------------------------------
def test_van_der_pol_fmu_matches_solve_ivp(tmp_path, kfmus):
    from scipy.integrate import solve_ivp

    mu, stop = 1.5, 10.0
    cfg = write(
        tmp_path / "vdp.toml",
        f"""
[simulation]
stop = {stop}
step = 1e-3
[instances.vdp]
fmu = "{kfmus["VanDerPol"]}"
parameters = {{ mu = {mu}, x1_0 = 2.0, x2_0 = -0.5 }}
[outputs]
variables = ["vdp.x1", "vdp.x2"]
""",
    )
    m, r = run_master(cfg, True)
    assert r.ok, r.error
    assert m.stepping == "kernel"

    def f(_t, x):
        return [x[1], mu * (1 - x[0] ** 2) * x[1] - x[0]]

    ref = solve_ivp(f, (0, stop), [2.0, -0.5], method="DOP853", t_eval=r.times, rtol=1e-12,
                    atol=1e-12)  # fmt: skip
    assert ref.success
    # RK4 at 1 ms: global error ~1e-11 on this orbit; a wrong sign or a missing term is O(1)
    assert np.max(np.abs(r.column("vdp.x1") - ref.y[0])) < 1e-8
    assert np.max(np.abs(r.column("vdp.x2") - ref.y[1])) < 1e-8
    assert abs(r.column("vdp.x1")[0] - 2.0) == 0 and r.column("vdp.x2")[0] == -0.5


def test_feedthrough_outputs_equal_their_inputs_and_the_order_is_kept(tmp_path, kfmus):
    for algorithm in ("jacobi", "gauss-seidel"):
        m, r = run_master(chain(tmp_path, kfmus, algorithm), True)
        assert r.ok, r.error
        assert m.stepping == "kernel"
        x1, x2 = r.column("vdp.x1"), r.column("vdp.x2")
        np.testing.assert_array_equal(r.column("a.y"), x1)
        np.testing.assert_array_equal(r.column("b.y"), x2)
        assert np.ptp(x1) > 0.3 and np.ptp(x2) > 0.3  # the oscillator moves


def test_decimated_instance_holds_its_outputs_over_its_step(tmp_path, kfmus):
    m, r = run_master(chain(tmp_path, kfmus, "jacobi", dec=4, stop=0.1), True)
    assert r.ok, r.error and m.stepping == "kernel"
    x1 = r.column("vdp.x1")
    # published at k = 4, 8, ...: constant over each block of 4 macro steps
    assert np.all(x1[1:4] == x1[0]) and np.all(x1[4:8] == x1[4]) and x1[4] != x1[0]
    np.testing.assert_array_equal(r.column("a.y"), x1)


# ---- kernel == Python loop -------------------------------------------------------------------
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("dec", [1, 3, 7])
def test_c_chain_is_bit_identical(tmp_path, kfmus, algorithm, dec):
    both(chain(tmp_path, kfmus, algorithm, dec=dec, stop=0.5))
    both(chain(tmp_path, kfmus, algorithm, dec=dec, stop=0.5, extra="interval = 0.007"))
    # every variable of the oscillator, read from the FMU at the output points
    outputs = 'variables = ["vdp.x1", "vdp.x2", "vdp.mu", "b.y"]'
    both(chain(tmp_path, kfmus, algorithm, dec=dec, stop=0.05, outputs=outputs))


def test_error_stops_at_that_step_naming_instance_call_and_time(tmp_path, kfmus):
    params = "parameters = { error_at = 0.25 }"
    r = both(chain(tmp_path, kfmus, stop=1.0, step=0.01, b_params=params))
    assert not r.ok
    assert "instance 'b' (Feedthrough.fmu): fmi2DoStep at t = 0.25 s (step 0.01 s)" in str(r.error)
    assert "fmi2Error" in str(r.error) and "error_at = 0.25 reached" in str(r.error)
    assert r.times[-1] == pytest.approx(0.25) and len(r.times) == 26
    assert r.summary["macro_steps"] == 25


def test_warning_is_logged_and_the_run_goes_on(tmp_path, kfmus, caplog):
    params = "parameters = { warn_at = 0.985 }"
    with caplog.at_level(logging.WARNING, logger="cosim"):
        r = both(chain(tmp_path, kfmus, stop=1.0, step=0.01, b_params=params))
    assert r.ok and r.times[-1] == 1.0
    warned = [m for m in caplog.messages if "fmi2DoStep at t = 0.99 s" in m]
    assert len(warned) == 2  # once per path


def test_pythonfmu_configs_are_bit_identical(tmp_path, fmus):
    from tests.cosim.test_cosim_fmus import ramp_lag_config

    for algorithm in ("jacobi", "gauss-seidel"):
        both(ramp_lag_config(tmp_path, fmus, algorithm))
        both(ramp_lag_config(tmp_path, fmus, algorithm, "interval = 0.2"))
    cfg = write(
        tmp_path / "fail.toml",
        f"""
connections = ["bad.y -> lag.u[1]", "ramp.y -> g.u", "g.y -> lag.u[2]"]
[simulation]
stop = 1.0
step = 0.1
[instances.bad]
fmu = "{fmus["Failer"]}"
parameters = {{ t_fail = 0.35 }}
[instances.ramp]
fmu = "{fmus["Ramp"]}"
decimation = 2
[instances.g]
fmu = "{fmus["GainFT"]}"
[instances.lag]
fmu = "{fmus["Lag"]}"
""",
    )
    r = both(cfg)
    assert not r.ok and "fmi2DoStep at t = 0.3 s" in str(r.error)


class Probe(Observer):
    """Records every sampled/progressed call (a sampler besides the recorder)."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, int, float]] = []

    def sampled(self, k: int, t: float) -> None:
        self.calls.append(("sampled", k, t))

    def progressed(self, k: int, t: float) -> None:
        self.calls.append(("progressed", k, t))


def test_observers_are_called_at_the_same_points(tmp_path, kfmus):
    cfg = chain(tmp_path, kfmus, stop=0.5, extra="interval = 0.003")
    probes = {}
    for use in (True, False):
        probe = Probe()
        m, r = run_master(cfg, use, [probe])
        assert r.ok and m.stepping == ("kernel" if use else "python")
        probes[use] = probe.calls
    assert probes[True] == probes[False]
    assert ("sampled", 3, 0.003) in probes[True] and ("progressed", 500, 0.5) in probes[True]


def test_fallbacks_run_the_python_loop(tmp_path, kfmus, fmus, monkeypatch):
    monkeypatch.setenv("ROBOCOSIM_KERNEL", "0")
    m, r = run_master(chain(tmp_path, kfmus, stop=0.01), True)
    assert r.ok and m.stepping == "python"
    monkeypatch.delenv("ROBOCOSIM_KERNEL")
    loop = write(
        tmp_path / "loop.toml",
        f"""
connections = ["a.y -> b.u", "b.y -> a.u"]
[simulation]
stop = 0.3
step = 0.1
[instances.a]
fmu = "{fmus["GainFT"]}"
parameters = {{ k = 0.5, c = 1.0 }}
[instances.b]
fmu = "{fmus["GainFT"]}"
parameters = {{ k = 0.5 }}
""",
    )
    m, r = run_master(loop, True)
    assert r.ok and m.stepping == "python"  # algebraic-loop groups stay in Python


# ---- the HRI configurations --------------------------------------------------------------
FMU_OF = {
    "disturbance": "JointDisturbance",
    "human": "Human",
    "ioic": "ImpedanceController",
    "ntsm": "TrajectoryController",
    "plant": "RobotPlant",
}
NATIVE = {
    "plant": "RobotPlantNative",
    "ntsm": "TrajectoryControllerNative",
    "human": "HumanNative",
    "disturbance": "JointDisturbanceNative",
}


def hri_config(path: Path, built: dict[str, Path], tmp_path: Path, native: bool, steps: int,
               calibrated: tuple[Path, dict[str, Path]], robots: dict | None = None):
    """``path`` on the FMUs of ``built`` (an FMU of a robot's folder, ``build/fmus/ur5/``, on
    that robot's FMUs in ``robots``); a robot file (the calibration `make demo` writes under
    out/) is replaced by the test's own calibrated robot: its file for a Python FMU, its own
    native FMU for a native one. Nothing under out/ is read."""
    data = tomllib.loads(path.read_text())
    robot_file, robot_fmus = calibrated
    for name, inst in data["instances"].items():
        model = NATIVE.get(name, FMU_OF[name]) if native else FMU_OF[name]
        folder = Path(inst["fmu"]).parent.name
        if folder not in ("fmus", "fmi3"):  # the FMUs built for one robot (fmi3: their FMI 2.0
            # twins stand in; tests/fmus/test_native_fmi3.py runs the FMI 3.0 versions)
            inst["fmu"] = str((robots or {})[folder][model])
            continue
        if model not in built:
            pytest.skip(f"{model} not built")
        inst["fmu"] = str(built[model])
        robot = inst.get("parameters", {}).get("robot", "")
        if robot.endswith(".toml"):
            if native:
                inst["fmu"] = str(robot_fmus[model])
                inst["parameters"]["robot"] = "kr5_arc_calibrated"
            else:
                inst["parameters"]["robot"] = str(robot_file)
    data["simulation"]["stop"] = steps * data["simulation"]["step"]
    data["outputs"].pop("variables", None)
    data["outputs"].pop("interval", None)
    data.pop("plots", None)
    out = tmp_path / f"{path.stem}_{native}.toml"
    out.write_text(tomli_w.dumps(data))
    return out


@pytest.fixture(scope="module")
def project_fmus(built_fmus) -> dict[str, Path]:
    from fmus.native.build import PLATFORM  # noqa: F401 - the native build exists here

    found = dict(built_fmus)
    folder = Path(__file__).resolve().parents[2] / "build" / "fmus"
    for model in NATIVE.values():
        if (folder / f"{model}.fmu").is_file():
            found[model] = folder / f"{model}.fmu"
    return found


@pytest.mark.fmu
@pytest.mark.parametrize("native", [False, True], ids=["python-fmus", "native-fmus"])
@pytest.mark.parametrize("config", sorted(p.name for p in CONFIGS.glob("hri_*.toml")))
def test_hri_configs_are_bit_identical(project_fmus, tmp_path, config, native, calibrated_kr5,
                                       calibrated_kr5_fmus, ur5_fmus):
    calibrated = (calibrated_kr5, calibrated_kr5_fmus)
    cfg = hri_config(CONFIGS / config, project_fmus, tmp_path, native, 30, calibrated,
                     {"ur5": ur5_fmus})
    r = both(cfg)
    assert r.ok, r.error
    assert len(r.names) > 20 and np.ptp(r.data, axis=0).max() > 0


@pytest.mark.fmu
@pytest.mark.parametrize("native", [False, True], ids=["python-fmus", "native-fmus"])
def test_hri_calibrated_config_ignores_what_the_demo_left(project_fmus, tmp_path, native,
                                                          calibrated_kr5, calibrated_kr5_fmus):
    # a clone after `make demo`: configs/ and the demo's calibrated robot under out/, where the
    # config points, with other kinematics than the test's own calibrated robot
    clone = tmp_path / "clone"
    (clone / "configs").mkdir(parents=True)
    path = clone / "configs" / "hri_kr5_calibrated.toml"
    path.write_text((CONFIGS / path.name).read_text())
    demo_file = clone / "out" / "demo" / "calibration" / "kr5_arc_calibrated.toml"
    from plant.catalog import load_robot, save_robot

    robot = load_robot(calibrated_kr5)
    p = robot.kinematic_parameters()
    p[2] += 0.01  # a1 one centimetre longer
    save_robot(robot.with_kinematic_parameters(p), demo_file)
    from cosim.config.schema import load_config

    config, _ = load_config(path)
    read = config.instances["ntsm"].parameters["robot"]
    assert Path(read) == demo_file.resolve()  # the config points at the demo's file
    calibrated = (calibrated_kr5, calibrated_kr5_fmus)
    cfg = hri_config(path, project_fmus, tmp_path, native, 30, calibrated)
    assert "out/demo" not in cfg.read_text()
    r = both(cfg)
    assert r.ok, r.error
    # the run is the one without the demo's file: the test's calibrated robot, not the demo's
    (tmp_path / "again").mkdir()
    again = both(hri_config(CONFIGS / path.name, project_fmus, tmp_path / "again", native, 30,
                            calibrated))
    assert np.array_equal(r.data, again.data)


# ---- every numeric type, conversions, termination, short last step, input files ------------
def typed(tmp_path, kfmus, algorithm="gauss-seidel", dec=1, stop=1.0, step=1e-3, b_params="",
          extra=""):  # fmt: skip
    """Integer and Boolean connections, and Real -> Integer / Boolean conversions."""
    return write(
        tmp_path / f"typed_{algorithm}_{dec}_{stop}_{abs(hash((b_params, extra)))}.toml",
        f"""
connections = ["vdp.x1 -> a.u", "vdp.crossings -> a.ui", "vdp.positive -> a.ub",
               "vdp.x2 -> b.u", "b.y -> vdp.u"]
[[connection]]
from = "vdp.x1"
to = "b.ui"
convert = true
[[connection]]
from = "vdp.x2"
to = "b.ub"
convert = true
[simulation]
stop = {stop}
step = {step}
algorithm = "{algorithm}"
[instances.vdp]
fmu = "{kfmus["VanDerPol"]}"
decimation = {dec}
parameters = {{ mu = 1.5, x1_0 = 2.4 }}
[instances.a]
fmu = "{kfmus["Feedthrough"]}"
[instances.b]
fmu = "{kfmus["Feedthrough"]}"
{b_params}
[outputs]
variables = ["vdp.x1", "vdp.x2", "vdp.crossings", "vdp.positive", "a.y", "a.yi", "a.yb",
             "b.yi", "b.yb"]
{extra}
""",
    )


def test_integer_and_boolean_connections_and_conversions(tmp_path, kfmus):
    r = both(typed(tmp_path, kfmus, stop=8.0, step=1e-2))
    assert r.ok, r.error
    x1, x2 = r.column("vdp.x1"), r.column("vdp.x2")
    crossings = r.column("vdp.crossings")
    assert crossings[-1] >= 2  # the oscillator changed sign at least twice
    np.testing.assert_array_equal(r.column("a.yi"), crossings)
    np.testing.assert_array_equal(r.column("a.yb"), (x1 > 0).astype(float))
    np.testing.assert_array_equal(r.column("vdp.positive"), (x1 > 0).astype(float))
    rounded = np.sign(x1) * np.floor(np.abs(x1) + 0.5)  # nearest, halves away from zero
    np.testing.assert_array_equal(r.column("b.yi"), rounded)
    assert set(np.unique(rounded)) >= {-2.0, 2.0}
    np.testing.assert_array_equal(r.column("b.yb"), (x2 != 0).astype(float))
    assert r.column("b.yb").min() == 0.0  # x2 starts at 0: false once


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("dec", [1, 4])
def test_typed_configs_are_bit_identical(tmp_path, kfmus, algorithm, dec):
    both(typed(tmp_path, kfmus, algorithm, dec, stop=0.3))
    # h does not divide the span: a shortened last step (and a decimated one ending at stop)
    r = both(typed(tmp_path, kfmus, algorithm, dec, stop=0.1005))
    assert r.times[-1] == 0.1005


def test_termination_request_ends_the_run_normally_in_both_paths(tmp_path, kfmus):
    # b's doStep from t = 0.25 returns fmi2Discard with fmi2Terminated = true (and logs no
    # error): the run ends there normally, with the samples up to 0.25 kept
    r = both(typed(tmp_path, kfmus, stop=1.0, step=0.01, b_params=TERMINATE))
    assert r.ok, r.error
    assert r.terminated["instance"] == "b" and r.terminated["time"] == pytest.approx(0.25)
    assert r.times[-1] == pytest.approx(0.25) and len(r.times) == 26
    assert r.summary["macro_steps"] == 25


TERMINATE = "parameters = { terminate_at = 0.25 }"


def test_input_files_of_every_numeric_type(tmp_path, kfmus):
    csv = write(
        tmp_path / "u.csv",
        "time [s],vdp.u,b.ui,b.ub\n0.0,0.0,1,true\n0.05,0.5,-3,false\n0.1,-1.0,7,true\n",
    )
    cfg = write(
        tmp_path / "inputs.toml",
        f"""
connections = ["vdp.x1 -> a.u", "vdp.crossings -> a.ui"]
[simulation]
stop = 0.2
step = 0.01
[instances.vdp]
fmu = "{kfmus["VanDerPol"]}"
[instances.a]
fmu = "{kfmus["Feedthrough"]}"
[instances.b]
fmu = "{kfmus["Feedthrough"]}"
[[inputs]]
file = "{csv}"
[outputs]
variables = ["vdp.x1", "a.y", "b.yi", "b.yb"]
""",
    )
    r = both(cfg)
    assert r.ok, r.error
    t = r.times
    want_i = np.where(t < 0.05 - 1e-12, 1, np.where(t < 0.1 - 1e-12, -3, 7))
    np.testing.assert_array_equal(r.column("b.yi"), want_i)
    want_b = np.where((t >= 0.05 - 1e-12) & (t < 0.1 - 1e-12), 0, 1)
    np.testing.assert_array_equal(r.column("b.yb"), want_b)


def test_mock_components_run_the_python_loop():
    from cosim.engine.mock import MockComponent, mock_system

    m = MockComponent("Adder", inputs={"u": 0.0}, outputs={"y": 0.0},
                      step=lambda t, h, v: v.update(y=v["u"] + 1.0))  # fmt: skip
    master = Master(mock_system({"m": m}, ["m.y -> m.u"], stop=0.5, step=0.1), {"m": m})
    r = master.run()
    assert r.ok and master.stepping == "python"
    np.testing.assert_array_equal(r.column("m.y"), [0, 1, 2, 3, 4, 5])


RUN_ONE = """
import sys
sys.path.insert(0, {root!r})
from cosim.engine.master import Master
from cosim.config.validate import load_and_validate
m = Master(load_and_validate({cfg!r}))
r = m.run()
assert r.ok, r.error
print("STEPPING", m.stepping)
"""


def test_the_kernel_is_compiled_into_the_cache_or_the_python_loop_runs(tmp_path, kfmus):
    import os
    import subprocess
    import sys

    cfg = chain(tmp_path, kfmus, stop=0.01)
    root = str(Path(__file__).resolve().parents[2])
    code = RUN_ONE.format(root=root, cfg=str(cfg))
    seen = {}
    for label, extra in (("no compile", {"ROBOCOSIM_NO_COMPILE": "1"}), ("compile", {})):
        cache = tmp_path / f"cache_{len(seen)}"
        env = {**os.environ, "ROBOCOSIM_CACHE": str(cache), **extra}
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, timeout=120)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-2000:]
        seen[label] = (proc.stdout.split("STEPPING ")[-1].strip(),
                       sorted(p.name for p in cache.glob("cosim_kernel_*.so")))  # fmt: skip
    assert seen["no compile"] == ("python", [])
    assert seen["compile"][0] == "kernel" and len(seen["compile"][1]) == 1


# ---- the C test FMUs of every kind (testfmu of tests/cosim/c_fmus.py) ----------------------------
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_native_test_fmus_are_bit_identical(tmp_path, cfmus, algorithm):
    sim = f'algorithm = "{algorithm}"'
    for d in (1, 2):  # Counter: Integer/Boolean outputs, then a termination request
        r = both(write(tmp_path / f"counter{d}.toml", f"""
[simulation]
stop = 1.0
step = 0.1
{sim}
[instances.c]
fmu = "{cfmus["Counter"]}"
decimation = {d}
"""))  # fmt: skip
        assert r.terminated is not None and r.terminated["instance"] == "c"
    for stop, d in ((1.2, 3), (1.05, 1), (1.05, 4)):  # held outputs, shortened last steps
        r = both(write(tmp_path / f"lag{d}.toml", f"""
connections = ["lag.x -> lag2.u"]
[simulation]
stop = {stop}
step = 0.1
{sim}
[instances.lag]
fmu = "{cfmus["FirstOrder"]}"
decimation = {d}
parameters = {{ u = 2.0 }}
[instances.lag2]
fmu = "{cfmus["FirstOrder"]}"
"""))  # fmt: skip
        assert r.ok and r.times[-1] == stop
    csv = write(tmp_path / "u.csv", "time,ft1.r,ft1.i,ft1.b,ft1.e\n"
                + "".join(f"{0.1 * k:.1f},{0.5 * k - 1},{k - 3},{k % 2},{1 + k % 3}\n"
                          for k in range(13)))  # fmt: skip
    conns = ", ".join(f'"ft1.{p}_out -> ft2.{p}"' for p in ("r", "i", "b", "e"))
    for d1, d2 in ((1, 1), (3, 2)):  # Real, Integer, Boolean, Enumeration through a chain
        r = both(write(tmp_path / f"ft{d1}{d2}.toml", f"""
connections = [{conns}]
[simulation]
stop = 1.2
step = 0.1
{sim}
[instances.ft1]
fmu = "{cfmus["Feedthrough"]}"
decimation = {d1}
[instances.ft2]
fmu = "{cfmus["Feedthrough"]}"
decimation = {d2}
[[inputs]]
file = "{csv}"
[outputs]
variables = ["ft1.r_out", "ft1.i_out", "ft1.b_out", "ft1.e_out", "ft2.r_out", "ft2.i_out",
             "ft2.b_out", "ft2.e_out"]
"""))  # fmt: skip
        assert r.ok, r.error
        if d1 == d2 == 1:  # a feedthrough chain: everything equals the file's values at once
            np.testing.assert_array_equal(r.column("ft2.i_out"), np.arange(13) - 3)
            np.testing.assert_array_equal(r.column("ft2.e_out"), 1 + np.arange(13) % 3)


def test_string_values_run_the_python_loop(tmp_path, cfmus):
    cfg = write(tmp_path / "s.toml", f"""
connections = ["ft1.s_out -> ft2.s"]
[simulation]
stop = 0.3
step = 0.1
[instances.ft1]
fmu = "{cfmus["Feedthrough"]}"
[instances.ft2]
fmu = "{cfmus["Feedthrough"]}"
""")  # fmt: skip
    m, r = run_master(cfg, True)
    assert r.ok and m.stepping == "python"
