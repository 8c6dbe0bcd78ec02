"""fmus.ports and fmus.controller_ports: the FMU inputs and outputs are the blocks' own signals,
the scenario's start position is forward kinematics, and importing the tables costs no CasADi
import. Truth: the blocks' arrays, the POE forward kinematics (another formula for the same
robot), the scenario."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from controllers import defaults
from controllers.scenario import default_scenario
from controllers.signals import TRAJECTORY_INPUTS
from fmus import controller_ports, ports
from fmus.controller_ports import TRAJECTORY
from fmus.ports import DISTURBANCE, ROBOT_PLANT, signal_ports
from plant.blocks import DisturbanceComponent, HumanComponent, PlantComponent
from plant.catalog import load_robot
from plant.kinematics import dh_to_poe, poe_fk_function
from plant.signals import JOINTS, Signal


def test_scenario_x0_is_the_tool_position_at_q0_by_poe_kinematics():
    robot = load_robot(defaults.PLANT_ROBOT)
    twists, home = dh_to_poe(robot)
    T = np.array(poe_fk_function(robot.n)(defaults.Q0, twists.ravel(), home.flatten(order="F")))
    np.testing.assert_allclose(ports.SCENARIO_X0, T[:3, 3], rtol=0, atol=1e-12)
    # the scenario centres its trajectory there, and both FMUs start from it
    assert tuple(default_scenario().trajectory.center) == ports.SCENARIO_X0
    assert ports.HUMAN.port("center").start == ports.SCENARIO_X0
    assert controller_ports.IMPEDANCE.port("x0").start == ports.SCENARIO_X0
    # the value the FMUs have always been built with (bit for bit)
    assert ports.SCENARIO_X0 == (0.7046643914627151, -0.008091383038611849, 0.3276545929806066)


def test_importing_the_port_tables_imports_no_casadi():
    code = (
        "import sys, fmus.ports as p, fmus.controller_ports as c; "
        "assert 'casadi' not in sys.modules, 'casadi at import'; "
        "p.HUMAN; assert 'casadi' in sys.modules; "
        "print(c.SPECS['Human'] is p.HUMAN, c.SPECS['ImpedanceController'] is c.IMPEDANCE, "
        "list(c.SPECS), sorted(p.PLANT_SIDE_SPECS))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == (
        "True True ['Human', 'RobotPlant', 'ImpedanceController', 'TrajectoryController', "
        "'JointDisturbance'] ['Human', 'JointDisturbance', 'RobotPlant']"
    )
    for module in (ports, controller_ports):
        with pytest.raises(AttributeError, match="has no attribute 'NOPE'"):
            module.NOPE  # noqa: B018


def test_the_plant_side_port_tables_import_no_controllers():
    code = (
        "import sys, fmus.ports as p; p.HUMAN, p.PLANT_SIDE_SPECS; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'controllers'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _check(spec, block, extra_outputs=()):
    for causality, arrays in (("input", block.inputs), ("output", block.outputs)):
        fmu = {p.name: p.length for p in spec.by_causality(causality)}
        for name in extra_outputs if causality == "output" else ():
            fmu.pop(name)
        assert fmu == {k: v.size for k, v in arrays.items()}, (spec.name, causality)
        assert list(fmu) == list(arrays), (spec.name, causality)  # same order: one copy


def test_fmu_ports_are_the_block_ports_in_the_same_order():
    sc = default_scenario()
    plant = PlantComponent(sc.plant_robot, sc.q0)
    _check(ROBOT_PLANT, plant, extra_outputs=("R_ee",))
    _check(ports.HUMAN, HumanComponent(0.2, 1.0, 500.0, sc.trajectory))
    _check(DISTURBANCE, DisturbanceComponent(sc.disturbance, sc.plant_robot.n))
    from controllers.components import ImpedanceComponent
    from controllers.trajectory import TrajectoryController

    _check(controller_ports.IMPEDANCE, ImpedanceComponent(sc.ioic, plant.outputs["x"]))
    _check(TRAJECTORY, TrajectoryController(sc.controller_robot, sc.ntsm, sc.ik, q0=sc.q0))


def test_signal_ports_carry_the_signal_and_add_only_fmi():
    rows = signal_ports(TRAJECTORY_INPUTS, "input", 6)
    f_ext = rows[-1]
    assert (f_ext.name, f_ext.size, f_ext.causality, f_ext.variability) == (
        "f_ext", 6, "input", "continuous",
    )
    assert f_ext.units() == ["N", "N", "N", "N.m", "N.m", "N.m"]
    assert f_ext.start == (0.0,) * 6
    phase = controller_ports.IMPEDANCE.port("phase")
    assert (phase.size, phase.variability, phase.start) == (None, "discrete", None)
    assert phase.scalar_names() == ["phase"]  # a signal of size 1 is a scalar variable
    tau = TRAJECTORY.port("tau")
    assert (tau.length, tau.init_depends_on) == (6, ("robot", "mass_scale", "q0"))


def test_bad_signals_and_signal_ports_are_refused():
    with pytest.raises(ValueError, match="size 0, expected an integer >= 1 or 'joints'"):
        Signal("x", 0, "m", "bad")
    with pytest.raises(ValueError, match="2 units given for size 3"):
        Signal("x", 3, ("m", "m"), "bad")
    with pytest.raises(ValueError, match="2 units given for size 'joints'"):
        Signal("x", JOINTS, ("m", "m"), "bad")
    with pytest.raises(ValueError, match="'nope' is none of the signals"):
        signal_ports(TRAJECTORY_INPUTS, "output", 6, init={"nope": ("q0",)})
    with pytest.raises(ValueError, match="causality 'parameter'"):
        signal_ports(TRAJECTORY_INPUTS, "parameter", 6)
