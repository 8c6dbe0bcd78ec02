"""ImpedanceControllerNative (fmus/native/impedance_controller.c) against the Python IOIC and
against independent truth.

Why the native and the Python IOIC are not bit-identical everywhere: during the learning window
both perform the same IEEE operations (exploration, data rows, reference integrator, CasADi
blend and impedance map), and the co-simulations agree bit for bit up to the end of the window
(checked). The policy iteration then solves its least squares by Householder QR in C and by
LAPACK's SVD (``numpy.linalg.lstsq``) in Python; the two round differently, so the learned
gains differ by about the data's condition number times 1e-16 (~1e-14 relative here) and the
closed loop carries that difference on. The bound asserted is 1e-9 relative to each signal's
largest magnitude.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
import tomllib
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from controllers import defaults
from controllers.ioic import AxisParameters
from controllers.ioic_model import impedance_from_gain
from cosim.config.validate import load_and_validate
from cosim.engine.master import run
from fmus.native import build
from tests.fmus.fmu_helpers import Extracted
from tests.fmus.test_native import native_fmus

pytestmark = pytest.mark.fmu

CONFIGS = build.ROOT / "configs"
PYTHON_IOIC = build.ROOT / "build" / "fmus" / "ImpedanceController.fmu"
SIGNALS = [
    "plant.q", "plant.x", "human.f", "ioic.x_r", "ioic.v_r", "ioic.a_r", "ioic.M_d", "ioic.B_d",
    "ioic.K_d", "ioic.phase", "ioic.fallback", "ntsm.tau",
]


@pytest.fixture(scope="module")
def native() -> Path:
    return native_fmus()["ImpedanceController"]


def _config(tmp: Path, name: str, ioic_fmu: Path) -> Path:
    path = CONFIGS / name
    data = tomllib.loads(path.read_text())
    for inst in data["instances"].values():
        inst["fmu"] = str((path.parent / inst["fmu"]).resolve())
        if not Path(inst["fmu"]).is_file():
            pytest.skip(f"{inst['fmu']} not built (make fmus)")
    data["instances"]["ioic"]["fmu"] = str(ioic_fmu)
    data.pop("plots", None)
    data["outputs"]["variables"] = SIGNALS
    out = tmp / f"{Path(name).stem}_{ioic_fmu.stem}.toml"
    out.write_text(tomli_w.dumps(data))
    return out


def _compare_runs(tmp_path, name, native):
    if not PYTHON_IOIC.is_file():
        pytest.skip("ImpedanceController.fmu not built (make fmus)")
    runs = {}
    for fmu in (PYTHON_IOIC, native):
        r = run(load_and_validate(_config(tmp_path, name, fmu)))
        assert r.ok, r.error
        runs[fmu] = r
    py, c = runs[PYTHON_IOIC], runs[native]
    assert c.names == py.names and np.array_equal(c.times, py.times)
    for j, sig in enumerate(py.names):
        scale = float(np.max(np.abs(py.data[:, j])))
        worst = float(np.max(np.abs(c.data[:, j] - py.data[:, j])))
        assert worst <= 1e-9 * max(scale, 1e-300), (sig, worst, scale)
    # bit for bit while learning: the same operations (module docstring)
    window = defaults.IOIC["interval"] * defaults.IOIC["n_intervals"]
    learning = py.times < window - 1e-9
    assert np.array_equal(c.data[learning], py.data[learning])
    return py, c


def _learned_gain(result) -> np.ndarray:
    M, B, K = (
        np.array([result.column(f"ioic.{p}[{a}]")[-1] for a in (1, 2, 3)])
        for p in ("M_d", "B_d", "K_d")
    )
    return np.stack([K / M, B / M, 1 / M], axis=1)


@pytest.mark.slow
def test_native_equals_python_ioic_at_10_ms(tmp_path, native):
    py, c = _compare_runs(tmp_path, "hri_kr5.toml", native)
    assert c.column("ioic.phase")[-1] == 3.0
    assert not np.any(c.data[:, [c.names.index(f"ioic.fallback[{a}]") for a in (1, 2, 3)]])
    # independent truth: the gain the theory predicts for this co-simulation (the continuous
    # optimum of the loop with the human's sample-and-hold delay h/2)
    want = AxisParameters().references(0.01)["data"]
    learned = _learned_gain(c)
    assert np.max(np.abs(learned / want - 1)) < 5e-3, (learned, want)
    k0 = impedance_from_gain(np.array(defaults.K0))
    assert c.column("ioic.M_d[1]")[0] == pytest.approx(k0[0], rel=1e-15)  # K0 while learning
    assert np.max(np.abs(learned - _learned_gain(py))) <= 1e-9 * np.max(np.abs(learned))


@pytest.mark.slow
def test_native_equals_python_ioic_at_1_ms(tmp_path, native):
    _, c = _compare_runs(tmp_path, "hri_kr5_1ms.toml", native)
    assert c.column("ioic.phase")[-1] == 3.0
    want = AxisParameters().references(0.001)["data"]
    assert np.max(np.abs(_learned_gain(c) / want - 1)) < 5e-3


# ------------------------------------------------------------------ the least-squares solver
@pytest.fixture(scope="module")
def linalg(native, tmp_path_factory):
    """rcs_linalg.c as shipped in the FMU's sources, compiled alone (default visibility)."""
    folder = tmp_path_factory.mktemp("linalg")
    with zipfile.ZipFile(native) as z:
        for name in ("rcs_linalg.c", "rcs_linalg.h", "rcs_glibc.h"):
            (folder / name).write_bytes(z.read(f"sources/{name}"))
    so = folder / "librcs_linalg.so"
    cmd = [build.compiler(), "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-std=c99",
           "-Wall", "-Wextra", "-Werror", "-I", str(folder), str(folder / "rcs_linalg.c"),
           "-o", str(so), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lib = ctypes.CDLL(str(so))
    dp, i = ctypes.POINTER(ctypes.c_double), ctypes.c_int
    lib.rcs_lstsq.argtypes = [dp, i, i, dp, dp, ctypes.c_double]
    lib.rcs_lstsq.restype = i
    lib.rcs_singular_values.argtypes = [dp, i, i, dp]
    lib.rcs_singular_values.restype = i
    return lib


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _c_lstsq(lib, A, b):
    Af = np.asfortranarray(A, dtype=float).copy(order="F")
    bf, x = np.array(b, dtype=float), np.full(A.shape[1], np.nan)
    rank = lib.rcs_lstsq(_ptr(Af), A.shape[0], A.shape[1], _ptr(bf), _ptr(x), 0.0)
    return x, rank


def _matrix(rng, m, n, cond):
    U, _ = np.linalg.qr(rng.standard_normal((m, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return U @ np.diag(np.logspace(0, -np.log10(cond), n)) @ V.T


@pytest.mark.parametrize("cond", [1e1, 1e4, 1e8])
@pytest.mark.parametrize("m, n", [(40, 9), (400, 9), (12, 12)])
def test_least_squares_equals_numpy_lstsq(linalg, m, n, cond):
    rng = np.random.default_rng(int(cond) + m + n)
    for _ in range(20):
        A = _matrix(rng, m, n, cond) * 10.0 ** rng.uniform(-1, 1, n)  # unevenly scaled columns
        x_true = rng.standard_normal(n)
        b = A @ x_true + (1e-3 * rng.standard_normal(m) if m > n else 0.0)
        x, rank = _c_lstsq(linalg, A, b)
        assert rank == n
        ref, *_ = np.linalg.lstsq(A, b, rcond=None)
        kappa = np.linalg.cond(A)
        tol = 1e-14 * kappa * (kappa if m > n else 1.0) + 1e-13
        assert np.linalg.norm(x - ref) <= tol * np.linalg.norm(ref), (kappa,)
        # the normal equations hold at the solution (optimality, independent of numpy)
        g = A.T @ (A @ x - b)
        assert np.linalg.norm(g) <= 1e-11 * kappa * np.linalg.norm(A) ** 2 * np.linalg.norm(x)


def test_least_squares_reports_the_rank_of_a_deficient_matrix(linalg):
    rng = np.random.default_rng(3)
    A = rng.standard_normal((40, 9))
    A[:, 4] = 2 * A[:, 1] - A[:, 7]  # one dependent column
    x, rank = _c_lstsq(linalg, A, rng.standard_normal(40))
    assert rank == 8 and np.all(np.isnan(x))  # no solution is returned
    A[:, 4] += 1e-9 * rng.standard_normal(40)  # far above eps max(m, n) relative: full rank
    assert _c_lstsq(linalg, A, rng.standard_normal(40))[1] == 9


@pytest.mark.parametrize("cond", [1e1, 1e6, 1e12])
def test_singular_values_equal_numpy_svd(linalg, cond):
    rng = np.random.default_rng(7)
    A = _matrix(rng, 40, 9, cond) * 10.0 ** rng.uniform(-2, 2, 9)
    sv = np.empty(9)
    sweeps = linalg.rcs_singular_values(_ptr(np.asfortranarray(A).copy(order="F")), 40, 9, _ptr(sv))
    assert 0 < sweeps <= 60
    ref = np.linalg.svd(A, compute_uv=False)
    assert np.max(np.abs(sv - ref)) <= 1e-14 * ref[0] * 9


# ------------------------------------------------------------------ FMU state, errors, fallback
H = 0.01


class Loop:
    """The IOIC FMU in an ideal outer loop: the robot is at the reference (x = x_r, v = v_r),
    the human is the nominal model K_h f' + K_f f = K_c (x_d - x) discretised exactly with x
    held over the step, x_d a sinusoid per axis."""

    def __init__(self, inst) -> None:
        self.inst = inst
        self.f = np.zeros(3)
        hp = defaults.HUMAN
        self.decay = np.exp(-hp["K_f"] * H / hp["K_h"])
        self.gain = hp["K_c"] / hp["K_f"]

    def desired(self, t):
        w = np.array([1.3, 2.1, 0.7])
        x0 = np.array([0.6, 0.0, 0.4])
        return x0 + 0.03 * np.sin(w * t), 0.03 * w * np.cos(w * t), -0.03 * w**2 * np.sin(w * t)

    def step(self, k: int) -> list[float]:
        t = k * H
        xr = np.array(self.inst.get([f"x_r[{i}]" for i in (1, 2, 3)]))
        vr = np.array(self.inst.get([f"v_r[{i}]" for i in (1, 2, 3)]))
        xd, vd, ad = self.desired(t)
        values = {}
        for i in range(3):
            values.update({f"x[{i + 1}]": xr[i], f"v[{i + 1}]": vr[i], f"f[{i + 1}]": self.f[i],
                           f"x_d[{i + 1}]": xd[i], f"v_d[{i + 1}]": vd[i],
                           f"a_d[{i + 1}]": ad[i]})
        self.inst.set(values)
        assert self.inst.step(t, H) == "ok", self.inst.messages[-3:]
        self.f = self.decay * self.f + (1 - self.decay) * self.gain * (xd - xr)
        return self.inst.get(OUTS)


OUTS = [f"{p}[{i}]" for p in ("x_r", "v_r", "a_r", "M_d", "B_d", "K_d", "fallback")
        for i in (1, 2, 3)] + ["phase"]


@pytest.fixture(scope="module")
def extracted(native):
    ex = Extracted(native)
    yield ex
    ex.cleanup()


@pytest.mark.parametrize("split, params", [
    (200, {}),  # mid-learning: the buffers hold 19 intervals
    (401, {"iterations_per_step": 1}),  # mid-iteration: one iteration per step
])
def test_state_restore_and_continue_equals_an_uninterrupted_run(extracted, split, params):
    steps = 560
    a = extracted.instance("a")
    a.init(params)
    loop = Loop(a)
    rows = [loop.step(k) for k in range(split)]
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    f_saved = loop.f.copy()
    phase_at_split = rows[-1][-1]
    rows += [loop.step(k) for k in range(split, steps)]
    a.free()
    assert phase_at_split == (0.0 if split == 200 else 1.0)
    assert rows[-1][-1] >= 2.0  # learned and blending/converged
    assert not any(rows[-1][18:21]), "learning failed in the test loop"
    # a fresh instance restored from the serialised state continues the same way
    b = extracted.instance("b")
    b.init(params)
    b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
    loop_b = Loop(b)
    loop_b.f = f_saved
    again = [loop_b.step(k) for k in range(split, steps)]
    b.free()
    assert again == rows[split:]


@pytest.mark.parametrize("params, text", [
    ({"K_h[2]": -0.2}, "K_h[2]"),
    ({"R[3]": 0.0}, "R[3]"),
    ({"Q[4]": -1.0}, "Q[4]"),
    ({"K0[1]": -40.0}, "not stabilising"),
    ({"n_intervals": 5}, "n_intervals"),
    ({"rank_rtol": 2.0}, "rank_rtol"),
    ({"band_min": 20.0}, "band_min"),
    ({"seed": 100000}, "seed"),
    ({"max_iter": 1}, "max_iter"),
])
def test_invalid_parameters_are_errors_at_initialisation_naming_them(extracted, params, text):
    inst = extracted.instance("bad")
    assert inst.init_status(params) == "error"
    errors = [m for s, c, m in inst.messages if s == "error"]
    assert any(text in m for m in errors), inst.messages
    inst.free()


def test_failed_learning_keeps_k0_and_logs_a_warning(extracted):
    inst = extracted.instance("fail")
    inst.init({"residual_tol": 1e-14})  # no real data fit the Bellman equations that well
    loop = Loop(inst)
    rows = [loop.step(k) for k in range(450)]
    inst.free()
    assert rows[-1][18:21] == [1.0, 1.0, 1.0] and rows[-1][-1] >= 2.0
    m0, b0, k0 = impedance_from_gain(np.array(defaults.K0))
    assert rows[-1][9:18] == pytest.approx([m0] * 3 + [b0] * 3 + [k0] * 3, rel=1e-15)
    warnings = [m for s, c, m in inst.messages if s == "warning" and c == "logStatusWarning"]
    assert len(warnings) == 3 and all("learning FAILED" in m and "K0" in m for m in warnings)
    assert all(f"axis {a}" in w for a, w in enumerate(warnings))


@pytest.mark.parametrize("params", [
    {"iterations_per_step": 1},  # the iteration spread over steps, K0 held meanwhile
    {"n_tones": 5, "seed": 7, "n_intervals": 12, "interval": 0.23, "T_s": 0.5},
    {"residual_tol": 1e-14},  # learning fails on every axis: K0 kept
    {"band_min": 0.3, "band_max": 30.0, "n_tones": 13, "tol": 1e-3, "max_iter": 3},
])
def test_native_equals_python_fmu_in_the_ideal_loop(extracted, params):
    """Other settings than the configs', step by step: the same outputs (1e-9 relative) and the
    same warnings."""
    if not PYTHON_IOIC.is_file():
        pytest.skip("ImpedanceController.fmu not built (make fmus)")
    py_ex = Extracted(PYTHON_IOIC)
    rows, logs = {}, {}
    for key, ex in (("python", py_ex), ("native", extracted)):
        inst = ex.instance(key)
        inst.init(params)
        loop = Loop(inst)
        with warnings.catch_warnings():  # the Python IOIC also issues its warnings in Python
            warnings.simplefilter("ignore")
            rows[key] = np.array([loop.step(k) for k in range(520)])
        logs[key] = [m for s, c, m in inst.messages if s == "warning"]
        inst.free()
    py_ex.cleanup()
    py, c = rows["python"], rows["native"]
    assert py[-1, -1] >= 2.0  # the iteration has finished
    scale = np.max(np.abs(py), axis=0)
    assert np.all(np.abs(c - py) <= 1e-9 * np.maximum(scale, 1e-300)), np.max(np.abs(c - py))
    assert len(logs["native"]) == len(logs["python"])
    for a, b in zip(logs["native"], logs["python"], strict=True):  # same axis, same verdict
        assert re.search(r"IOIC axis (\d)", a)[1] == re.search(r"IOIC axis (\d)", b)[1]
        assert ("learning FAILED" in a) == ("learning FAILED" in b), (a, b)
