"""The packed NTSM gains of the trajectory step: each gain reaches ``ntsm_function`` under its
own name. Truth: the :class:`NtsmParameters` attributes read by name, and ``ntsm_function``
called directly with keyword arguments on the IK's own reference (``ik_function``)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.ik import IkParameters, ik_function
from controllers.ntsm import SWITCHING, NtsmParameters, ntsm_function
from controllers.trajectory import (
    NTSM_LAYOUT,
    n_ntsm_parameters,
    ntsm_slices,
    pack_ntsm,
    trajectory_step_function,
    unpack_ntsm,
)
from plant.catalog import load_robot
from plant.robot import n_kinematic_parameters

N = 2
#: Every gain distinct from every other, and per joint distinct too.
GAINS = {
    "lambda1": np.array([3.0, 4.0]),
    "lambda2": np.array([0.5, 0.7]),
    "ratio": 0.65,
    "mu": 0.02,
    "eta": np.array([1.3, 1.9]),
    "beta": np.array([6.0, 8.0]),
    "delta": np.array([0.15, 0.25]),
}


def _params(switching: str = "sat") -> NtsmParameters:
    return NtsmParameters(N, switching=switching, **GAINS)


def test_layout_is_the_gain_inputs_of_ntsm_function_with_their_sizes():
    fn = ntsm_function(N)
    names = [fn.name_in(i) for i in range(fn.n_in())]
    assert [name for name, _ in NTSM_LAYOUT] == names[names.index("lambda1") :]
    for name, sl in ntsm_slices(N).items():
        assert fn.nnz_in(fn.index_in(name)) == sl.stop - sl.start, name
    assert n_ntsm_parameters(N) == 5 * N + 3
    assert n_ntsm_parameters(6) == 33


@pytest.mark.parametrize("switching", ["sat", "sign"])
def test_each_gain_unpacks_under_its_name(switching):
    p = _params(switching)
    gains = unpack_ntsm(pack_ntsm(p), N)
    for name in GAINS:
        np.testing.assert_array_equal(gains[name], np.atleast_1d(getattr(p, name)), name)
    assert gains["sat"].tolist() == [SWITCHING[switching]]


def _step_inputs(robot, ik: IkParameters):
    q = np.array([0.3, -0.4])
    q_ik = q - np.array([0.05, -0.004])  # |e| beyond mu on joint 1, inside it on joint 2
    x_r = np.array([1.2, 0.5, 0.0])
    return {
        "q": q,
        "qd": np.array([0.2, -0.1]),
        "x_r": x_r,
        "v_r": np.array([0.01, -0.02, 0.0]),
        "a_r": np.array([0.1, 0.05, 0.0]),
        "f_ext": np.array([1.0, -2.0, 0.5, 0.1, 0.0, -0.2]),
        "q_ik": q_ik,
        "p_dyn": robot.dynamic_parameters(),
        "p_ik": ik.packed(robot),
        "h": 0.01,
    }


@pytest.mark.parametrize("switching", ["sat", "sign"])
def test_the_step_hands_each_gain_to_ntsm_under_its_name(switching):
    robot = load_robot("planar2")
    ik = IkParameters()
    p = _params(switching)
    a = _step_inputs(robot, ik)
    step = trajectory_step_function(N, ik.substeps)
    out = step(**a, p_ntsm=pack_ntsm(p))
    p_kin = a["p_dyn"][: n_kinematic_parameters(N)]
    ref = ik_function(N, ik.substeps)(
        q_ik=a["q_ik"], x_r=a["x_r"], v_r=a["v_r"], a_r=a["a_r"], p_kin=p_kin, p_ik=a["p_ik"],
        h=a["h"],
    )
    direct = ntsm_function(N)(
        q=a["q"], qd=a["qd"], q_r=ref["q_r"], qd_r=ref["qd_r"], qdd_r=ref["qdd_r"],
        f_ext=a["f_ext"], p_dyn=a["p_dyn"], sat=SWITCHING[switching],
        **{name: getattr(p, name) for name in GAINS},
    )
    for key in ("tau", "s", "e"):
        np.testing.assert_allclose(
            np.asarray(out[key]).ravel(), np.asarray(direct[key]).ravel(), rtol=1e-13,
            atol=1e-13, err_msg=key,
        )


def test_a_swapped_pair_of_gains_changes_the_command():
    """The comparison above can fail: packing two gains the other way round changes tau."""
    robot = load_robot("planar2")
    ik = IkParameters()
    a = _step_inputs(robot, ik)
    step = trajectory_step_function(N, ik.substeps)
    packed = pack_ntsm(_params())
    tau = np.asarray(step(**a, p_ntsm=packed)["tau"]).ravel()
    sl = ntsm_slices(N)
    for first, second in (("eta", "beta"), ("lambda1", "lambda2"), ("ratio", "mu")):
        swapped = packed.copy()
        swapped[sl[first]], swapped[sl[second]] = packed[sl[second]], packed[sl[first]]
        other = np.asarray(step(**a, p_ntsm=swapped)["tau"]).ravel()
        assert np.max(np.abs(other - tau)) > 1e-6, (first, second)


def test_a_gain_of_the_wrong_size_is_refused():
    p = _params()
    object.__setattr__(p, "eta", np.array([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="NTSM gain eta: 3 values, the layout has 2"):
        pack_ntsm(p)
