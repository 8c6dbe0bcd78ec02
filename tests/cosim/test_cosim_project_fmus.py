"""The master on the project's own FMUs (``make fmus`` -> build/fmus), when they are built."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.config.validate import load_and_validate
from cosim.engine.master import run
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


def test_an_input_file_drives_vector_elements_with_and_without_units(tmp_path):
    # the header of docs/config.md: vector elements, with a unit after a space or without one
    write(
        tmp_path / "u.csv",
        "time [s],plant.f_ext[1] [N],plant.tau_d[1],plant.tau_d[2] [N.m]\n"
        "0.0,1.5,0.25,-0.5\n"
        "0.01,3.0,0.75,0.5\n",
    )
    cfg = write(
        tmp_path / "u.toml",
        f"""
[simulation]
stop = 0.02
step = 0.005
[instances.plant]
fmu = "{BUILD / "RobotPlant.fmu"}"
[[inputs]]
file = "u.csv"
[outputs]
variables = ["plant.f_ext[1]", "plant.tau_d[1..2]"]
""",
    )
    system = load_and_validate(cfg)
    r = run(system)
    assert r.ok, r.error
    # held: the first row's values until 0.01 s, the second row's from then on
    first = [1.5, 0.25, -0.5]
    second = [3.0, 0.75, 0.5]
    expected = np.array([first, first, second, second, second])
    names = ["plant.f_ext[1]", "plant.tau_d[1]", "plant.tau_d[2]"]
    got = r.data[:, [r.names.index(n) for n in names]]
    assert np.array_equal(got, expected)


def test_an_input_file_unit_glued_to_an_element_is_named_in_the_error(tmp_path):
    write(tmp_path / "u.csv", "time [s],plant.tau_d[1][N.m]\n0.0,1.0\n")
    cfg = write(
        tmp_path / "u.toml",
        f"""
[simulation]
stop = 0.01
step = 0.005
[instances.plant]
fmu = "{BUILD / "RobotPlant.fmu"}"
[[inputs]]
file = "u.csv"
""",
    )
    from cosim.common.problems import ConfigError

    with pytest.raises(ConfigError, match=r"'plant\.tau_d\[1\] \[N\.m\]'"):
        load_and_validate(cfg)


def test_a_robot_file_in_a_config_is_relative_to_the_config_file(tmp_path, monkeypatch):
    # the catalog's true KR5 copied next to the config, under another name
    catalog = Path(__file__).resolve().parents[2] / "plant" / "robots" / "kr5_arc_true.toml"
    folder = tmp_path / "study"
    (folder / "robots").mkdir(parents=True)
    (folder / "robots" / "my_kr5.toml").write_bytes(catalog.read_bytes())
    body = f"""
[simulation]
stop = 0.02
step = 0.01
[instances.plant]
fmu = "{BUILD / "RobotPlant.fmu"}"
[instances.plant.parameters]
robot = "{{robot}}"
tau = [0.0, 20.0, 10.0, 0.0, 1.0, 0.0]
[outputs]
variables = ["plant.q", "plant.x"]
"""
    by_file = write(folder / "by_file.toml", body.format(robot="robots/my_kr5.toml"))
    by_name = write(folder / "by_name.toml", body.format(robot="kr5_arc_true"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # not the config's folder
    system = load_and_validate(by_file)
    assert system.config.instances["plant"].parameters["robot"] == str(
        folder / "robots" / "my_kr5.toml"
    )
    got, expected = run(system), run(load_and_validate(by_name))
    assert got.ok, got.error
    assert np.array_equal(got.data, expected.data)  # the same robot, so the same motion
    assert not np.array_equal(got.data[-1], got.data[0])


@pytest.mark.parametrize("name", ["hri_kr5.toml", "hri_kr5_nominal.toml", "hri_kr5_1ms.toml"])
def test_the_hri_configs_validate_without_warnings(name):
    needed = ("Human", "ImpedanceController", "TrajectoryController", "JointDisturbance")
    if not all((BUILD / f"{n}.fmu").is_file() for n in needed):
        pytest.skip("needs make fmus")
    system = load_and_validate(Path(__file__).resolve().parents[2] / "configs" / name)
    assert [str(w) for w in system.warnings] == []
