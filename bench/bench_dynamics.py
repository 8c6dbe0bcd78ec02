"""Forward dynamics: our generated C in a C loop against Pinocchio's ABA (prints figures).

For the UR5 and the Panda of ``example-robot-data`` (Pinocchio reads the same URDF files) and the
KR5 arc of the catalog (as the equivalent chain of :func:`plant.chain_robot.chain_robot_from_dh`,
given to Pinocchio joint by joint), without joint friction (Pinocchio has none):

- ours: ``qdd = fd(q, qd, tau)`` built with the robot's numbers as constants (as
  :func:`plant.dynamics.embed_parameters` does), C from ``Function.generate``, compiled with
  gcc and called by a small C driver that loops over 64 stored states; best of 5 runs. Both
  linear solves of :func:`plant.dynamics.forward_dynamics_expression`: ``ldl``
  (``M = L D L^T``, the plant's) and ``qr`` (``casadi.solve``).
- Pinocchio: ``pin.aba(model, data, q, v, tau)`` from Python, best of 5; its Python call overhead
  is the time of a trivial binding call with vector arguments, ``pin.difference(model, q, q)``,
  and is subtracted (this over-estimates the overhead a little, so it favours Pinocchio).

Also printed: the largest difference of our accelerations from Pinocchio's at the 64 states.
Run: ``.venv/bin/python bench/bench_dynamics.py [--cpp]``; ``--cpp`` also times
``pinocchio::aba`` in a C++ loop (bench/pinocchio_aba_loop.cpp, compiled against the headers of
the pin and cmeel-eigen wheels: minutes of compiling), the fair C-against-C++ comparison.
"""

from __future__ import annotations

import importlib.metadata
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from plant.catalog import load_robot
from plant.chain_robot import chain_robot_from_dh
from plant.dynamics import forward_dynamics_expression
from plant.robot import rpy_to_matrix

STATES = 64
CALLS = 200_000


def example_robot_urdf(relative: str) -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}"))


def frictionless(robot):
    n = robot.n
    return replace(robot, viscous=np.zeros(n), coulomb=np.zeros(n), armature=np.zeros(n))


def forward_dynamics(robot, name: str, solver: str) -> ca.Function:
    """``name(q, qd, tau) -> qdd`` with the robot's numbers, no external wrench or disturbance."""
    q, qd, tau = (ca.SX.sym(s, robot.n) for s in ("q", "qd", "tau"))
    p = ca.SX(ca.DM(robot.dynamic_parameters()))
    qdd = forward_dynamics_expression(q, qd, tau, ca.SX.zeros(6), ca.SX.zeros(robot.n), p, robot,
                                      solver)
    return ca.Function(name, [q, qd, tau], [qdd], ["q", "qd", "tau"], ["qdd"])


DRIVER = r"""
#include <stdio.h>
#include <time.h>
typedef long long int casadi_int;
int NAME(const double** arg, double** res, casadi_int* iw, double* w, int mem);
static double inputs[STATES][3 * NJ];
int main(void) {
    FILE* f = fopen("states.bin", "rb");
    if (!f || fread(inputs, sizeof(double), STATES * 3 * NJ, f) != STATES * 3 * NJ) return 1;
    fclose(f);
    static casadi_int iw[SZ_IW + 1];
    static double w[SZ_W + 1];
    double qdd[NJ], sum = 0.0, best = 1e30;
    const double* arg[SZ_ARG + 1];
    double* res[SZ_RES + 1];
    res[0] = qdd;
    for (int rep = 0; rep < 5; rep++) {
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (long k = 0; k < CALLS; k++) {
            const double* x = inputs[k % STATES];
            arg[0] = x; arg[1] = x + NJ; arg[2] = x + 2 * NJ;
            NAME(arg, res, iw, w, 0);
            sum += qdd[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double s = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
        if (s < best) best = s;
    }
    printf("%.6f %g\n", 1e6 * best / CALLS, sum);
    return 0;
}
"""


