"""How close our chain equations come to Pinocchio on URDF robots (prints figures; not a test).

For the UR5 and the Panda (tip ``panda_hand``, fingers locked) of ``example-robot-data`` and
``tests/plant/data/slide_arm.urdf`` (tip ``tool``), at 20 random states, the largest difference
of ours from Pinocchio's, relative to the size of each quantity (at least 1): tip pose, its
Jacobian (Pinocchio's LOCAL_WORLD_ALIGNED), M (CRBA), inverse dynamics (RNEA) and forward
dynamics (ABA); joint friction set to zero (Pinocchio has none). The tests assert 1e-10.

    .venv/bin/python bench/bench_pinocchio_agreement.py
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from plant.catalog import load_robot
from plant.dynamics import dynamics_functions
from plant.kinematics import fk_function, jacobian_function

ROOT = Path(__file__).resolve().parents[1]


def example_robot_urdf(relative: str) -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}"))


def pinocchio_twin(path: Path, robot):
    """Pinocchio's model of the URDF with the joints off our chain locked at zero."""
    full = pin.buildModelFromUrdf(str(path))
    lock = [full.getJointId(nm) for nm in full.names[1:] if nm not in robot.joint_names]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    joints = [model.joints[model.getJointId(nm)] for nm in robot.joint_names]
    return model, joints


def relative(ours, theirs) -> float:
    theirs = np.asarray(theirs, dtype=float)
    ours = np.asarray(ours, dtype=float).reshape(theirs.shape)
    return float(np.abs(ours - theirs).max() / max(1.0, np.abs(theirs).max()))


def main() -> None:
    cases = {
        "UR5": (example_robot_urdf("ur_description/urdf/ur5_robot.urdf"), "tool0"),
        "Panda": (example_robot_urdf("panda_description/urdf/panda.urdf"), "panda_hand"),
        "slide_arm": (ROOT / "tests" / "plant" / "data" / "slide_arm.urdf", "tool"),
    }
    keys = ("pose", "jacobian", "M", "rnea", "aba")
    print("largest difference from Pinocchio at 20 random states, relative to max(1, |value|)")
    print(f"{'robot':10s}" + "".join(f"{k:>10s}" for k in keys))
    for label, (path, tip) in cases.items():
        robot = load_robot(path, tip=tip)
        robot = replace(robot, viscous=np.zeros(robot.n), coulomb=np.zeros(robot.n))
        model, joints = pinocchio_twin(path, robot)
        data = model.createData()
        dyn, p = dynamics_functions(robot), robot.dynamic_parameters()
        p_kin = robot.kinematic_parameters()
        order = [j.idx_v for j in joints]

        def pin_q(q, joints=joints, model=model):
            out = pin.neutral(model)
            for j, value in zip(joints, q, strict=True):
                cos_sin = [np.cos(value), np.sin(value)]
                out[j.idx_q : j.idx_q + j.nq] = cos_sin if j.nq == 2 else value
            return out

        def pin_v(v, order=order, model=model):
            out = np.zeros(model.nv)
            out[order] = v
            return out

        frame = model.getFrameId(tip)
        worst = dict.fromkeys(keys, 0.0)
        rng = np.random.default_rng(11)
        for q in robot.random_configurations(20, rng, margin=0.01):
            v, a, tau = (rng.uniform(-s, s, robot.n) for s in (2.0, 3.0, 20.0))
            qp, vp, ap = pin_q(q), pin_v(v), pin_v(a)
            pin.framesForwardKinematics(model, data, qp)
            placement = data.oMf[frame]
            T = np.array(fk_function(robot)(q, p_kin))
            found = {
                "pose": relative(T[:3, :], np.hstack([placement.rotation,
                                                       placement.translation[:, None]])),
                "jacobian": relative(jacobian_function(robot)(q, p_kin), pin.computeFrameJacobian(
                    model, data, qp, frame, pin.LOCAL_WORLD_ALIGNED)[:, order]),
            }
            M = pin.crba(model, data, qp)
            M = np.triu(M) + np.triu(M, 1).T
            found["M"] = relative(dyn.mass_matrix(q, p), M[np.ix_(order, order)])
            found["rnea"] = relative(dyn.inverse_dynamics(q, v, a, p),
                                     pin.rnea(model, data, qp, vp, ap)[order])
            qdd = dyn.forward_dynamics(q, v, tau, np.zeros(6), np.zeros(robot.n), p)
            found["aba"] = relative(qdd, pin.aba(model, data, qp, vp, pin_v(tau))[order])
            worst = {k: max(worst[k], found[k]) for k in keys}
        print(f"{label:10s}" + "".join(f"{worst[k]:10.1e}" for k in keys))


if __name__ == "__main__":
    main()
