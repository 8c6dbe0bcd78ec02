"""The named input and output signals of the controllers' step-wise blocks, declared once.

The same :class:`plant.signals.Signal` rows as the physics' blocks: the impedance controller
(:class:`controllers.components.ImpedanceComponent`) and the trajectory controller
(:class:`controllers.trajectory.TrajectoryController`) lay out their arrays from them, and
:mod:`fmus.ports` builds the FMUs' input and output variables from them. Standard library and
:mod:`plant.signals` only, so reading the tables costs no CasADi import.

Examples
--------
>>> from controllers.signals import TRAJECTORY_INPUTS
>>> from plant.signals import port_sizes
>>> port_sizes(TRAJECTORY_INPUTS, 6)
{'q': 6, 'qd': 6, 'x_r': 3, 'v_r': 3, 'a_r': 3, 'f_ext': 6}
"""

from __future__ import annotations

from plant.signals import JOINTS, WRENCH_UNITS, Signal

__all__ = ["IMPEDANCE_INPUTS", "IMPEDANCE_OUTPUTS", "TRAJECTORY_INPUTS", "TRAJECTORY_OUTPUTS"]

#: ImpedanceController inputs: the robot's tool point, the human's force and task trajectory.
IMPEDANCE_INPUTS = (
    Signal("x", 3, "m", "Tool position"),
    Signal("v", 3, "m/s", "Tool velocity"),
    Signal("f", 3, "N", "Human force"),
    Signal("x_d", 3, "m", "Task trajectory position"),
    Signal("v_d", 3, "m/s", "Task trajectory velocity"),
    Signal("a_d", 3, "m/s2", "Task trajectory acceleration"),
)
#: ImpedanceController outputs: the Cartesian reference, the impedance in use, phase, fallback.
IMPEDANCE_OUTPUTS = (
    Signal("x_r", 3, "m", "Cartesian reference position for the robot"),
    Signal("v_r", 3, "m/s", "Cartesian reference velocity"),
    Signal("a_r", 3, "m/s2", "Cartesian reference acceleration"),
    Signal("M_d", 3, "kg", "Impedance mass in use"),
    Signal("B_d", 3, "N.s/m", "Impedance damping in use"),
    Signal("K_d", 3, "N/m", "Impedance stiffness in use"),
    Signal("phase", 1, "1", "IOIC phase: 0 learning, 1 iterating, 2 blending, 3 converged"),
    Signal(
        "fallback",
        3,
        "1",
        "1 on an axis where learning failed and the initial gain K0 is kept (reason in the "
        "FMI log at warning level), else 0",
    ),
)

#: TrajectoryController inputs, in the order of the arguments of its step function.
TRAJECTORY_INPUTS = (
    Signal("q", JOINTS, "rad", "Measured joint angles"),
    Signal("qd", JOINTS, "rad/s", "Measured joint velocities"),
    Signal("x_r", 3, "m", "Cartesian reference position"),
    Signal("v_r", 3, "m/s", "Cartesian reference velocity"),
    Signal("a_r", 3, "m/s2", "Cartesian reference acceleration"),
    Signal("f_ext", 6, WRENCH_UNITS, "Measured external wrench at the tool (world)"),
)
#: TrajectoryController outputs, in the order of the first results of its step function.
TRAJECTORY_OUTPUTS = (
    Signal("tau", JOINTS, "N.m", "Joint torque command"),
    Signal("q_r", JOINTS, "rad", "Joint reference from the IK"),
    Signal("e", JOINTS, "rad", "Joint tracking error q - q_r"),
)
