"""Native FMUs (fmus/native): the same ports and the same numbers as the Python components and
FMUs, FMI 2.0 conformance (validation, state, reset, resource locations), clean errors.

Independent truths: the step-wise components of ``controllers`` evaluated by CasADi's virtual
machine (the C code is generated from the same functions, so the numbers must agree to 1e-12),
the pythonfmu FMUs, the port table, fmpy's validator and the FMI 2.0 state machine.
"""

from __future__ import annotations

import ctypes
import shutil
import zipfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.model_description import read_build_description
from fmpy.validation import validate_fmu

from fmus.controller_ports import TRAJECTORY
from fmus.native import build
from fmus.native.models import MODELS
from fmus.ports import HUMAN, ROBOT_PLANT
from tests.fmus.fmu_helpers import Extracted

pytestmark = pytest.mark.fmu

BUILD = build.ROOT / "build" / "fmus"
TOL = 1e-12


@cache
def native_fmus() -> dict[str, Path]:
    """Model name -> an up-to-date native FMU (``build/fmus`` if current, else built afresh into
    a temporary folder, with the object cache every build shares)."""
    import tempfile

    out = None
    paths = {}
    for name, model in MODELS.items():
        made = BUILD / f"{model.identifier}.fmu"
        if build.up_to_date(model, made):
            paths[name] = made
            continue
        out = out or Path(tempfile.mkdtemp(prefix="rcs_native_"))
        paths[name], _ = build.build_model(model, out)
    return paths


@pytest.fixture(scope="module")
def plant_fmu():
    ex = Extracted(native_fmus()["RobotPlant"])
    yield ex
    ex.cleanup()


@pytest.fixture(scope="module")
def ntsm_fmu():
    ex = Extracted(native_fmus()["TrajectoryController"])
    yield ex
    ex.cleanup()


@pytest.fixture(scope="module")
def human_native():
    ex = Extracted(native_fmus()["Human"])
    yield ex
    ex.cleanup()


def names(spec, port):
    return spec.port(port).scalar_names()


# ------------------------------------------------------------------------ description, build
@pytest.mark.parametrize("name", list(MODELS))
def test_validation_gives_zero_messages(name):
    assert validate_fmu(str(native_fmus()[name])) == []


@pytest.mark.parametrize("name", list(MODELS))
def test_model_description_has_the_ports_of_the_table(name):
    spec = MODELS[name].spec
    md = read_model_description(str(native_fmus()[name]))
    assert md.modelName == spec.name
    assert md.coSimulation.modelIdentifier == MODELS[name].identifier
    assert not md.coSimulation.needsExecutionTool
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    scalars = [
        (p, s, v)
        for p in spec.ports
        for s, v in zip(p.scalar_names(), p.start_values(), strict=True)
    ]
    assert [v.name for v in md.modelVariables] == [s for _, s, _ in scalars]
    for vr, (var, (port, _, start)) in enumerate(zip(md.modelVariables, scalars, strict=True)):
        assert var.valueReference == vr
        assert (var.causality, var.variability, var.type) == (
            port.causality,
            port.variability,
            port.type,
        )
        if port.causality != "output":
            expected = start if port.type == "String" else float(start)
            got = var.start if port.type == "String" else float(var.start)
            assert got == expected, var.name
    outputs = {md.modelVariables[u.variable.valueReference].name for u in md.outputs}
    assert outputs == {s for p in spec.by_causality("output") for s in p.scalar_names()}
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough


@pytest.mark.parametrize("name", list(MODELS))
def test_same_variables_as_the_python_fmu(name, built_fmus):
    if name not in built_fmus:
        pytest.skip(f"Python {name} FMU not built")
    py = read_model_description(str(built_fmus[name]))
    nat = read_model_description(str(native_fmus()[name]))

    def rows(md):
        return [
            (v.name, v.valueReference, v.causality, v.variability, v.initial, v.type, v.unit)
            for v in md.modelVariables
        ]

    assert rows(nat) == rows(py)
    for a, b in zip(nat.modelVariables, py.modelVariables, strict=True):
        if a.type == "String" or a.start is None:
            assert a.start == b.start
        else:
            assert float(a.start) == float(b.start), a.name


