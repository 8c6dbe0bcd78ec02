"""Cost of the plant functions called from Python (prints figures; not a test).

One 6-DOF KR5 RK4 communication step of 1 ms, and M, C·qd, G alone; each through a plain CasADi
call with numpy arguments and through ``Function.buffer()`` on preallocated arrays. Figures are
best-of-5 medians, reported in µs per call, with the buffer/plain ratio from the same run.
"""

from __future__ import annotations

import time

import numpy as np

from plant.catalog import load_robot
from plant.dynamics import dynamics_functions
from plant.plant_model import plant_step_function


def per_call_us(call, repeats: int = 2000) -> float:
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            call()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best * 1e6


def buffered(function, args):
    buf, trigger = function.buffer()
    inputs = [np.ascontiguousarray(a, dtype=float) for a in args]
    for i, a in enumerate(inputs):
        buf.set_arg(i, memoryview(a))
    outputs = [np.zeros(function.size_out(i)) for i in range(function.n_out())]
    for i, o in enumerate(outputs):
        buf.set_res(i, memoryview(o))

    keep = (buf, inputs, outputs)  # the buffer and arrays must outlive the trigger
    return lambda: (trigger(), keep)


def main() -> None:
    robot = load_robot("kr5_arc")
    p = robot.dynamic_parameters()
    t0 = time.perf_counter()
    dyn = dynamics_functions(6)
    step = plant_step_function(6, 1)
    build_s = time.perf_counter() - t0
    q = np.array([0.1, -0.9, 0.6, 0.2, 0.4, -0.1])
    qd = np.full(6, 0.3)
    x = np.concatenate([q, qd])
    u = np.zeros(18)
    cases = {
        "plant step (RK4, h = 1 ms)": (step, [x, u, p, np.array([1e-3])]),
        "M(q)": (dyn.mass_matrix, [q, p]),
        "C(q, qd) qd": (dyn.coriolis_vector, [q, qd, p]),
        "G(q)": (dyn.gravity_vector, [q, p]),
    }
    print(f"model build (symbolic, once per process): {build_s * 1e3:.0f} ms")
    print(f"{'function':28s} {'plain µs':>10s} {'buffer µs':>10s} {'ratio':>7s}")
    for name, (function, args) in cases.items():
        plain = per_call_us(lambda f=function, a=args: f(*a), 500)
        trigger = buffered(function, args)
        fast = per_call_us(trigger)
        print(f"{name:28s} {plain:10.1f} {fast:10.2f} {plain / fast:7.1f}")


if __name__ == "__main__":
    main()
