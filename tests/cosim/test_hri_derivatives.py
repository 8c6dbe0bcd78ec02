"""The HRI scenario at 10 ms with input derivatives (configs/hri_kr5_native.toml, all native).

With ``input_derivatives = "auto"`` the plant's tool velocity travels with its position to the
human, which then perceives the error of each instant instead of holding it over the step (a
perception delay of h/2). Truth: python-control's ``lqr`` on each axis' nominal outer-loop
model gives the continuous optimal gain K*; the IOIC learns it within 0.5 % on every axis, in
Jacobi and Gauss-Seidel (with values held it is 2.3 % off, the optimum of the delayed loop), and
the learned impedance is within 1 % of the same scenario's at a 1 ms step.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from cosim.config.validate import load_and_validate
from cosim.engine.master import run

pytestmark = pytest.mark.fmu

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "hri_kr5_native.toml"


def _run(step: float, derivatives: str, algorithm: str, config: Path):
    sets = ["plant.substeps=1", "human.substeps=1"] if step < 0.0025 else []
    system = load_and_validate(config, step=step, sets=sets)
    system.config.simulation.input_derivatives = derivatives
    system.config.simulation.algorithm = algorithm
    result = run(system)
    assert result.ok, result.error
    return result


def _impedance(result) -> np.ndarray:
    """(3 axes, [M_d, B_d, K_d]) at the end of the run."""
    return np.array([[result.column(f"ioic.{n}[{i}]")[-1] for n in ("M_d", "B_d", "K_d")]
                     for i in (1, 2, 3)])


@pytest.fixture(scope="module")
def native_config(tmp_path_factory) -> Path:
    """configs/hri_kr5_native.toml on up-to-date native FMUs (those of ``make fmus`` when
    current), without its plots."""
    from tests.fmus.test_native import native_fmus

    fmus = {p.stem: p for p in native_fmus().values()}
    data = tomllib.loads(CONFIG.read_text())
    for inst in data["instances"].values():
        inst["fmu"] = str(fmus[Path(inst["fmu"]).stem])
    data.pop("plots")
    path = tmp_path_factory.mktemp("hri_derivatives") / CONFIG.name
    path.write_text(tomli_w.dumps(data))
    return path


@pytest.fixture(scope="module")
def optimal_gain():
    import control

    from controllers.ioic import AxisParameters

    axis = AxisParameters()  # the config keeps the IOIC's nominal human and cost
    A, B = axis.matrices()
    K, _, _ = control.lqr(A, B, axis.Q, np.array([[axis.R]]))
    return np.ravel(K)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_10ms_learning_reaches_the_continuous_optimum_on_every_axis(
        algorithm, native_config, optimal_gain):
    result = _run(0.01, "auto", algorithm, native_config)
    for i, (M, B, K) in enumerate(_impedance(result), start=1):
        assert result.column(f"ioic.fallback[{i}]")[-1] == 0.0, f"axis {i} fell back to K0"
        gain = np.array([K, B, 1.0]) / M
        error = np.linalg.norm(gain - optimal_gain) / np.linalg.norm(optimal_gain)
        assert error < 0.005, f"axis {i}: {error:.3%} from K*"


def test_with_values_held_the_10ms_gain_is_that_of_the_delayed_loop(native_config, optimal_gain):
    """The contrast: held values give the optimum of a loop with the human h/2 late (2.3 %)."""
    M, B, K = _impedance(_run(0.01, "off", "jacobi", native_config))[0]
    gain = np.array([K, B, 1.0]) / M
    assert np.linalg.norm(gain - optimal_gain) / np.linalg.norm(optimal_gain) > 0.015


def test_10ms_learned_impedance_is_that_of_the_1ms_run(native_config):
    fine = _impedance(_run(0.001, "auto", "jacobi", native_config))
    for algorithm in ("jacobi", "gauss-seidel"):
        coarse = _impedance(_run(0.01, "auto", algorithm, native_config))
        np.testing.assert_allclose(coarse, fine, rtol=0.01, err_msg=algorithm)