@pytest.mark.parametrize("name", list(MODELS))
def test_fmu_ships_its_sources_and_a_valid_build_description(name):
    fmu = native_fmus()[name]
    with zipfile.ZipFile(fmu) as z:
        files = set(z.namelist())
    model = MODELS[name]
    assert f"binaries/linux64/{model.identifier}.so" in files
    configs = read_build_description(str(fmu), validate=True)
    assert [c.modelIdentifier for c in configs] == [model.identifier]
    listed = {f for s in configs[0].sourceFileSets for f in s.sourceFiles}
    assert {"fmi2_wrapper.c", model.source} <= listed
    assert {f"sources/{f}" for f in listed} <= files
    assert not any(f.startswith("resources/") for f in files)  # NULL resources are fine


def test_build_is_idempotent(tmp_path):
    model = MODELS["TrajectoryController"]
    src = native_fmus()["TrajectoryController"]
    shutil.copy2(src, tmp_path / src.name)
    build.build_model(model, tmp_path)  # rebuilds only if a source just changed
    before = (tmp_path / src.name).stat().st_mtime_ns
    path, rebuilt = build.build_model(model, tmp_path)
    assert not rebuilt and path.stat().st_mtime_ns == before
    assert build.stored_hash(path) == build.current_hash(model, path)


def test_only_fmi_functions_are_exported(plant_fmu):
    import subprocess

    so = Path(plant_fmu.dir) / "binaries" / "linux64" / "RobotPlantNative.so"
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not available")
    out = subprocess.run([nm, "-D", "--defined-only", str(so)], capture_output=True, text=True)
    symbols = {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}
    assert "fmi2DoStep" in symbols and "fmi2Instantiate" in symbols
    assert all(s.startswith("fmi2") for s in symbols if not s.startswith("_")), symbols


# ------------------------------------------------------------------------ numbers: plant
def _plant_inputs(k: int) -> dict[str, float]:
    tau = 30 * np.sin(0.3 * k + np.arange(6))
    f = [5 * np.cos(0.1 * k), -3.0, 2 * np.sin(0.2 * k), 0.1, -0.2, 0.05]
    tau_d = 0.5 * np.cos(0.7 * k + np.arange(6))
    values = {}
    for port, arr in (("tau", tau), ("f_ext", f), ("tau_d", tau_d)):
        values.update(dict(zip(names(ROBOT_PLANT, port), map(float, arr), strict=True)))
    return values


@pytest.mark.parametrize(
    "robot, substeps", [("kr5_arc_true", 4), ("kr5_arc_true", 3), ("puma560", 1)]
)
def test_plant_equals_the_component_step_by_step(plant_fmu, robot, substeps):
    from fmus.robot_plant_fmu import plant_orientation
    from plant.blocks import PlantComponent
    from plant.catalog import load_robot

    r = load_robot(robot)
    q0 = np.array([0.1, -0.9, 1.1, 0.2, 0.8, -0.1])
    comp = PlantComponent(r, q0, qd0=np.full(6, 0.05), substeps=substeps)
    inst = plant_fmu.instance("plant")
    params = {"robot": robot, "substeps": substeps}
    params.update(dict(zip(names(ROBOT_PLANT, "q0"), q0, strict=True)))
    params.update(dict(zip(names(ROBOT_PLANT, "qd0"), [0.05] * 6, strict=True)))
    inst.init(params)
    out = [s for p in ("q", "qd", "x", "v", "R_ee") for s in names(ROBOT_PLANT, p)]
    rot = plant_orientation()
    worst = 0.0
    h = 0.01
    for k in range(30):
        got = np.array(inst.get(out))
        R = np.asarray(rot(comp.outputs["q"], r.kinematic_parameters())).ravel()
        want = np.concatenate([comp.outputs[p] for p in ("q", "qd", "x", "v")] + [R])
        worst = max(worst, float(np.max(np.abs(got - want))))
        inputs = _plant_inputs(k)
        inst.set(inputs)
        for port in ("tau", "f_ext", "tau_d"):
            comp.set_input(port, [inputs[s] for s in names(ROBOT_PLANT, port)])
        assert inst.step(k * h, h) == "ok"
        comp.do_step(k * h, h)
    assert worst <= TOL
    assert np.max(np.abs(comp.state[:6] - q0)) > 1e-3  # it did move
    inst.free()


