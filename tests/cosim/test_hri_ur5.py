"""configs/hri_ur5.toml: the HRI scenario on a UR5 (URDF), on the UR5's native plant and
trajectory controller.

Truth: python-control's ``lqr`` on the nominal outer-loop model of each axis gives the optimal
impedance (M_d, B_d, K_d); the IOIC learns it from data on every axis without falling back to
K0, and the UR5 follows the human's task trajectory.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from cosim.config.validate import load_and_validate
from cosim.engine.master import run

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "hri_ur5.toml"


def test_hri_ur5_learns_the_lqr_impedance_on_every_axis(built_fmus, ur5_fmus, tmp_path):
    import control

    from controllers.ioic import AxisParameters, impedance_from_gain

    data = tomllib.loads(CONFIG.read_text())
    for inst in data["instances"].values():
        fmu = Path(inst["fmu"])
        if fmu.parent.name == "ur5":
            inst["fmu"] = str(ur5_fmus[fmu.stem])  # the UR5's native FMUs
        else:  # the human, the IOIC and the disturbance: their Python FMUs
            inst["fmu"] = str(built_fmus[fmu.stem.removesuffix("Native")])
    data.pop("plots")
    path = tmp_path / "hri_ur5.toml"
    path.write_text(tomli_w.dumps(data))
    result = run(load_and_validate(path))
    assert result.ok, result.error

    def last(name: str) -> float:
        return float(result.data[-1, result.names.index(name)])

    def column(name: str) -> np.ndarray:
        return result.data[:, result.names.index(name)]

    axis = AxisParameters()  # the IOIC's nominal human (the config keeps the defaults)
    A, B = axis.matrices()
    K, _, _ = control.lqr(A, B, axis.Q, np.array([[axis.R]]))
    optimum = [float(np.ravel(v)[0]) for v in impedance_from_gain(K)]
    for i in (1, 2, 3):
        assert last(f"ioic.fallback[{i}]") == 0.0, f"axis {i} fell back to K0"
        learned = [last(f"ioic.{g}[{i}]") for g in ("M_d", "B_d", "K_d")]
        np.testing.assert_allclose(learned, optimum, rtol=0.1, err_msg=f"axis {i}")
    x = np.stack([column(f"plant.x[{i}]") for i in (1, 2, 3)], axis=1)
    x_d = np.stack([column(f"human.x_d[{i}]") for i in (1, 2, 3)], axis=1)
    assert np.abs(x - x_d).max() < 0.05  # the tool follows the human's figure eight (5 cm)
    assert np.ptp(x_d[:, 1]) > 0.05  # which moves
