"""Monolithic reference simulation of the HRI scenario: the five components, no FMUs.

True plant + human + IOIC (impedance controller) + IK/NTSM (trajectory controller), the blocks
of :mod:`plant.blocks`, :mod:`controllers.components` and :mod:`controllers.trajectory`, wired
as :data:`CONNECTIONS` says (the one declaration of the HRI wiring: the committed configs
``configs/hri_*.toml`` carry it as written by :mod:`cosim.hri_configs`), coupled at a fixed
communication
step ``h`` with exactly the sample-and-hold semantics of a co-simulation master
(``docs/architecture.md``):

- time is ``t_k = k h`` from an integer step counter;
- ``"jacobi"``: at ``t_k`` every component reads the outputs all components had at ``t_k``
  (before anyone steps), then all step;
- ``"gauss-seidel"``: components step in the order ``disturbance, human, ioic, ntsm, plant``,
  each reading the newest outputs (of those already stepped in this macro step);
- the joint disturbance is a fifth component (``disturbance``, the JointDisturbance FMU), a
  signal source whose output ``τ_d(t_k)`` the plant samples and holds; the human's force drives
  ``plant.f_ext[0:3]`` and ``ntsm.f_ext[0:3]`` (moments 0).

The components evaluate the compiled CasADi functions of :mod:`plant.compiled` (the very
libraries the FMU build ships, so the co-simulation and this reference run the same machine
code); ``compiled=False`` runs them interpreted instead (the same numbers, measured bit for bit,
only slower).

Results: a dict of arrays, ``"time"`` (N+1,) and ``"<component>.<port>"`` (N+1, size) holding
the outputs at every communication point ``t_0 .. t_N``, plus ``"ioic.gain"`` (N+1, 3, 3) the
IOIC gain in use, and ``"meta"`` (step, algorithm, wall time of the loop and of building the
components, learned and optimal gains when available).

Examples
--------
Every input of the HRI blocks is fed by exactly one connection, scalar by scalar:

>>> from collections import Counter
>>> from controllers.monolithic import CONNECTIONS
>>> fed = Counter((dst, inp) for _, _, dst, inp, _ in CONNECTIONS)
>>> fed[("plant", "f_ext")], fed[("ntsm", "tau")], len(CONNECTIONS)
(1, 0, 16)
"""

from __future__ import annotations

import time as _time

import numpy as np

from controllers.components import (
    ImpedanceComponent,
    buffered_trajectory,
    task_trajectory_function,
)
from controllers.ntsm import ntsm_function
from controllers.scenario import Scenario
from controllers.trajectory import TrajectoryController, trajectory_step_function
from plant.blocks import (
    DisturbanceComponent,
    HumanComponent,
    PlantComponent,
    SampleHoldBlock,
    human_step_function,
    plant_output_function,
)
from plant.compiled import compiled_all
from plant.plant_model import plant_step_function

ALGORITHMS = ("jacobi", "gauss-seidel")
#: Gauss-Seidel order (docs/architecture.md).
ORDER = ("disturbance", "human", "ioic", "ntsm", "plant")
#: The HRI wiring: (source block, output, destination block, input, destination slice),
#: the slice 0-based over the destination input (``slice(None)``: all of it). Unconnected
#: inputs stay 0 (the moments of ``f_ext``).
CONNECTIONS = (
    ("plant", "x", "human", "x", slice(None)),
    ("plant", "x", "ioic", "x", slice(None)),
    ("plant", "v", "ioic", "v", slice(None)),
    ("human", "f", "plant", "f_ext", slice(0, 3)),
    ("human", "f", "ioic", "f", slice(None)),
    ("human", "f", "ntsm", "f_ext", slice(0, 3)),
    ("human", "x_d", "ioic", "x_d", slice(None)),
    ("human", "v_d", "ioic", "v_d", slice(None)),
    ("human", "a_d", "ioic", "a_d", slice(None)),
    ("ioic", "x_r", "ntsm", "x_r", slice(None)),
    ("ioic", "v_r", "ntsm", "v_r", slice(None)),
    ("ioic", "a_r", "ntsm", "a_r", slice(None)),
    ("plant", "q", "ntsm", "q", slice(None)),
    ("plant", "qd", "ntsm", "qd", slice(None)),
    ("ntsm", "tau", "plant", "tau", slice(None)),
    ("disturbance", "tau_d", "plant", "tau_d", slice(None)),
)