def c_loop_us(fn: ca.Function, states: np.ndarray, flags: list[str]) -> float:
    """µs per call of ``fn`` compiled with ``flags`` and looped in C over ``states``."""
    n = fn.size1_in(0)
    with tempfile.TemporaryDirectory(prefix="bench_dyn_") as tmp:
        folder = Path(tmp)
        fn.generate(f"{fn.name()}.c", {"with_header": False})
        shutil.move(f"{fn.name()}.c", folder / "fn.c")
        source = DRIVER
        for key, value in {"NAME": fn.name(), "STATES": STATES, "NJ": n, "CALLS": CALLS,
                           "SZ_IW": fn.sz_iw(), "SZ_W": fn.sz_w(), "SZ_ARG": fn.sz_arg(),
                           "SZ_RES": fn.sz_res()}.items():
            source = source.replace(key, str(value))
        (folder / "driver.c").write_text(source)
        states.astype(np.float64).tofile(folder / "states.bin")
        subprocess.run(["gcc", *flags, "driver.c", "fn.c", "-o", "bench", "-lm"], cwd=folder,
                       check=True)
        out = subprocess.run(["./bench"], cwd=folder, check=True, capture_output=True,
                             text=True).stdout
    return float(out.split()[0])


def pinocchio_model_of_chain(robot):
    """A Pinocchio model of a ChainRobot of revolute joints, body by body."""
    import pinocchio as pin

    model = pin.Model()
    parent = 0
    for i in range(robot.n):
        o = robot.origins[i]
        placement = pin.SE3(rpy_to_matrix(*o[3:]), o[:3])
        aligned = {(1.0, 0.0, 0.0): pin.JointModelRX, (0.0, 1.0, 0.0): pin.JointModelRY,
                   (0.0, 0.0, 1.0): pin.JointModelRZ}.get(tuple(robot.axes[i]))
        joint = aligned() if aligned else pin.JointModelRevoluteUnaligned(*robot.axes[i])
        parent = model.addJoint(parent, joint, placement, robot.joint_names[i])
        model.appendBodyToJoint(
            parent, pin.Inertia(robot.mass[i], robot.com[i], robot.inertia[i]), pin.SE3.Identity()
        )
    return model


CPP_DEFINES = ["-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
               "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30", "-DNDEBUG"]


def build_cpp_aba(folder: Path) -> Path:
    """Compile bench/pinocchio_aba_loop.cpp against the headers of the pin and cmeel-eigen
    wheels (header-only algorithms: no library is linked). Takes minutes."""
    prefix = Path(importlib.metadata.distribution("pin").locate_file("cmeel.prefix"))
    include = prefix / "include"
    if not (include / "eigen3").is_dir():
        raise SystemExit("--cpp needs the Eigen headers of the cmeel-eigen wheel (dev extra)")
    source = Path(__file__).with_name("pinocchio_aba_loop.cpp")
    exe = folder / "aba_loop"
    subprocess.run(["g++", "-std=c++17", "-O3", *CPP_DEFINES, f"-I{include}",
                    f"-I{include / 'eigen3'}", str(source), "-o", str(exe)], check=True)
    return exe


def cpp_aba_us(exe: Path, model, states: np.ndarray) -> tuple[float, np.ndarray]:
    """µs per ``pinocchio::aba`` call in C++ and the accelerations at the first state."""
    lines = [str(model.njoints - 1)]
    kinds = {"JointModelRX": "RX", "JointModelRY": "RY", "JointModelRZ": "RZ"}
    for i in range(1, model.njoints):
        joint = model.joints[i]
        kind = kinds.get(joint.shortname(), "U")
        axis = np.zeros(3) if kind != "U" else joint.extract().axis
        M, inertia = model.jointPlacements[i], model.inertias[i]
        Ic = inertia.inertia
        values = [*axis, *M.rotation.ravel(), *M.translation, inertia.mass, *inertia.lever,
                  Ic[0, 0], Ic[0, 1], Ic[1, 1], Ic[0, 2], Ic[1, 2], Ic[2, 2]]
        lines.append(" ".join([kind, *(repr(float(v)) for v in values)]))
    folder = exe.parent
    (folder / "model.txt").write_text("\n".join(lines) + "\n")
    states.astype(np.float64).tofile(folder / "states.bin")
    out = subprocess.run([str(exe), str(CALLS)], cwd=folder, check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[0]), np.array(out[2:], dtype=float)