# ------------------------------------------------------------------------ numbers: NTSM
def _controller(mass_scale=0.9, switching="sat", ik_substeps=2):
    from controllers.ik import IkParameters
    from controllers.ntsm import NtsmParameters
    from controllers.scenario import perturbed_dynamics
    from controllers.trajectory import TrajectoryController
    from plant.catalog import load_robot

    def d(name):
        v = TRAJECTORY.port(name).start
        return np.array(v, dtype=float) if isinstance(v, tuple) else v

    robot = load_robot("kr5_arc_true")
    if mass_scale != 1.0:
        robot = perturbed_dynamics(robot, mass_scale)
    ntsm = NtsmParameters(
        6,
        lambda1=d("lambda1"),
        lambda2=d("lambda2"),
        ratio=d("ratio"),
        mu=d("mu"),
        eta=d("eta"),
        beta=d("beta"),
        delta=d("delta"),
        switching=switching,
    )
    ik = IkParameters(
        damping=d("ik_damping"),
        gain=d("ik_gain"),
        k_null=d("ik_k_null"),
        k_limit=d("ik_k_limit"),
        margin=d("ik_margin"),
        q_rest=d("ik_q_rest"),
        substeps=ik_substeps,
    )
    return TrajectoryController(robot, ntsm, ik, q0=d("q0"))


def _ntsm_inputs(k: int) -> dict[str, np.ndarray]:
    t = 0.01 * k
    q0 = np.array(TRAJECTORY.port("q0").start)
    return {
        "q": q0 + 0.02 * np.sin(3 * t + np.arange(6)),
        "qd": 0.06 * np.cos(3 * t + np.arange(6)),
        "x_r": np.array([0.7046, -0.008 + 0.03 * np.sin(t), 0.3277 + 0.01 * t]),
        "v_r": np.array([0.0, 0.03 * np.cos(t), 0.01]),
        "a_r": np.array([0.0, -0.03 * np.sin(t), 0.0]),
        "f_ext": np.array([1.0 * np.sin(t), -2.0, 0.5, 0.0, 0.0, 0.0]),
    }


@pytest.mark.parametrize(
    "mass_scale, switching, ik_substeps", [(0.9, "sat", 2), (1.0, "sign", 1), (1.3, "sat", 4)]
)
def test_trajectory_controller_equals_the_component(ntsm_fmu, mass_scale, switching, ik_substeps):
    comp = _controller(mass_scale, switching, ik_substeps)
    inst = ntsm_fmu.instance("ntsm")
    inst.init({"mass_scale": mass_scale, "switching": switching, "ik_substeps": ik_substeps})
    out = [s for p in ("tau", "q_r", "e") for s in names(TRAJECTORY, p)]
    worst = 0.0
    for k in range(40):
        got = np.array(inst.get(out))
        want = np.concatenate([comp.outputs[p] for p in ("tau", "q_r", "e")])
        worst = max(worst, float(np.max(np.abs(got - want))))
        u = _ntsm_inputs(k)
        inst.set(
            {
                s: float(v)
                for p, arr in u.items()
                for s, v in zip(names(TRAJECTORY, p), arr, strict=True)
            }
        )
        for p, arr in u.items():
            comp.set_input(p, arr)
        assert inst.step(0.01 * k, 0.01) == "ok"
        comp.do_step(0.01 * k, 0.01)
    assert worst <= TOL
    assert np.max(np.abs(comp.outputs["tau"])) > 1.0  # a real command, not zeros
    inst.free()


def test_native_equals_python_fmus(plant_fmu, ntsm_fmu, built_fmus):
    """The pythonfmu FMUs and the native ones, driven alike through fmpy."""
    if not {"RobotPlant", "TrajectoryController"} <= set(built_fmus):
        pytest.skip("Python FMUs not built")
    pairs = [
        (
            plant_fmu,
            Extracted(built_fmus["RobotPlant"]),
            ROBOT_PLANT,
            ("q", "qd", "x", "v", "R_ee"),
        ),
        (ntsm_fmu, Extracted(built_fmus["TrajectoryController"]), TRAJECTORY, ("tau", "q_r", "e")),
    ]
    if "Human" in built_fmus:
        pairs.append(
            (
                Extracted(native_fmus()["Human"]),
                Extracted(built_fmus["Human"]),
                HUMAN,
                ("f", "x_d", "v_d", "a_d"),
            )
        )
    for native, python, spec, outs in pairs:
        a, b = native.instance("n"), python.instance("p")
        a.init(), b.init()
        out = [s for p in outs for s in names(spec, p)]
        for k in range(15):
            assert np.max(np.abs(np.subtract(a.get(out), b.get(out)))) <= TOL, (spec.name, k)
            if spec is ROBOT_PLANT:
                u = _plant_inputs(k)
            elif spec is HUMAN:
                u = {"x[1]": 0.69, "x[2]": 0.01 * np.sin(k), "x[3]": 0.33}
            else:
                u = {
                    s: float(v)
                    for p, arr in _ntsm_inputs(k).items()
                    for s, v in zip(names(spec, p), arr, strict=True)
                }
            a.set(u), b.set(u)
            assert a.step(0.01 * k, 0.01) == "ok" and b.step(0.01 * k, 0.01) == "ok"
        a.free(), b.free()
        python.cleanup()
        if spec is HUMAN:
            native.cleanup()


