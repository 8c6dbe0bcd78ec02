"""The FMI 3.0 versions of the native FMUs (fmus/native/fmi3): fmpy's FMI 3.0 validation
finds nothing, vector signals are arrays, each FMU runs in ``fmpy.simulate_fmu`` and equals its
FMI 2.0 twin (also run by fmpy) with the same inputs to 1e-12, and configs/hri_kr5_fmi3.toml
equals configs/hri_kr5_native.toml to 1e-12 through the master, in the kernel and in Python."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.config.validate import load_and_validate
from cosim.engine.master import Master
from fmus.native import build
from fmus.native.fmi3 import build_fmi3
from tests.fmus.test_native import native_fmus

pytestmark = pytest.mark.fmu

CONFIGS = build.ROOT / "configs"
H, STEPS = 0.01, 20


@pytest.fixture(scope="module")
def twins() -> dict[str, tuple]:
    """Model name -> (FMI 2.0 native FMU, its FMI 3.0 twin), built where missing."""
    out = {}
    for name, fmu2 in native_fmus().items():
        fmu3, _ = build_fmi3(fmu2, fmu2.parent / "fmi3")
        out[name] = (fmu2, fmu3)
    return out


def test_fmpy_validation_finds_nothing_and_vectors_are_arrays(twins):
    import fmpy
    from fmpy.validation import validate_fmu

    for name, (_fmu2, fmu3) in twins.items():
        assert validate_fmu(str(fmu3)) == [], name
        md = fmpy.read_model_description(str(fmu3), validate=True)
        assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == fmu3.stem
        shapes = {v.name: v.shape for v in md.modelVariables}
        if name == "RobotPlant":
            assert shapes["q"] == (6,) and shapes["tau"] == (6,) and shapes["f_ext"] == (3,)
            units = {v.name: v.unit for v in md.modelVariables}
            assert units["q"] == "rad" and units["tau"] == "N.m"
        if name == "ImpedanceController":
            assert shapes["K_d"] == (3,) and shapes["x"] == (3,)


def _inputs(md) -> dict:
    """Every Float64 input element set to 0.1 * its element number (the 1-based index in its
    FMI 2.0 name ``u[k]``), the same values for both versions."""
    values = {}
    for v in md.modelVariables:
        if v.causality != "input" or v.type not in ("Real", "Float64"):
            continue
        if v.shape:  # an FMI 3.0 array: u[1] .. u[n]
            values[v.name] = [0.1 * (k + 1) for k in range(int(np.prod(v.shape)))]
        else:  # a scalar, named u or u[k] (an element with a unit of its own)
            _, _, idx = v.name.partition("[")
            values[v.name] = 0.1 * int(idx[:-1]) if idx else 0.1
    return values


def test_each_fmi3_twin_equals_its_fmi2_native_fmu_in_fmpy(twins):
    import fmpy

    for name, (fmu2, fmu3) in twins.items():
        runs = {}
        for fmu, fmi3 in ((fmu2, False), (fmu3, True)):
            md = fmpy.read_model_description(str(fmu))
            runs[fmi3] = fmpy.simulate_fmu(
                str(fmu), stop_time=STEPS * H, step_size=H, output_interval=H,
                start_values=_inputs(md),
            )  # fmt: skip
        r2, r3 = runs[False], runs[True]
        assert len(r2) == len(r3) == STEPS + 1, name
        for out in r3.dtype.names[1:]:
            a3 = np.asarray(r3[out], dtype=float).reshape(len(r3), -1)
            cols = [c for c in r2.dtype.names if c == out or c.startswith(out + "[")]
            a2 = np.stack([np.asarray(r2[c], dtype=float) for c in cols], axis=1)
            np.testing.assert_allclose(a3, a2, rtol=0, atol=1e-12, err_msg=f"{name}.{out}")


def test_hri_fmi3_config_equals_the_native_config(twins):
    cfg3, cfg2 = CONFIGS / "hri_kr5_fmi3.toml", CONFIGS / "hri_kr5_native.toml"
    built = all((CONFIGS.parent / "build" / "fmus" / "fmi3" / f"{b[1].name}").is_file()
                for b in twins.values())  # fmt: skip
    if not built:
        pytest.skip("build/fmus/fmi3 not built (make fmus)")
    results = {}
    for cfg in (cfg2, cfg3):
        m = Master(load_and_validate(cfg))
        results[cfg.name] = (m.run(), m.stepping)
    (r2, s2), (r3, s3) = results[cfg2.name], results[cfg3.name]
    assert r2.ok and r3.ok and s3 == s2 == "kernel"
    assert r2.names == r3.names and len(r3.times) == 1201
    np.testing.assert_array_equal(r3.times, r2.times)
    np.testing.assert_allclose(r3.data, r2.data, rtol=0, atol=1e-12)
    m = Master(load_and_validate(cfg3, stop_time=1.0))
    m.kernel = False
    rp = m.run()
    assert m.stepping == "python" and rp.ok
    assert rp.data.tobytes() == r3.data[: len(rp.times)].tobytes()  # Python loop = kernel
