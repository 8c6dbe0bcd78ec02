"""Every default of the HRI controllers and scenario, once (SI units).

The parameter classes (:class:`controllers.ioic.AxisParameters`, :class:`~controllers.ioic.
IoicParameters`, :class:`~controllers.ioic_data.ExplorationParameters`,
:class:`controllers.ntsm.NtsmParameters`, :class:`controllers.ik.IkParameters`), the scenario
(:mod:`controllers.scenario`), the FMU port start values (:mod:`fmus.ports`,
:mod:`fmus.controller_ports`) and the configs read these values; a test compares the built FMUs'
``modelDescription.xml`` with them. The plant side's values (robot, start posture, human, task
trajectory, disturbance, step, substeps) live in :mod:`plant.defaults`, where the plant FMU reads
them, and are re-exported here: every scenario default is read from this module. Why each value
was chosen: ``docs/hri_scenario.md``. Plain Python numbers only (no other imports), so that the
port declarations can read them cheaply.
"""

from __future__ import annotations

from plant.defaults import (
    DISTURBANCE,
    HUMAN,
    N_AXES,
    PLANT_ROBOT,
    Q0,
    STEP,
    SUBSTEP,
    TRAJECTORY,
    substeps_for_step,
)

__all__ = [
    "COST_Q_DIAG", "COST_R", "DISTURBANCE", "EXPLORATION", "HUMAN", "IK", "IOIC", "K0",
    "K0_IMPEDANCE", "MASS_SCALE", "NTSM", "NTSM_FINE", "NTSM_FINE_STEP", "N_AXES", "PLANT_ROBOT",
    "Q0", "STEP", "STOP_TIME", "SUBSTEP", "TRAJECTORY", "ntsm_for_step", "substeps_for_step",
]

#: Outer-loop cost (eq. 6) on ``X = [e, ė, f]`` and ``u_e = ë``, and the initial impedance.
COST_Q_DIAG = (100.0, 1.0, 0.1)
COST_R = 0.1
K0_IMPEDANCE = (5.0, 50.0, 200.0)  # M_d kg, B_d N·s/m, K_d N/m
#: ``K0 = [K_d/M_d, B_d/M_d, 1/M_d]`` of :data:`K0_IMPEDANCE` (eq. 5).
K0 = (K0_IMPEDANCE[2] / K0_IMPEDANCE[0], K0_IMPEDANCE[1] / K0_IMPEDANCE[0], 1 / K0_IMPEDANCE[0])

#: Learning window, blend and policy-iteration settings of the IOIC.
IOIC = {
    "interval": 0.1,  # s
    "n_intervals": 40,
    "T_s": 1.0,  # s
    "tol": 1e-6,
    "max_iter": 30,
    "iterations_per_step": 30,
    "rank_rtol": 1e-12,
    "residual_tol": 1e-2,
    "cond_warn": 1e8,
}

#: Exploration signal (sum of sinusoids, eq. 8).
EXPLORATION = {"amplitude": 1.0, "band": (0.5, 10.0), "n_tones": 8, "seed": 0}  # m/s², rad/s

#: NTSM gains for a 10 ms step (soft: a one-step Jacobi delay must stay stable).
NTSM = {
    "lambda1": 5.0,  # 1/s
    "lambda2": 1.0,
    "ratio": 0.6,
    "mu": 0.01,  # rad
    "eta": 2.0,  # rad/s²
    "beta": 10.0,  # 1/s
    "delta": 0.1,  # rad/s
    "switching": "sat",
}
#: Steps at or below this [s] use :data:`NTSM_FINE`.
NTSM_FINE_STEP = 0.002
#: NTSM gains for steps of 2 ms and below (tighter tracking).
NTSM_FINE = {**NTSM, "lambda1": 20.0, "lambda2": 4.0, "eta": 5.0, "beta": 40.0, "delta": 0.05}

#: Inverse kinematics (DLS resolved rate).
IK = {"damping": 0.01, "gain": 20.0, "k_null": 1.0, "k_limit": 10.0, "margin": 0.1, "substeps": 2}

#: Scenario: the controller's model error and the stop time (the plant side: plant.defaults).
MASS_SCALE = 0.9
STOP_TIME = 12.0  # s


def ntsm_for_step(step: float) -> dict:
    """The NTSM gains for a communication step [s] (:data:`NTSM` or :data:`NTSM_FINE`).

    Parameters
    ----------
    step : float
        Communication step [s]; at or below :data:`NTSM_FINE_STEP` (2 ms) the fine gains apply.

    Returns
    -------
    dict
        A copy of the gains (keyword arguments of :class:`controllers.ntsm.NtsmParameters`).

    Examples
    --------
    >>> from controllers.defaults import ntsm_for_step
    >>> ntsm_for_step(0.01)["lambda1"], ntsm_for_step(0.001)["lambda1"]
    (5.0, 20.0)
    """
    return dict(NTSM_FINE if step <= NTSM_FINE_STEP else NTSM)