# ------------------------------------------------------------------------ numbers: human
@pytest.mark.parametrize("substeps, t0", [(4, 0.0), (3, 0.37), (1, 0.0)])
def test_human_equals_the_component_step_by_step(human_native, substeps, t0):
    from controllers.scenario import TaskTrajectory
    from plant.blocks import HumanComponent

    center = np.array(HUMAN.port("center").start)
    traj = TaskTrajectory(center=center, amplitude=0.05, period=8.0, ramp=1.0)
    K_h, K_f, K_c = np.array([0.2, 0.3, 0.25]), np.array([1.0, 1.5, 0.8]), np.full(3, 500.0)
    comp = HumanComponent(
        K_h, K_f, K_c, traj, f0=np.array([0.5, 0.0, -1.0]), t0=t0, substeps=substeps
    )
    inst = human_native.instance("human")
    params = {"substeps": substeps, "f0[1]": 0.5, "f0[3]": -1.0}
    for port, arr in (("K_h", K_h), ("K_f", K_f), ("K_c", K_c)):
        params.update(dict(zip(names(HUMAN, port), map(float, arr), strict=True)))
    inst.init(params, t0=t0)
    out = [s for p in ("f", "x_d", "v_d", "a_d") for s in names(HUMAN, p)]
    worst = 0.0
    for k in range(150):  # through the 1 s start ramp
        t = t0 + 0.01 * k
        got = np.array(inst.get(out))
        want = np.concatenate([comp.outputs[p] for p in ("f", "x_d", "v_d", "a_d")])
        worst = max(worst, float(np.max(np.abs(got - want))))
        x = center + np.array([0.01, -0.02 * np.sin(t), 0.005 * t])
        inst.set(dict(zip(names(HUMAN, "x"), map(float, x), strict=True)))
        comp.set_input("x", x)
        assert inst.step(t, 0.01) == "ok"
        comp.do_step(t, 0.01)
    assert worst <= TOL
    assert np.max(np.abs(comp.outputs["f"])) > 1.0
    inst.free()


# ------------------------------------------------------------------------ FMI behaviour
def _run(inst, steps, start=0):
    for k in range(start, start + steps):
        inst.set(_plant_inputs(k))
        assert inst.step(0.01 * k, 0.01) == "ok"
    return inst.get([s for p in ("q", "qd", "x") for s in names(ROBOT_PLANT, p)])


def test_state_get_set_serialize_round_trip_is_bit_identical(plant_fmu):
    a = plant_fmu.instance("a")
    a.init()
    _run(a, 10)
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    assert bytes(a.slave.serializeFMUstate(a.slave.getFMUstate())) == bytes(blob)
    first = _run(a, 10, start=10)
    a.slave.setFMUstate(a.slave.deSerializeFMUstate(blob))
    assert _run(a, 10, start=10) == first
    a.slave.setFMUstate(state)
    assert _run(a, 10, start=10) == first
    # a state moves into another instance of the same FMU
    b = plant_fmu.instance("b")
    b.init()
    b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
    assert _run(b, 10, start=10) == first
    # a foreign or truncated blob is an error with a message, not a crash
    from fmpy.fmi1 import FMICallException

    for bad in (bytes(blob)[:40], b"not a state at all"):
        with pytest.raises(FMICallException):
            b.slave.deSerializeFMUstate(bad)
    assert any("not a state" in m or "truncated" in m for _, _, m in b.messages)
    a.slave.freeFMUstate(state)
    a.free(), b.free()


def test_reset_restarts_from_the_start_values(plant_fmu):
    a = plant_fmu.instance("a")
    a.init({"q0[2]": -0.7})
    first = _run(a, 5)
    a.slave.reset()
    a.init({"q0[2]": -0.7})
    assert _run(a, 5) == first
    a.slave.reset()
    a.init()  # start values again: q0[2] = -1
    assert a.get(["q[2]"]) == [-1.0]
    a.free()