def scenario_functions(scenario: Scenario, compiled: bool = True) -> dict[str, object]:
    """The CasADi functions the blocks of ``scenario`` evaluate.

    Parameters
    ----------
    scenario : controllers.scenario.Scenario
        The HRI scenario (robots, substeps, IK settings).
    compiled : bool, optional
        Compile them (:func:`plant.compiled.compiled_all`, missing ones compiled in parallel);
        default True. False returns them interpreted.

    Returns
    -------
    functions : dict of str to casadi.Function
        By constructor argument: ``plant_step``, ``plant_output``, ``human_step``,
        ``task_trajectory``, ``ntsm_step``, ``ntsm``.
    """
    n = scenario.plant_robot.n
    fns = {
        "plant_step": plant_step_function(n, scenario.plant_substeps),
        "plant_output": plant_output_function(n),
        "human_step": human_step_function(scenario.human_substeps),
        "task_trajectory": task_trajectory_function(),
        "ntsm_step": trajectory_step_function(n, scenario.ik.substeps),
        "ntsm": ntsm_function(n),
    }
    if compiled:
        fns = dict(zip(fns, compiled_all(list(fns.values())), strict=True))
    return fns


def build_components(scenario: Scenario, compiled: bool = True) -> dict[str, SampleHoldBlock]:
    """The five step-wise blocks of ``scenario``, in their initial state.

    Parameters
    ----------
    scenario : controllers.scenario.Scenario
        The HRI scenario.
    compiled : bool, optional
        Evaluate compiled functions (default True; see the module docstring).

    Returns
    -------
    components : dict of str to plant.blocks.SampleHoldBlock
        ``disturbance``, ``human``, ``ioic``, ``ntsm``, ``plant``.
    """
    sc = scenario
    fns = scenario_functions(sc, compiled)
    plant = PlantComponent(
        sc.plant_robot,
        sc.q0,
        substeps=sc.plant_substeps,
        step_fn=fns["plant_step"],
        output_fn=fns["plant_output"],
    )
    K_h, K_f, K_c = sc.human_constants
    human = HumanComponent(
        K_h,
        K_f,
        K_c,
        buffered_trajectory(sc.trajectory, fns["task_trajectory"]),
        substeps=sc.human_substeps,
        step_fn=fns["human_step"],
    )
    ioic = ImpedanceComponent(sc.ioic, x0=plant.outputs["x"])
    ntsm = TrajectoryController(
        sc.controller_robot,
        sc.ntsm,
        sc.ik,
        q0=sc.q0,
        step_fn=fns["ntsm_step"],
        ntsm_fn=fns["ntsm"],
    )
    disturbance = DisturbanceComponent(sc.disturbance, sc.plant_robot.n)
    return {"disturbance": disturbance, "human": human, "ioic": ioic, "ntsm": ntsm, "plant": plant}


def wiring(components: dict[str, SampleHoldBlock]) -> dict[str, list]:
    """The copies :data:`CONNECTIONS` makes, grouped by destination block.

    Parameters
    ----------
    components : dict of str to plant.blocks.SampleHoldBlock
        The blocks by name (:func:`build_components`).

    Returns
    -------
    wires : dict of str to list
        Destination block name -> ``(source output array, destination input view)`` pairs.
    """
    wires: dict[str, list] = {name: [] for name in components}
    for src, out, dst, inp, sl in CONNECTIONS:
        wires[dst].append((components[src].outputs[out], components[dst].inputs[inp][sl]))
    return wires


