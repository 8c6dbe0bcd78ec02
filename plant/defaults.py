"""The defaults of the HRI scenario's plant side, once (SI units): robot, start posture, human,
task trajectory, disturbance, step and RK4 substeps.

The plant, human and disturbance models and their FMU ports (:mod:`fmus.ports`) read these
values; :mod:`controllers.defaults` re-exports them next to the controllers' own defaults, so
users read every scenario default from there. Why each value was chosen:
``docs/hri_scenario.md``. Plain Python numbers only (no imports), so that the port declarations
can read them cheaply and the plant FMU carries no controller code.
"""

from __future__ import annotations

#: Task axes of the outer loop (x, y, z).
N_AXES = 3

#: Nominal human arm of each axis (eq. 2): ``K_h ḟ + K_f f = K_c (x_d − x)``.
HUMAN = {"K_h": 0.2, "K_f": 1.0, "K_c": 500.0}  # s, 1, N/m

#: Scenario: plant robot, start posture, task trajectory, disturbance, step.
PLANT_ROBOT = "kr5_arc_true"
Q0 = (0.0, -1.0, 1.0, 0.0, 1.0, 0.0)  # rad
TRAJECTORY = {"amplitude": 0.05, "period": 8.0, "ramp": 1.0}  # m, s, s
DISTURBANCE = {
    "amplitude": (3.0, 3.0, 1.5, 0.2, 0.2, 0.05),  # N·m
    "frequency": (1.1, 2.7),  # Hz (ω = 2π f)
    "seed": 2,
}
STEP = 0.01  # s, the paper's
SUBSTEP = 0.0025  # s, RK4 substep length of the plant and the human (at least one per step)


def substeps_for_step(step: float) -> int:
    """RK4 substeps of the plant and the human for a communication step [s].

    Parameters
    ----------
    step : float
        Communication step [s].

    Returns
    -------
    int
        ``step / SUBSTEP`` rounded, at least 1: substeps of about :data:`SUBSTEP` (2.5 ms).

    Examples
    --------
    >>> from plant.defaults import substeps_for_step
    >>> substeps_for_step(0.01), substeps_for_step(0.001)
    (4, 1)
    """
    return max(1, int(round(step / SUBSTEP)))
