"""Any step a host sends: every FMU, native and Python, gives the numbers of the exact grid
``t = start + n H`` when stepped the way fmpy (counted time), the Ecos engine (``t += H``) and
OMSimulator (a running sum with ``h = t_next - t`` and a last step of a rounding residue) do,
from a start time of 0 or not; a residue step changes no output; variable steps reach the
model as sent (checked against scipy's ``solve_ivp`` of the plant's equations); a time off by
more than the host's rounding is an error that changes nothing."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from fmus import host_time
from fmus.native.models import MODELS
from tests.fmus.fmu_helpers import Extracted
from tests.fmus.host_styles import host_steps, run_jacobi
from tests.fmus.test_native import native_fmus

pytestmark = pytest.mark.fmu

STYLES = ("count", "sum", "omsimulator")
H = 0.01


# ------------------------------------------------------------------------ the rule itself
@pytest.mark.parametrize("start", [0.0, 3.7, -2.5])
@pytest.mark.parametrize("style", STYLES)
def test_every_host_style_maps_onto_the_exact_grid(style, start):
    steps = host_steps(style, start, start + 12.0, H)
    clock = host_time.HostClock(start)
    model = []
    for t, h in steps:
        model.append(clock.check(t, h))
        clock.advance(t, h, stepped=model[-1][1] > 0)
    regular = [(mt, mh) for mt, mh in model if mh > 0]
    assert len(regular) == 1200
    assert regular == [(start + n * H, H) for n in range(1200)]  # the exact grid, bit for bit
    residues = [h for (_, h), (_, mh) in zip(steps, model, strict=True) if mh == 0]
    if style == "omsimulator":
        assert len(residues) == 1 and 0 < residues[0] < 1e-12  # the last step (2.1e-13 s at 0)
    else:
        assert residues == []


def test_omsimulator_ends_where_the_issue_measured_it():
    steps = host_steps("omsimulator", 0.0, 12.0, H)
    assert f"{steps[-1][0]:.16g}" == "11.99999999999979"
    assert steps[-1][1] == pytest.approx(2.1e-13, rel=0.01)


def test_a_time_off_by_more_than_rounding_is_an_error_naming_both():
    clock = host_time.HostClock(0.0)
    clock.advance(0.0, H, stepped=True)
    with pytest.raises(ValueError, match=r"= 0\.0105 s, but the instance is at t = 0\.01 s"):
        clock.check(0.0105, H)
    assert clock.check(0.01 + 5e-9, H) == (0.01, H)  # within 1e-6 of the grid step


def test_steps_off_the_grid_reach_the_model_as_sent():
    assert host_time.model_step(0.0, 0.01, 0.0153, 0.0071) == (0.0153, 0.0071)
    assert host_time.model_step(0.0, 0.01, 0.02, 0.0071) == (0.02, 0.0071)


# ------------------------------------------------------------------------ native FMUs, C host
@pytest.fixture(scope="module")
def extracted():
    found = {name: Extracted(path) for name, path in native_fmus().items()}
    yield found
    for ex in found.values():
        ex.cleanup()


@pytest.fixture(scope="module")
def step_host(tmp_path_factory) -> Path:
    from fmus.native import build

    exe = tmp_path_factory.mktemp("step_host") / "step_host"
    cmd = [build.compiler(), "-Wall", "-Wextra", "-Werror", "-O1", "-I", str(build.fmi_headers())]
    cmd += ["-I", str(build.HERE), str(Path(__file__).with_name("step_host.c")), "-o", str(exe)]
    proc = subprocess.run([*cmd, "-ldl", "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def _outputs(ex: Extracted) -> list[str]:
    return [v.name for v in ex.md.modelVariables if v.causality == "output"]


def _c_rows(exe: Path, ex: Extracted, start: float, stop: float, style: str) -> np.ndarray:
    outs = ",".join(str(ex.vr[n]) for n in _outputs(ex))
    args = [str(exe), ex.dir, ex.md.coSimulation.modelIdentifier, ex.md.guid]
    args += [repr(start), repr(stop), repr(H), style, outs]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [line.split()[1:] for line in proc.stdout.splitlines() if line.startswith("ROW ")]
    return np.array(rows, dtype=float)


#: The IOIC cannot learn with its inputs held (rank condition at 4 s): stop before.
DURATION = {"ImpedanceController": 3.0}


@pytest.mark.parametrize("start", [0.0, 3.7])
@pytest.mark.parametrize("name", list(MODELS))
def test_native_fmu_gives_the_exact_grid_numbers_in_every_host_style(
    step_host, extracted, name, start
):
    stop = start + DURATION.get(name, 12.0)
    exact = _c_rows(step_host, extracted[name], start, stop, "count")
    n = round((stop - start) / H)
    assert len(exact) == n + 1
    assert np.any(exact[-1, 1:] != exact[0, 1:])  # the outputs do move
    ecos = _c_rows(step_host, extracted[name], start, stop, "sum")
    assert np.array_equal(ecos[:, 1:], exact[:, 1:])
    oms = _c_rows(step_host, extracted[name], start, stop, "omsimulator")
    assert len(oms) == n + 2 and oms[-1, 0] == stop and 0 < stop - oms[-2, 0] < 1e-12
    assert np.array_equal(oms[:-1, 1:], exact[:, 1:])
    assert np.array_equal(oms[-1, 1:], oms[-2, 1:])  # the residue step moves no output


@pytest.mark.parametrize(("name", "signals"), [
    ("Human", ["x_d", "v_d", "a_d"]), ("JointDisturbance", ["tau_d"])
])
def test_a_start_time_is_a_time_on_the_same_clock(step_host, extracted, name, signals):
    """Time-only outputs (the task trajectory, the disturbance) from a start at 3.7 s equal
    those of a run from 0 at the same absolute times."""
    ex = extracted[name]
    cols = [i for i, o in enumerate(_outputs(ex)) if o.split("[")[0] in signals]
    late = _c_rows(step_host, ex, 3.7, 5.7, "count")
    early = _c_rows(step_host, ex, 0.0, 5.7, "count")
    np.testing.assert_allclose(late[:, 0], early[370:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(late[:, 1:][:, cols], early[370:, 1:][:, cols], rtol=1e-10,
                               atol=1e-10)


# ------------------------------------------------------------------------ closed loop, both sets
def _loop(fmus: dict[str, Path], style, stop: float, substeps: int | None = None):
    plant = Extracted(fmus["RobotPlant"])
    ctrl = Extracted(fmus["TrajectoryController"])
    try:
        p, c = plant.instance("plant"), ctrl.instance("ntsm")
        p.init({"substeps": substeps} if substeps else None)
        c.init()
        x0 = p.get([f"x[{i}]" for i in (1, 2, 3)])
        c.set({f"x_r[{i + 1}]": x0[i] + d for i, d in enumerate((0.05, -0.04, 0.03))})
        conn = [("plant", f"{s}[{j}]", "ntsm", f"{s}[{j}]") for s in ("q", "qd") for j in
                range(1, 7)]
        conn += [("ntsm", f"tau[{j}]", "plant", f"tau[{j}]") for j in range(1, 7)]
        record = {"plant": [f"q[{j}]" for j in range(1, 7)],
                  "ntsm": [f"tau[{j}]" for j in range(1, 7)]}
        rows = run_jacobi({"plant": p, "ntsm": c}, conn, host_steps(style, 0.0, stop, H), record)
        p.free()
        c.free()
        return np.array(rows)
    finally:
        plant.cleanup()
        ctrl.cleanup()


@pytest.fixture(scope="module", params=["python", "native"])
def fmu_set(request, built_fmus):
    return built_fmus if request.param == "python" else native_fmus()


def test_closed_loop_has_no_output_jump_on_omsimulators_last_step(fmu_set):
    """Plant and trajectory controller (the issue's ``ntsm.tau[3]``): counted, accumulated and
    running-sum time give the same rows; the residue step leaves tau where it was."""
    stop = 3.0
    exact = _loop(fmu_set, "count", stop)
    assert np.ptp(exact[:, 7:], axis=0).max() > 1.0  # the controller does work
    assert np.array_equal(_loop(fmu_set, "sum", stop)[:, 1:], exact[:, 1:])
    oms = _loop(fmu_set, "omsimulator", stop)
    assert len(oms) == len(exact) + 1
    assert np.array_equal(oms[:-1, 1:], exact[:, 1:])
    assert np.array_equal(oms[-1, 1:], oms[-2, 1:])


def test_native_and_python_fmus_agree_in_the_loop(built_fmus):
    np.testing.assert_allclose(
        _loop(native_fmus(), "omsimulator", 1.0), _loop(built_fmus, "omsimulator", 1.0),
        rtol=1e-9, atol=1e-9,
    )


# ------------------------------------------------------------------------ variable steps
def _fall(path: Path, steps: list[float]) -> tuple[np.ndarray, np.ndarray, float]:
    """Initial and final ``[q; qd]`` of the plant stepped by ``steps``, and the end time."""
    ex = Extracted(path)
    inst = ex.instance("var")
    inst.init({"substeps": 4})
    assert ex.md.coSimulation.canHandleVariableCommunicationStepSize
    names = [f"q[{j}]" for j in range(1, 7)] + [f"qd[{j}]" for j in range(1, 7)]
    x0 = np.array(inst.get(names))
    t = 0.0
    for t0, h in host_steps(steps, 0.0, 0.0, 0.0):
        assert inst.step(t0, h) == "ok"
        t = t0 + h
    got = np.array(inst.get(names))
    inst.free()
    ex.cleanup()
    return x0, got, t


@pytest.mark.parametrize("which", ["python", "native"])
def test_variable_steps_follow_the_plant_equations(which, built_fmus):
    """The plant falling under gravity (inputs zero), stepped by a host with steps from 2 to
    17 ms, against ``solve_ivp`` of ``plant_ode`` (the plant's CasADi equations): the error is
    that of RK4 (order 4: halving every step divides it by 16)."""
    from scipy.integrate import solve_ivp

    from plant.catalog import load_robot
    from plant.plant_model import input_size, plant_ode_function

    path = (built_fmus if which == "python" else native_fmus())["RobotPlant"]
    steps = list(np.random.default_rng(7).uniform(0.002, 0.017, 50))
    x0, got, t = _fall(path, steps)
    _, halved, t2 = _fall(path, [h / 2 for h in steps for _ in range(2)])
    assert t2 == pytest.approx(t, abs=1e-12)
    robot = load_robot(MODELS["RobotPlant"].spec.port("robot").start)
    ode = plant_ode_function(6)
    u, p = np.zeros(input_size(6)), robot.dynamic_parameters()
    ref = solve_ivp(lambda _t, x: np.asarray(ode(x, u, p)).ravel(), (0, t), x0,
                    method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    error, error_halved = np.max(np.abs(got - ref)), np.max(np.abs(halved - ref))
    assert np.max(np.abs(got - x0)) > 0.05  # it did fall
    assert error < 1e-5
    assert 10 < error / error_halved < 25
