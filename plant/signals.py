"""The named input and output signals of the physics' step-wise blocks, declared once as data.

A :class:`Signal` is one named float port of a block (:mod:`plant.blocks`): its name, its length
(a fixed count, or :data:`JOINTS` for one value per robot joint), its unit and what it means.
The blocks lay out their input and output arrays from these tables (:func:`port_sizes`) and the
FMU port tables (:mod:`fmus.ports`) turn the same rows into FMI variables, adding only what is
FMI's (causality, variability, start values, dependencies). The tables of the controllers'
blocks use the same type (``controllers.signals``).

Units are FMI unit names (``rad``, ``rad/s``, ``N.m``, ``m``, ``m/s``, ``m/s2``, ``N``, ``1``),
one for the whole signal or a tuple with one per element (a wrench: forces, then moments).
Frames: positions, velocities and wrenches are in the world (robot base) frame; a wrench is
``[fx, fy, fz, mx, my, mz]`` at the tool point.

This module imports nothing but the standard library, so reading the tables costs no CasADi
import.

Examples
--------
>>> from plant.signals import PLANT_INPUTS, PLANT_OUTPUTS, port_sizes
>>> port_sizes(PLANT_INPUTS, 6)
{'tau': 6, 'f_ext': 6, 'tau_d': 6}
>>> [s.name for s in PLANT_OUTPUTS]
['q', 'qd', 'x', 'v']
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "DISTURBANCE_INPUTS",
    "DISTURBANCE_OUTPUTS",
    "HUMAN_INPUTS",
    "HUMAN_OUTPUTS",
    "JOINTS",
    "PLANT_INPUTS",
    "PLANT_OUTPUTS",
    "WRENCH_UNITS",
    "Signal",
    "port_sizes",
]

#: The length of a signal with one value per robot joint (resolved by :meth:`Signal.length`).
JOINTS = "joints"
#: Units of a wrench ``[fx, fy, fz, mx, my, mz]``: forces [N], then moments [N·m].
WRENCH_UNITS = ("N", "N", "N", "N.m", "N.m", "N.m")


@dataclass(frozen=True)
class Signal:
    """One named float port of a step-wise block.

    Parameters
    ----------
    name : str
        Port name, as the block's ``inputs`` / ``outputs`` dicts and the FMU spell it.
    size : int or str
        Number of values (>= 1), or :data:`JOINTS` for one value per robot joint. A signal of
        size 1 is a scalar FMI variable (its plain name, no ``[1]``).
    unit : str or tuple of str
        FMI unit name of every element, or one per element (a tuple of ``size`` names).
    description : str
        What the signal is, with its frame (the FMU's variable description).

    Raises
    ------
    ValueError
        When ``size`` is neither :data:`JOINTS` nor an integer >= 1, or a tuple ``unit`` has
        the wrong length.

    Examples
    --------
    >>> Signal("tau", JOINTS, "N.m", "Joint torques").length(6)
    6
    >>> Signal("x", 3, "m", "Tool position").length(6)
    3
    """

    name: str
    size: int | str
    unit: str | tuple[str, ...]
    description: str

    def __post_init__(self) -> None:
        if self.size != JOINTS and not (isinstance(self.size, int) and self.size >= 1):
            raise ValueError(
                f"signal {self.name!r}: size {self.size!r}, expected an integer >= 1 or "
                f"{JOINTS!r}"
            )
        if isinstance(self.unit, tuple) and (
            self.size == JOINTS or len(self.unit) != self.size
        ):
            raise ValueError(
                f"signal {self.name!r}: {len(self.unit)} units given for size {self.size!r}"
            )

    def length(self, n: int) -> int:
        """Number of values for a robot of ``n`` joints.

        Parameters
        ----------
        n : int
            Joint count of the robot the block serves.

        Returns
        -------
        length : int
            ``n`` for a per-joint signal, else its fixed size.
        """
        return n if self.size == JOINTS else int(self.size)


def port_sizes(signals: tuple[Signal, ...], n: int) -> dict[str, int]:
    """Port name -> number of values, in declaration order (the blocks' array layout).

    Parameters
    ----------
    signals : tuple of Signal
        One block's inputs or outputs.
    n : int
        Joint count of the robot the block serves.

    Returns
    -------
    sizes : dict of str to int
        Lengths by port name, in the order of ``signals``.
    """
    return {s.name: s.length(n) for s in signals}


#: RobotPlant inputs, in the order of the plant's input vector ``u = [tau; f_ext; tau_d]``.
PLANT_INPUTS = (
    Signal("tau", JOINTS, "N.m", "Joint torques commanded"),
    Signal(
        "f_ext",
        6,
        WRENCH_UNITS,
        "External wrench [fx, fy, fz, mx, my, mz] at the tool point, base frame",
    ),
    Signal("tau_d", JOINTS, "N.m", "Joint disturbance torques"),
)
#: RobotPlant outputs: the state ``[q; qd]``, then the tool point's position and velocity.
PLANT_OUTPUTS = (
    Signal("q", JOINTS, "rad", "Joint angles"),
    Signal("qd", JOINTS, "rad/s", "Joint velocities"),
    Signal("x", 3, "m", "Tool-point position (world)"),
    Signal("v", 3, "m/s", "Tool-point linear velocity (world)"),
)

#: Human inputs: where the hand is (the robot's tool point).
HUMAN_INPUTS = (Signal("x", 3, "m", "End-effector position (world)"),)
#: Human outputs: the hand's force and the task trajectory the human follows.
HUMAN_OUTPUTS = (
    Signal("f", 3, "N", "Force the human applies on the end effector (world)"),
    Signal("x_d", 3, "m", "Task trajectory position"),
    Signal("v_d", 3, "m/s", "Task trajectory velocity"),
    Signal("a_d", 3, "m/s2", "Task trajectory acceleration"),
)

#: JointDisturbance has no inputs (a signal source).
DISTURBANCE_INPUTS: tuple[Signal, ...] = ()
#: JointDisturbance output: the torque held over the next step.
DISTURBANCE_OUTPUTS = (
    Signal("tau_d", JOINTS, "N.m", "Disturbance torque at the end of the step"),
)