def macro_step(
    ordered: list[SampleHoldBlock], wires: dict[str, list], t: float, h: float, jacobi: bool
) -> None:
    """One communication step from ``t`` to ``t + h`` (inputs set here, then ``do_step``).

    Parameters
    ----------
    ordered : list of plant.blocks.SampleHoldBlock
        The blocks in stepping order.
    wires : dict of str to list
        :func:`wiring` of the same blocks.
    t : float
        Start of the step [s].
    h : float
        Step length [s].
    jacobi : bool
        True: every block reads the outputs of ``t`` before any steps; False: Gauss-Seidel in
        the order given.
    """
    if jacobi:
        for comp in ordered:
            for src, dst in wires[comp.name]:
                dst[:] = src
        for comp in ordered:
            comp.do_step(t, h)
    else:
        for comp in ordered:
            for src, dst in wires[comp.name]:
                dst[:] = src
            comp.do_step(t, h)


def run_monolithic(
    scenario: Scenario,
    algorithm: str = "gauss-seidel",
    stop_time: float | None = None,
    order: tuple[str, ...] = ORDER,
    compiled: bool = True,
) -> dict[str, np.ndarray]:
    """Simulate ``scenario`` with ``algorithm``.

    Parameters
    ----------
    scenario : controllers.scenario.Scenario
        The HRI scenario (its ``step`` is the communication step).
    algorithm : str, optional
        ``"gauss-seidel"`` (default) or ``"jacobi"``.
    stop_time : float, optional
        End time [s]; default the scenario's.
    order : tuple of str, optional
        The Gauss-Seidel stepping order, a permutation of :data:`ORDER` (Jacobi results do not
        depend on it).
    compiled : bool, optional
        See :func:`build_components` (default True).

    Returns
    -------
    results : dict
        The results dict of the module docstring.

    Raises
    ------
    ValueError
        For an unknown algorithm or order, or a stop time that is not a positive multiple of
        the step (to 1e-9 relative).
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm {algorithm!r}: expected one of {ALGORITHMS}")
    h = scenario.step
    stop = scenario.stop_time if stop_time is None else stop_time
    n_steps = int(round(stop / h))
    if n_steps < 1 or abs(n_steps * h - stop) > 1e-9 * max(1.0, stop):
        raise ValueError(f"stop_time = {stop} s must be a positive multiple of the step {h} s")
    if sorted(order) != sorted(ORDER):
        raise ValueError(f"order {order!r}: expected a permutation of {ORDER}")
    setup = _time.perf_counter()
    comps = build_components(scenario, compiled)
    setup = _time.perf_counter() - setup
    wires = wiring(comps)
    ordered = [comps[name] for name in order]
    record = {
        f"{name}.{port}": np.empty((n_steps + 1, value.size))
        for name in ORDER
        for port, value in comps[name].outputs.items()
    }
    gains = np.empty((n_steps + 1, 3, 3))
    rec_items = [
        (record[f"{name}.{port}"], value)
        for name in ORDER
        for port, value in comps[name].outputs.items()
    ]
    ioic = comps["ioic"].ioic
    jacobi = algorithm == "jacobi"
    wall = _time.perf_counter()
    for k in range(n_steps + 1):
        for arr, value in rec_items:
            arr[k] = value
        gains[k] = ioic.gain
        if k == n_steps:
            break
        t = k * h
        macro_step(ordered, wires, t, h, jacobi)
    wall = _time.perf_counter() - wall
    results: dict = {
        "time": np.arange(n_steps + 1) * h,
        **record,
        "ioic.gain": gains,
    }
    learned = ioic.learned_gain
    meta = {
        "step": h,
        "algorithm": algorithm,
        "order": tuple(order),
        "n_steps": n_steps,
        "wall_time": wall,
        "setup_time": setup,
        "compiled": compiled,
        "real_time_factor": n_steps * h / wall,
        "optimal_gain": np.array([ax.optimal_gain() for ax in scenario.ioic.axes]),
        "learned_gain": learned,
    }
    results["meta"] = meta
    return results