def test_many_instances_are_independent(plant_fmu):
    insts = [plant_fmu.instance(f"i{j}") for j in range(3)]
    for j, inst in enumerate(insts):
        inst.init({"q0[1]": 0.1 * j})
    for k in range(8):  # interleaved
        for inst in insts:
            inst.set(_plant_inputs(k))
            assert inst.step(0.01 * k, 0.01) == "ok"
    together = [inst.get(["q[1]", "x[2]"]) for inst in insts]
    for inst in insts:
        inst.free()
    for j in range(3):
        alone = plant_fmu.instance("alone")
        alone.init({"q0[1]": 0.1 * j})
        _run(alone, 8)
        assert alone.get(["q[1]", "x[2]"]) == together[j]
        alone.free()
    assert together[0] != together[1]


#: Callbacks stay alive for the whole session: fmpy's C logger proxy keeps a static pointer to
#: the most recently registered Python logger (see tests/fmus/fmu_helpers.py).
_KEEP_ALIVE: list = []


class _Raw:
    """fmi2Instantiate through ctypes with any resource location (also NULL)."""

    def __init__(self, ex: Extracted):
        self.ex = ex
        self.messages: list[str] = []
        lib = ctypes.CDLL(
            str(Path(ex.dir) / "binaries" / "linux64" / f"{ex.md.coSimulation.modelIdentifier}.so")
        )
        self.lib = lib
        lib.fmi2Instantiate.restype = ctypes.c_void_p
        lib.fmi2Instantiate.argtypes = [
            ctypes.c_char_p,
            ctypes.c_int,
            ctypes.c_char_p,
            ctypes.c_char_p,
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_int,
        ]
        lib.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
        for fn in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode"):
            getattr(lib, fn).argtypes = [ctypes.c_void_p]
        lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        self.cb = fmi2CallbackFunctions()

        def logger(env, inst, status, category, message):
            self.messages.append(message.decode())

        self.cb.logger = fmi2CallbackLoggerTYPE(logger)
        _KEEP_ALIVE.append((self.cb, self.cb.logger))
        libc = ctypes.CDLL(None)
        self.cb.allocateMemory = ctypes.cast(libc.calloc, type(self.cb.allocateMemory))
        self.cb.freeMemory = ctypes.cast(libc.free, type(self.cb.freeMemory))
        try:
            import fmpy.logging as fmpy_logging

            fmpy_logging.addLoggerProxy(ctypes.byref(self.cb))
        except ImportError:  # pragma: no cover
            pass

    def instantiate(self, resources, guid=None, callbacks=True):
        guid = (guid or self.ex.md.guid).encode()
        res = None if resources is None else resources.encode()
        cb = ctypes.cast(ctypes.byref(self.cb), ctypes.c_void_p) if callbacks else None
        return self.lib.fmi2Instantiate(b"raw", 1, guid, res, cb, 0, 1)


@pytest.fixture(scope="module")
def raw(plant_fmu):
    return _Raw(plant_fmu)


@pytest.mark.parametrize(
    "form",
    [
        None,
        "file:{p}",
        "file://{p}",
        "file://{p}/",
        "file:///{q}",
        "file:////{q}",
        "file://localhost/{q}",
        "file:///{q}%20with%20space",
        "{p}",
    ],
)
def test_every_resource_location_form_is_accepted(raw, form, tmp_path):
    p = str(tmp_path / "resources")
    uri = None if form is None else form.format(p=p, q=p.lstrip("/"))
    comp = raw.instantiate(uri)
    assert comp, raw.messages[-3:]
    assert raw.lib.fmi2EnterInitializationMode(comp) == 0
    assert raw.lib.fmi2ExitInitializationMode(comp) == 0
    assert raw.lib.fmi2DoStep(comp, 0.0, 0.01, 1) == 0
    raw.lib.fmi2FreeInstance(comp)


def test_bad_resource_location_wrong_guid_and_null_callbacks_fail_cleanly(raw, capfd):
    raw.messages.clear()
    assert not raw.instantiate("http://example.com/resources")
    assert "not a file URI" in raw.messages[-1]
    assert not raw.instantiate(None, guid="{00000000-0000-0000-0000-000000000000}")
    assert "GUID" in raw.messages[-1] and "does not match" in raw.messages[-1]
    assert not raw.instantiate(None, callbacks=False)
    assert "functions is NULL" in capfd.readouterr().err


