"""The master on the project's own FMUs (``make fmus`` -> build/fmus), when they are built."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.master import run
from cosim.validate import load_and_validate
from tests.cosim.conftest import write

BUILD = Path(__file__).resolve().parents[2] / "build" / "fmus"
NEEDED = ("RobotPlant.fmu", "Human.fmu")

pytestmark = [
    pytest.mark.fmu,
    pytest.mark.skipif(
        not all((BUILD / f).is_file() for f in NEEDED),
        reason="needs build/fmus/RobotPlant.fmu and Human.fmu (make fmus)",
    ),
]


def test_plant_and_human_connect_without_unit_warnings_and_run(tmp_path):
    cfg = write(
        tmp_path / "ph.toml",
        f"""
connections = ["plant.x -> human.x", "human.f -> plant.f_ext[1..3]"]
[simulation]
stop = 0.02
step = 0.001
[instances.plant]
fmu = "{BUILD / "RobotPlant.fmu"}"
[instances.human]
fmu = "{BUILD / "Human.fmu"}"
[outputs]
variables = ["plant.q", "plant.x", "human.f", "human.x", "plant.f_ext"]
""",
    )
    system = load_and_validate(cfg)
    assert not [w for w in system.warnings if "unit mismatch" in w.message]
    assert not system.graph.loops  # plant and human outputs come from their states
    r = run(system)
    assert r.ok, r.error
    assert r.times[-1] == 0.02 and len(r.times) == 21
    assert np.all(np.isfinite(r.data))

    def cols(name, idx):
        return r.data[:, [r.names.index(f"{name}[{i}]") for i in idx]]

    # values cross the connections exactly, at every communication point
    assert np.array_equal(cols("human.x", (1, 2, 3)), cols("plant.x", (1, 2, 3)))
    assert np.array_equal(cols("plant.f_ext", (1, 2, 3)), cols("human.f", (1, 2, 3)))
    assert np.array_equal(cols("plant.f_ext", (4, 5, 6)), np.zeros((21, 3)))
