"""Write ``catalog_reference.json``: kinematics and dynamics of the catalog robots at fixed states.

The reference that ``tests/plant/test_plant_chain_reference.py`` checks the chain equations
against. It was made by the DH-only recursion the catalog robots used before the general
chain (the plant package of version 0.1.0), run from a checkout of it::

    PYTHONPATH=<that checkout> python tests/plant/data/make_catalog_reference.py OUT.json

Each robot gets three states drawn from ``numpy.random.default_rng(2026)`` within its limits.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from plant.catalog import load_robot, robot_names
from plant.dynamics import dynamics_functions
from plant.kinematics import dh_to_poe, fk_function, jacobian_function, poe_fk_function
from plant.plant_model import input_size, plant_step_function


def as_list(x) -> list:
    return np.asarray(x, dtype=float).tolist()


def main(out: Path) -> None:
    rng = np.random.default_rng(2026)
    data = {}
    for name in robot_names():
        robot = load_robot(name)
        n = robot.n
        entry = {"states": []}
        p_kin = robot.kinematic_parameters()
        twists, home = dh_to_poe(robot)
        entry["twists"], entry["home"] = as_list(twists), as_list(home)
        for q in robot.random_configurations(3, rng, margin=0.05):
            state = {"q": as_list(q)}
            state["fk"] = as_list(fk_function(n)(q, p_kin))
            state["jacobian"] = as_list(jacobian_function(n)(q, p_kin))
            state["poe_fk"] = as_list(poe_fk_function(n)(q, twists.ravel(), home.flatten("F")))
            if robot.has_dynamics:
                p = robot.dynamic_parameters()
                dyn = dynamics_functions(n)
                qd = rng.uniform(-1.5, 1.5, n)
                qdd = rng.uniform(-3.0, 3.0, n)
                tau = rng.uniform(-20.0, 20.0, n)
                f_ext = rng.uniform(-10.0, 10.0, 6)
                tau_d = rng.uniform(-2.0, 2.0, n)
                u = np.concatenate([tau, f_ext, tau_d])
                state.update(
                    qd=as_list(qd), qdd=as_list(qdd), tau=as_list(tau), f_ext=as_list(f_ext),
                    tau_d=as_list(tau_d),
                    mass_matrix=as_list(dyn.mass_matrix(q, p)),
                    coriolis_vector=as_list(dyn.coriolis_vector(q, qd, p)),
                    coriolis_matrix=as_list(dyn.coriolis_matrix(q, qd, p)),
                    gravity_vector=as_list(dyn.gravity_vector(q, p)),
                    friction=as_list(dyn.friction(qd, p)),
                    forward_dynamics=as_list(dyn.forward_dynamics(q, qd, tau, f_ext, tau_d, p)),
                    inverse_dynamics=as_list(dyn.inverse_dynamics(q, qd, qdd, p)),
                    plant_step=as_list(plant_step_function(n, 2)(
                        np.concatenate([q, qd]), u, p, 0.01)),
                )
                assert u.size == input_size(n)
            entry["states"].append(state)
        data[name] = entry
    out.write_text(json.dumps(data, indent=None, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
