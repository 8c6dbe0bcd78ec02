"""One source of defaults: the built FMUs, the parameter classes and the configs read
controllers.defaults.

The FMU side is read from the real artefacts (``modelDescription.xml`` inside the built FMUs, via
fmpy), not from the port tables the build used, so a build that drops or rewrites a start value
is caught as well as a literal that drifted.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from controllers import defaults
from controllers.ik import IkParameters
from controllers.ioic import AxisParameters, IoicParameters
from controllers.ioic_data import ExplorationParameters
from controllers.ntsm import NtsmParameters
from controllers.scenario import default_scenario

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def starts(fmu: Path) -> dict[str, list]:
    """Port name -> start values (vectors gathered from ``name[1]..name[k]``)."""
    md = read_model_description(str(fmu))
    out: dict[str, list] = {}
    for v in md.modelVariables:
        if v.causality != "parameter":
            continue
        name, _, index = v.name.partition("[")
        value = v.start
        if v.type == "Real":
            value = float(value)
        elif v.type == "Integer":
            value = int(value)
        out.setdefault(name, []).append((int(index[:-1]) if index else 0, value))
    return {k: [x for _, x in sorted(vals)] for k, vals in out.items()}


@pytest.mark.fmu
def test_built_fmu_start_values_are_the_defaults(built_fmus):
    d = defaults
    ioic = starts(built_fmus["ImpedanceController"])
    assert ioic["K_h"] == [d.HUMAN["K_h"]] * 3
    assert ioic["K_f"] == [d.HUMAN["K_f"]] * 3
    assert ioic["K_c"] == [d.HUMAN["K_c"]] * 3
    assert ioic["Q"] == list(d.COST_Q_DIAG) * 3
    assert ioic["R"] == [d.COST_R] * 3
    assert ioic["K0"] == list(d.K0) * 3
    for key, value in d.IOIC.items():
        assert ioic[key] == [value], key
    assert ioic["exploration_amplitude"] == [d.EXPLORATION["amplitude"]] * 3
    assert (ioic["band_min"], ioic["band_max"]) == ([d.EXPLORATION["band"][0]],
                                                     [d.EXPLORATION["band"][1]])
    assert ioic["n_tones"] == [d.EXPLORATION["n_tones"]]
    assert ioic["seed"] == [d.EXPLORATION["seed"]]

    traj = starts(built_fmus["TrajectoryController"])
    for key in ("lambda1", "lambda2", "eta", "beta", "delta"):
        assert traj[key] == [d.NTSM[key]] * 6, key
    assert (traj["ratio"], traj["mu"], traj["switching"]) == (
        [d.NTSM["ratio"]], [d.NTSM["mu"]], [d.NTSM["switching"]]
    )
    for key in ("damping", "gain", "k_null", "k_limit", "margin", "substeps"):
        assert traj[f"ik_{key}"] == [d.IK[key]], key
    assert traj["mass_scale"] == [d.MASS_SCALE] and traj["q0"] == list(d.Q0)

    human = starts(built_fmus["Human"])
    for key in ("K_h", "K_f", "K_c"):
        assert human[key] == [d.HUMAN[key]] * 3
    for key in ("amplitude", "period", "ramp"):
        assert human[key] == [d.TRAJECTORY[key]], key
    assert human["substeps"] == [d.substeps_for_step(d.STEP)]

    dist = starts(built_fmus["JointDisturbance"])
    assert dist["amplitude"] == list(d.DISTURBANCE["amplitude"])
    # the build writes 16 significant digits
    assert dist["omega"] == pytest.approx([2 * math.pi * f for f in d.DISTURBANCE["frequency"]],
                                          rel=1e-15)
    assert dist["seed"] == [d.DISTURBANCE["seed"]]
    plant = starts(built_fmus["RobotPlant"])
    assert plant["q0"] == list(d.Q0) and plant["robot"] == [d.PLANT_ROBOT]


def test_parameter_classes_and_scenario_read_the_defaults():
    d = defaults
    ax, io, ex = AxisParameters(), IoicParameters(), ExplorationParameters()
    assert (ax.K_h, ax.K_f, ax.K_c, ax.R) == (d.HUMAN["K_h"], d.HUMAN["K_f"], d.HUMAN["K_c"],
                                              d.COST_R)
    np.testing.assert_array_equal(np.diag(ax.Q), d.COST_Q_DIAG)
    np.testing.assert_array_equal(ax.K0, d.K0)
    assert io.n_axes == d.N_AXES
    for key, value in d.IOIC.items():
        assert getattr(io, key) == value, key
    assert (ex.amplitude, ex.band, ex.n_tones, ex.seed) == tuple(d.EXPLORATION.values())
    nt, ik = NtsmParameters(6), IkParameters()
    for key in ("lambda1", "lambda2", "eta", "beta", "delta"):
        np.testing.assert_array_equal(getattr(nt, key), d.NTSM[key])
    for key, value in d.IK.items():
        assert getattr(ik, key) == value, key
    fine = default_scenario(0.001).ntsm
    for key in ("lambda1", "lambda2", "eta", "beta", "delta"):
        np.testing.assert_array_equal(getattr(fine, key), d.NTSM_FINE[key])
    sc = default_scenario()
    np.testing.assert_array_equal(sc.q0, d.Q0)
    assert sc.step == d.STEP and sc.plant_substeps == 4
    assert default_scenario(0.001).plant_substeps == 1


def test_configs_set_only_what_the_step_changes():
    """hri_kr5.toml leaves every controller default to the FMUs; the 1 ms config sets exactly
    the fine NTSM set and one RK4 substep."""
    cfg = tomllib.loads((CONFIGS / "hri_kr5.toml").read_text())
    # besides the two parameters, only the unconnected torque inputs, held at zero
    assert set(cfg["instances"]["ntsm"].get("parameters", {})) == {
        "robot", "mass_scale", "f_ext[4..6]"}
    assert cfg["instances"]["ntsm"]["parameters"]["f_ext[4..6]"] == [0.0, 0.0, 0.0]
    assert "parameters" not in cfg["instances"]["ioic"]
    fine = tomllib.loads((CONFIGS / "hri_kr5_1ms.toml").read_text())
    p = fine["instances"]["ntsm"]["parameters"]
    for key in ("lambda1", "lambda2", "eta", "beta", "delta"):
        assert p[key] == [defaults.NTSM_FINE[key]] * 6, key
    assert fine["instances"]["human"]["parameters"]["substeps"] == defaults.substeps_for_step(
        fine["simulation"]["step"]
    )
    assert fine["instances"]["plant"]["parameters"]["substeps"] == 1