def per_call_us(call, repeats: int = 20_000) -> float:
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats):
            call()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best * 1e6


def main(argv: list[str] | None = None) -> None:
    import argparse

    import pinocchio as pin

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cpp", action="store_true",
                        help="also time pinocchio::aba in a C++ loop (compiles for minutes)")
    args = parser.parse_args(argv)
    ur5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    panda = example_robot_urdf("panda_description/urdf/panda.urdf")
    full = pin.buildModelFromUrdf(str(panda))
    fingers = [full.getJointId(nm) for nm in full.names[1:] if "finger" in nm]
    kr5 = frictionless(chain_robot_from_dh(load_robot("kr5_arc")))
    cases = {
        "UR5 (6)": (frictionless(load_robot(ur5)), pin.buildModelFromUrdf(str(ur5))),
        "Panda (7)": (frictionless(load_robot(panda, tip="panda_hand")),
                      pin.buildReducedModel(full, fingers, pin.neutral(full))),
        "KR5 arc (6)": (kr5, pinocchio_model_of_chain(kr5)),
    }
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory(prefix="bench_aba_") as tmp:
        exe = None
        if args.cpp:
            t0 = time.perf_counter()
            exe = build_cpp_aba(Path(tmp))
            print(f"compiled the C++ ABA loop in {time.perf_counter() - t0:.0f} s")
        print(f"forward dynamics, µs per evaluation: ours in a C loop of {CALLS} calls over "
              f"{STATES} states; Pinocchio's aba from Python minus a trivial call"
              + (" and in a C++ loop" if exe else "") + "; best of 5")
        print(f"{'robot':12s} {'solver':6s} {'ours -O2':>9s} {'ours -O3':>9s} {'pin py':>8s} "
              f"{'trivial':>8s} {'pin net':>8s} {'ratio':>6s} {'pin C++':>8s} {'ratio':>6s} "
              f"{'max |dqdd|':>11s}")
        for label, (robot, model) in cases.items():
            n = robot.n
            data = model.createData()
            q = robot.random_configurations(STATES, rng, margin=0.01)
            qd = rng.uniform(-2, 2, (STATES, n))
            tau = rng.uniform(-20, 20, (STATES, n))
            states = np.concatenate([q, qd, tau], axis=1)
            theirs = np.array([pin.aba(model, data, q[k], qd[k], tau[k]) for k in range(STATES)])
            qk, vk, tk = q[0].copy(), qd[0].copy(), tau[0].copy()
            t_aba = per_call_us(lambda m=model, d=data, a=qk, b=vk, c=tk: pin.aba(m, d, a, b, c))
            t_triv = per_call_us(lambda m=model, a=qk: pin.difference(m, a, a))
            net = t_aba - t_triv
            t_cpp = first = None
            if exe is not None:
                t_cpp, first = cpp_aba_us(exe, model, states)
            for solver in ("qr", "ldl"):
                t0 = time.perf_counter()
                fd = forward_dynamics(robot, f"fd_{label.split()[0].lower()}_{solver}", solver)
                build_s = time.perf_counter() - t0
                ours = np.array(fd.map(STATES)(q.T, qd.T, tau.T)).T
                diff = float(np.abs(ours - theirs).max())
                t_o2 = c_loop_us(fd, states, ["-O2", "-ffp-contract=off"])
                t_o3 = c_loop_us(fd, states, ["-O3"])
                best = min(t_o2, t_o3)
                cpp = ""
                if t_cpp is not None:
                    diff = max(diff, float(np.abs(first - theirs[0]).max()))
                    cpp = f"{t_cpp:8.3f} {best / t_cpp:6.2f}"
                print(f"{label:12s} {solver:6s} {t_o2:9.3f} {t_o3:9.3f} {t_aba:8.3f} "
                      f"{t_triv:8.3f} {net:8.3f} {best / net:6.2f} {cpp:>15s} {diff:11.2e}   "
                      f"(symbolic build {build_s:.1f} s, {fd.n_instructions()} instructions)")
    print("ratio = best of ours / Pinocchio's (1.0: as fast as Pinocchio's ABA; 1.5: a step takes "
          "half as long again)")


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    main()
