"""Command line: ``robocosim calibrate`` and ``robocosim simulate-measurements``.

``register(subparsers)`` adds both subcommands to the robocosim parser (the cosim CLI calls it);
``main(argv)`` runs them standalone (``python -m calibration.cli ...``). Handlers return an exit
code (``set_defaults(func=handler)``, the cosim plug-in contract): 0 on success, 2 for user
errors (bad file, key, option), printed without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from calibration.calibrate import METHODS, calibrate
from calibration.identifiability import UnidentifiableError
from calibration.measurements import MeasurementFileError, read_csv, write_csv
from calibration.models import MODEL_KINDS, make_model
from calibration.report import write_report
from calibration.simulate import (
    board_in_front,
    stereo_measurements,
    stereo_poses,
    tracker_measurements,
)
from calibration.solvers import LdpsoBtOptions, PsoOptions
from calibration.stereo import StereoCamera


def _floats(text: str, option: str) -> np.ndarray:
    try:
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ValueError(
            f"option {option}: expected comma-separated numbers, got {text!r}"
        ) from None


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` and ``simulate-measurements`` subcommands."""
    c = subparsers.add_parser("calibrate", help="identify kinematic parameters from measurements")
    c.add_argument("--robot", required=True, help="nominal robot: catalog name or .toml file")
    c.add_argument("--model", choices=MODEL_KINDS, default="dh")
    c.add_argument("--method", choices=METHODS, default="lm")
    c.add_argument(
        "--measurements", required=True, help="measurement CSV (q1..qn,x,y,z[,roll,pitch,yaw])"
    )
    c.add_argument("--out", required=True, help="output directory (robot file + report)")
    c.add_argument("--holdout", type=float, default=0.3, help="held-out fraction [0, 1)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--sigma-position", type=float, default=1e-5, help="position noise [m] (weight)")
    c.add_argument(
        "--sigma-rotation", type=float, default=1e-3, help="rotation noise [rad] (weight)"
    )
    c.add_argument("--base", action="store_true", help="also identify the base frame (DH models)")
    c.add_argument("--tool", action="store_true", help="also identify the tool frame (DH models)")
    c.add_argument("--iterations", type=int, default=None, help="solver iterations (PSO: 500)")
    c.add_argument(
        "--particles", type=int, default=None, help="PSO particles / LDPSO-BT start per swarm"
    )
    c.add_argument(
        "--true-robot", default=None, help="true robot: adds a true-value column (dh, mdh)"
    )
    c.set_defaults(func=run_calibrate)

    s = subparsers.add_parser(
        "simulate-measurements", help="simulated measurement CSV from a true robot"
    )
    s.add_argument("--robot", required=True, help="the TRUE robot: catalog name or .toml file")
    s.add_argument("--out", required=True, help="CSV file to write")
    s.add_argument("--poses", type=int, default=50)
    s.add_argument("--instrument", choices=("tracker", "stereo"), default="tracker")
    s.add_argument("--sigma", type=float, default=1e-5, help="tracker noise [m] per axis")
    s.add_argument("--pixel-sigma", type=float, default=0.1, help="stereo pixel noise [px]")
    s.add_argument("--nominal", default=None, help="stereo: nominal robot used to plan poses")
    s.add_argument(
        "--q-ref", default=None, help="stereo: joint angles [rad] facing the board, comma-separated"
    )
    s.add_argument(
        "--board-distance", type=float, default=0.7, help="stereo: board distance at q-ref [m]"
    )
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=run_simulate)


def _fail(command: str, exc: Exception) -> int:
    print(f"robocosim {command}: error: {exc}", file=sys.stderr)
    return 2


def run_calibrate(args: argparse.Namespace) -> int:
    """Handler of ``robocosim calibrate``."""
    from plant.catalog import load_robot, save_robot

    try:
        robot = load_robot(args.robot)
        meas = read_csv(args.measurements, n_joints=robot.n)
        rng = np.random.default_rng(args.seed)
        train, test = meas.split(args.holdout, rng)
        if args.model == "poe" and (args.base or args.tool):
            raise ValueError(
                "options --base/--tool: only for --model dh or mdh "
                "(the minimal POE model already absorbs the base and tool frames)"
            )
        model = make_model(args.model, robot, base=args.base, tool=args.tool)
        pso = ldpso = None
        if args.method == "pso":
            pso = PsoOptions(iterations=args.iterations or 500, particles=args.particles or 60)
        if args.method == "ldpso-bt":
            ldpso = LdpsoBtOptions(
                iterations=args.iterations or 500, particles_start=args.particles or 25
            )
        result = calibrate(
            model,
            train,
            args.method,
            seed=args.seed,
            sigma_position=args.sigma_position,
            sigma_rotation=args.sigma_rotation,
            pso=pso,
            ldpso=ldpso,
            max_iterations=args.iterations or 100,
        )
        truth = None
        if args.true_robot and model.selection is not None:
            true = load_robot(args.true_robot)
            truth = model.selection.T @ (true.kinematic_parameters() - robot.kinematic_parameters())
    except (ValueError, MeasurementFileError, UnidentifiableError, OSError) as exc:
        return _fail("calibrate", exc)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    robot_file = out / f"{result.robot.name}.toml"
    save_robot(result.robot, robot_file)
    report = write_report(result, train, test, out, robot_file=robot_file, truth=truth)
    print(f"calibrated robot: {robot_file}\nreport: {report}")
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``robocosim simulate-measurements``."""
    from plant.catalog import load_robot

    try:
        true = load_robot(args.robot)
        rng = np.random.default_rng(args.seed)
        if args.poses < 1:
            raise ValueError(f"option --poses: expected a positive count, got {args.poses}")
        if args.instrument == "tracker":
            q = true.random_configurations(args.poses, rng)
            meas = tracker_measurements(true, q, args.sigma, rng)
            comment = (
                f"laser tracker simulated from {true.name}, sigma {args.sigma} m, seed {args.seed}"
            )
        else:
            nominal = load_robot(args.nominal) if args.nominal else true
            if args.q_ref is None:
                raise ValueError(
                    "option --q-ref: required for --instrument stereo "
                    "(joint angles at which the camera faces the board)"
                )
            q_ref = _floats(args.q_ref, "--q-ref")
            if q_ref.size != true.n:
                raise ValueError(f"option --q-ref: expected {true.n} angles, got {q_ref.size}")
            camera = StereoCamera(pixel_sigma=args.pixel_sigma)
            board = board_in_front(nominal, camera, q_ref, args.board_distance)
            q = stereo_poses(nominal, true, camera, board, q_ref, args.poses, rng)
            meas = stereo_measurements(true, camera, board, q, rng)
            comment = (
                f"stereo camera simulated from {true.name}, pixel sigma "
                f"{args.pixel_sigma} px, seed {args.seed}"
            )
    except (ValueError, OSError) as exc:
        return _fail("simulate-measurements", exc)
    path = write_csv(meas, args.out, comment=comment)
    print(f"wrote {meas.count} poses to {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Standalone entry point with both subcommands."""
    parser = argparse.ArgumentParser(prog="robocosim")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