def test_calls_in_the_wrong_order_are_errors_with_a_message(plant_fmu):
    from fmpy.fmi1 import FMICallException

    a = plant_fmu.instance("order")
    calls = [
        ("doStep before init", lambda: a.slave.doStep(0.0, 0.01), "fmi2DoStep is not allowed"),
        ("get before init", lambda: a.slave.getReal([0 + 32]), "fmi2GetReal is not allowed"),
        ("exit before enter", a.slave.exitInitializationMode, "not allowed in instantiated"),
        ("terminate before init", a.slave.terminate, "fmi2Terminate is not allowed"),
    ]
    for what, call, text in calls:
        with pytest.raises(FMICallException):
            call()
        assert text in a.messages[-1][2], what
    a.init()
    step_mode = [
        ("set an output", lambda: a.slave.setReal([plant_fmu.vr["q[1]"]], [1.0]), "is an output"),
        (
            "set a fixed parameter",
            lambda: a.slave.setReal([plant_fmu.vr["q0[1]"]], [1.0]),
            "fixed parameter",
        ),
        ("unknown value reference", lambda: a.slave.getReal([9999]), "unknown value reference"),
        ("wrong type", lambda: a.slave.getInteger([plant_fmu.vr["q[1]"]]), "a Real variable"),
        ("setup twice", lambda: a.slave.setupExperiment(startTime=0.0), "not allowed in step"),
        ("negative step", lambda: a.slave.doStep(0.0, -0.01), "step > 0"),
    ]
    for what, call, text in step_mode:
        with pytest.raises(FMICallException):
            call()
        assert text in a.messages[-1][2], what
    assert a.step(0.0, 0.01) == "ok"  # misuse did not break the instance
    a.free()


def test_nan_input_is_an_error_naming_it_and_the_state_is_kept(plant_fmu):
    a = plant_fmu.instance("nan")
    a.init()
    _run(a, 3)
    state = a.slave.getFMUstate()
    before = a.get(["q[1]", "qd[1]"])
    a.set({"f_ext[2]": float("nan")})
    assert a.step(0.03, 0.01) == "error"
    assert any("f_ext[2]" in m and "t = 0.03" in m for _, _, m in a.messages)
    assert a.get(["q[1]", "qd[1]"]) == before
    assert a.step(0.03, 0.01) == "error"  # FMI error state until restored
    a.slave.setFMUstate(state)
    a.set({"f_ext[2]": 0.0})
    assert a.step(0.03, 0.01) == "ok"
    a.free()


@pytest.mark.parametrize(
    "which, params, text",
    [
        ("plant", {"robot": "nope"}, 'robot = "nope": not a robot embedded'),
        ("plant", {"robot": "my_robot.toml"}, "a native FMU reads no robot file: build one for it"),
        ("plant", {"q0[3]": float("nan")}, "q0[3] = nan"),
        ("plant", {"substeps": 0}, "substeps = 0, expected an integer >= 1"),
        ("ntsm", {"ratio": 1.5}, "ratio = 1.5, expected 1/2 < b/a < 1"),
        ("ntsm", {"ik_substeps": 3}, "ik_substeps = 3; this native FMU is generated for 1, 2, 4"),
        ("ntsm", {"eta[2]": -1.0}, "eta[2] = -1, expected a finite number > 0"),
        ("ntsm", {"switching": "tanh"}, "switching = \"tanh\", expected 'sign' or 'sat'"),
        ("ntsm", {"q0[2]": 3.5}, "q0[2] = 3.5 rad is outside the joint limits"),
        ("ntsm", {"mass_scale": 0.0}, "mass_scale = 0, expected a finite number > 0"),
    ],
)
def test_invalid_parameters_are_errors_naming_them(plant_fmu, ntsm_fmu, which, params, text):
    from fmpy.fmi1 import FMICallException

    ex = plant_fmu if which == "plant" else ntsm_fmu
    a = ex.instance("bad")
    a.slave.setupExperiment(startTime=0.0)
    a.slave.enterInitializationMode()
    a.set(params)
    with pytest.raises(FMICallException):
        a.slave.exitInitializationMode()
    assert any(text in m for _, _, m in a.messages), a.messages
    assert a.step(0.0, 0.01) == "error"
    a.slave.freeInstance()


def test_initial_outputs_are_available_in_initialization_mode(ntsm_fmu):
    comp = _controller()
    a = ntsm_fmu.instance("init")
    a.slave.setupExperiment(startTime=0.0)
    a.slave.enterInitializationMode()
    tau = a.get(names(TRAJECTORY, "tau"))
    assert np.max(np.abs(np.subtract(tau, comp.outputs["tau"]))) <= TOL
    a.slave.exitInitializationMode()
    a.free()
