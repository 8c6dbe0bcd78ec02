"""TrajectoryController FMU: :class:`controllers.trajectory.TrajectoryController` — inverse
kinematics (:mod:`controllers.ik`) and the NTSM law (:mod:`controllers.ntsm`) in one CasADi step.

IK is part of this FMU, not an FMU of its own: the IK integrates its joint reference ``q_r`` in
lock-step with the NTSM that differentiates it (``qd_r``, ``qdd_r`` come from the same call),
so splitting them would put a communication delay and a zero-order hold inside one control law.

Ports: :data:`fmus.ports.TRAJECTORY` (docs/architecture.md, "The HRI scenario"). The
controller's robot model is ``robot`` with masses and inertias scaled by ``mass_scale``
(:func:`controllers.scenario.perturbed_dynamics`). Commands are computed from the ``t_k``
samples, held, and output at ``t_k + h`` (no direct feedthrough). State: the IK joint state and
the sliding variable (``TrajectoryController.get_state``).
"""

from __future__ import annotations

from pythonfmu.default_experiment import DefaultExperiment

from fmus.component_shell import ComponentShell
from fmus.ports import PLANT_JOINTS, TRAJECTORY

#: Packages of the project this FMU imports (bundled in its resources by the build).
PACKAGES = ("plant", "controllers", "fmus")
#: Not pre-built: controllers.trajectory builds its step function itself (see docs/fmus/README.md).
FUNCTIONS: dict = {}


class TrajectoryController(ComponentShell):
    """FMU shell of IK + NTSM."""

    spec = TRAJECTORY
    default_experiment = DefaultExperiment(start_time=0.0, step_size=0.01)

    def make_component(self):
        from controllers.ik import IkParameters
        from controllers.ntsm import NtsmParameters
        from controllers.scenario import perturbed_dynamics
        from controllers.trajectory import TrajectoryController as Controller
        from plant.catalog import load_robot

        v = self.values
        name = v["robot"][0]
        try:
            robot = load_robot(name)
        except Exception as exc:
            raise ValueError(f"robot = {name!r}: {exc}") from None
        if robot.n != PLANT_JOINTS:
            raise ValueError(f"robot = {name!r} has {robot.n} joints; this FMU has {PLANT_JOINTS}")
        scale = float(v["mass_scale"][0])
        if scale != 1.0:
            try:
                robot = perturbed_dynamics(robot, scale)
            except ValueError as exc:
                raise ValueError(f"mass_scale = {scale!r}: {exc}") from None
        ntsm = NtsmParameters(
            PLANT_JOINTS,
            lambda1=v["lambda1"].copy(),
            lambda2=v["lambda2"].copy(),
            ratio=float(v["ratio"][0]),
            mu=float(v["mu"][0]),
            eta=v["eta"].copy(),
            beta=v["beta"].copy(),
            delta=v["delta"].copy(),
            switching=v["switching"][0],
        )
        ik = IkParameters(
            damping=float(v["ik_damping"][0]),
            gain=float(v["ik_gain"][0]),
            k_null=float(v["ik_k_null"][0]),
            k_limit=float(v["ik_k_limit"][0]),
            margin=float(v["ik_margin"][0]),
            q_rest=v["ik_q_rest"].copy(),
            substeps=int(v["ik_substeps"][0]),
        )
        return Controller(robot, ntsm, ik, q0=v["q0"].copy())
