"""The catalog robots through the general chain equal the DH-only equations they had before.

``data/catalog_reference.json`` holds kinematics and dynamics of every catalog robot at fixed
states, computed by the former DH-only recursion (``data/make_catalog_reference.py`` says how).
The chain of :mod:`plant.chain` must reproduce them within 1e-12 (relative to the size of each
quantity, at least 1).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from plant.catalog import load_robot
from plant.dynamics import dynamics_functions
from plant.kinematics import dh_to_poe, fk_function, jacobian_function, poe_fk_function
from plant.plant_model import plant_step_function

REFERENCE = json.loads((Path(__file__).parent / "data" / "catalog_reference.json").read_text())


def close(actual, expected, tol: float = 1e-12) -> None:
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=tol * scale)


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_kinematics_equal_the_reference(name):
    robot = load_robot(name)
    n, p_kin = robot.n, robot.kinematic_parameters()
    twists, home = dh_to_poe(robot)
    close(twists, REFERENCE[name]["twists"])
    close(home, REFERENCE[name]["home"])
    for state in REFERENCE[name]["states"]:
        q = np.array(state["q"])
        close(fk_function(n)(q, p_kin), state["fk"])
        close(jacobian_function(n)(q, p_kin), state["jacobian"])
        close(poe_fk_function(n)(q, twists.ravel(), home.flatten("F")), state["poe_fk"])


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_dynamics_equal_the_reference(name):
    robot = load_robot(name)
    if not robot.has_dynamics:
        pytest.skip(f"{name} has no inertial parameters")
    n, p = robot.n, robot.dynamic_parameters()
    dyn = dynamics_functions(n)
    for s in REFERENCE[name]["states"]:
        q, qd, qdd = (np.array(s[k]) for k in ("q", "qd", "qdd"))
        tau, f_ext, tau_d = (np.array(s[k]) for k in ("tau", "f_ext", "tau_d"))
        close(dyn.mass_matrix(q, p), s["mass_matrix"])
        close(dyn.coriolis_vector(q, qd, p), s["coriolis_vector"])
        close(dyn.coriolis_matrix(q, qd, p), s["coriolis_matrix"])
        close(dyn.gravity_vector(q, p), s["gravity_vector"])
        close(dyn.friction(qd, p), s["friction"])
        close(dyn.forward_dynamics(q, qd, tau, f_ext, tau_d, p), s["forward_dynamics"])
        close(dyn.inverse_dynamics(q, qd, qdd, p), s["inverse_dynamics"])
        x = np.concatenate([q, qd])
        u = np.concatenate([tau, f_ext, tau_d])
        close(plant_step_function(n, 2)(x, u, p, 0.01), s["plant_step"])


@pytest.mark.parametrize("name", ["kr5_arc", "mh_series", "puma560"])
def test_dh_robot_as_origins_and_axes_has_the_same_dynamics(name):
    """chain_robot_from_dh: the URDF parametrisation of the same arm gives the same pose,
    Jacobian, M, RNEA and forward dynamics as the DH parametrisation (1e-12)."""
    from plant.chain_robot import chain_robot_from_dh

    dh = load_robot(name)
    if not dh.has_dynamics:
        pytest.skip(f"{name} has no inertial parameters")
    chain = chain_robot_from_dh(dh)
    assert chain.structure.kind == "urdf"
    d_dh, d_ch = dynamics_functions(dh), dynamics_functions(chain)
    p_dh, p_ch = dh.dynamic_parameters(), chain.dynamic_parameters()
    for s in REFERENCE[name]["states"]:
        q, qd, qdd = (np.array(s[k]) for k in ("q", "qd", "qdd"))
        tau, f_ext, tau_d = (np.array(s[k]) for k in ("tau", "f_ext", "tau_d"))
        close(fk_function(chain)(q, chain.kinematic_parameters()), s["fk"])
        close(jacobian_function(chain)(q, chain.kinematic_parameters()), s["jacobian"])
        close(d_ch.mass_matrix(q, p_ch), d_dh.mass_matrix(q, p_dh))
        close(d_ch.inverse_dynamics(q, qd, qdd, p_ch), d_dh.inverse_dynamics(q, qd, qdd, p_dh))
        close(d_ch.forward_dynamics(q, qd, tau, f_ext, tau_d, p_ch),
              d_dh.forward_dynamics(q, qd, tau, f_ext, tau_d, p_dh))
