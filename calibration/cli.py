"""Command line: ``robocosim calibrate``, ``simulate-measurements`` and ``select-poses``.

``register(subparsers)`` adds the subcommands to the robocosim parser (the cosim CLI calls it);
``main(argv)`` runs them standalone (``python -m calibration.cli ...``). Handlers return an exit
code (``set_defaults(func=handler)``, the cosim plug-in contract): 0 on success, 2 for user
errors (bad file, key, option), printed without a traceback.

Examples
--------
Simulated tracker data of the planar arm, three D-optimal poses chosen from them (in a
temporary folder), and a bad option: exit status 2, the message on stderr.

>>> import tempfile
>>> with tempfile.TemporaryDirectory() as folder:
...     main(["simulate-measurements", "--robot", "planar2", "--poses", "5",
...           "--out", f"{folder}/meas.csv"])
...     main(["select-poses", "--robot", "planar2", "--candidates", f"{folder}/meas.csv",
...           "--count", "3", "--out", f"{folder}/chosen.csv"])
...     main(["simulate-measurements", "--robot", "planar2", "--poses", "0",
...           "--out", f"{folder}/none.csv"])
wrote 5 poses to .../meas.csv
0
selected 3 of 5 candidate poses: .../chosen.csv
0
2
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import tomli_w

from calibration.calibrate import METHODS, calibrate, select_poses
from calibration.identifiability import UnidentifiableError
from calibration.measurements import (
    MeasurementFileError,
    Measurements,
    read_csv,
    read_targets,
    write_csv,
)
from calibration.models import MODEL_KINDS, make_model
from calibration.poe_origins import check_tool_joint, urdf_chain, write_calibrated_urdf
from calibration.provenance import provenance
from calibration.report import error_summary, write_report
from calibration.simulate import (
    board_in_front,
    stereo_camera_board,
    stereo_measurements,
    stereo_poses,
    tracker_measurements,
    tracker_targets,
)
from calibration.solvers import LdpsoBtOptions, PsoOptions
from calibration.stereo import StereoCamera
from calibration.validation import cross_validate, group_splits, kfold_splits
from plant.chain_robot import ChainRobot
from plant.cli_help import HelpParser
from plant.robot import Robot


def _floats(text: str, option: str) -> np.ndarray:
    try:
        return np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ValueError(
            f"option {option}: expected comma-separated numbers, got {text!r}"
        ) from None


#: Default instrument noise per axis: a laser tracker's point (50 um) and the orientation of a
#: frame measured from reflectors a few hundred mm apart (0.2 mrad).
SIGMA_POSITION = 5e-5
SIGMA_ROTATION = 2e-4


TIP_HELP = (
    "URDF robots: the tip link, whose frame is the measured tool frame (default: the only leaf "
    "of the moving joints; calibrate needs a link fixed to the last moving link, e.g. a tool "
    "or flange link)"
)


def error_model_kind(robot: Robot | ChainRobot, kind: str | None, source: str) -> str:
    """The error model for ``--model`` (``None``: the default) and this robot.

    Parameters
    ----------
    robot : plant.robot.Robot or plant.chain_robot.ChainRobot
        The nominal robot.
    kind : str or None
        The ``--model`` option; ``None`` when not given.
    source : str
        The ``--robot`` option, named in the message.

    Returns
    -------
    str
        ``kind``, or its default: ``"poe"`` for a URDF robot, ``"dh"`` otherwise.

    Raises
    ------
    ValueError
        For ``dh`` or ``mdh`` with a URDF robot (it has no DH parameters).
    """
    if not isinstance(robot, ChainRobot):
        return kind or "dh"
    if kind not in (None, "poe"):
        raise ValueError(
            f"option --model {kind}: {source} is a URDF robot, which has joint origins and "
            "axes rather than DH parameters; use --model poe (the URDF's joint axes are its "
            "twists)"
        )
    return "poe"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``calibrate``, ``simulate-measurements`` and ``select-poses`` subcommands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The robocosim parser's subparsers; each subcommand sets ``func`` to its handler.
    """
    c = subparsers.add_parser(
        "calibrate",
        help="identify kinematic parameters from measurements",
        description="Identify a robot's kinematic parameter errors from measured positions "
        "(or poses) and write the calibrated robot file and a report to --out; the fit is "
        "validated on held-out poses, a test file or cross-validation folds. A URDF robot is "
        "calibrated with the POE model and written back as a URDF whose only changes are the "
        "<origin> of the chain's joints.",
    )
    c.add_argument(
        "--robot", required=True, help="nominal robot: catalog name, .toml file or .urdf file"
    )
    c.add_argument("--tip", default=None, help=TIP_HELP)
    c.add_argument(
        "--model", choices=MODEL_KINDS, default=None,
        help="kinematic error model: DH, modified DH or product of exponentials (default: dh; "
        "poe, the only one, for a URDF robot)",
    )
    c.add_argument(
        "--method", choices=METHODS, default="lm",
        help="solver: Levenberg-Marquardt, IPOPT, particle swarm or LDPSO-BT",
    )
    c.add_argument(
        "--measurements", required=True,
        help="measurement CSV (q1..qn,x,y,z[,orientation][,target][,pose]; docs/calibration.md)",
    )
    c.add_argument(
        "--out", required=True,
        help="output directory (robot file + report; for a URDF robot the calibrated URDF)",
    )
    c.add_argument(
        "--holdout", type=float, default=None,
        help="held-out fraction of the poses, random, in [0, 1) (default: 0.3; 0 with --test, "
        "--folds or --group-by)",
    )
    c.add_argument(
        "--test", default=None, help="separate measurement CSV to validate on (default: none)"
    )
    c.add_argument(
        "--folds", type=int, default=None,
        help="k-fold cross-validation over poses: the number of folds K (default: none)",
    )
    c.add_argument(
        "--group-by", default=None,
        help="grouped cross-validation by a text column (e.g. sweep): one fold per group, "
        "or --folds K groups of groups (default: none)",
    )
    c.add_argument(
        "--targets", default=None,
        help="TOML file of target points in the tool frame [m] (default: the robot file's "
        "[targets])",
    )
    c.add_argument(
        "--seed", type=int, default=0, help="random seed of the hold-out split, folds and swarms"
    )
    c.add_argument(
        "--sigma-position", type=float, default=SIGMA_POSITION,
        help="instrument position noise per axis [m]; weights the residuals",
    )
    c.add_argument(
        "--sigma-rotation", type=float, default=SIGMA_ROTATION,
        help="instrument rotation noise per axis [rad]; weights the residuals",
    )
    c.add_argument(
        "--estimate-sigma", action="store_true",
        help="re-estimate both sigmas from the residuals (variance components) and refit",
    )
    c.add_argument(
        "--camera-board", action="store_true",
        help="the measurements are a flange camera's pose in the board frame: identify the "
        "board pose and the hand-eye transform with the DH errors (--model dh)",
    )
    c.add_argument("--base", action="store_true", help="also identify the base frame (DH models)")
    c.add_argument("--tool", action="store_true", help="also identify the tool frame (DH models)")
    c.add_argument(
        "--no-registration", action="store_true",
        help="start free base/tool frames at the robot file's values, not at the registration",
    )
    c.add_argument(
        "--iterations", type=int, default=None,
        help="solver iterations (default: 100 for lm / ipopt, 500 for pso / ldpso-bt)",
    )
    c.add_argument(
        "--particles", type=int, default=None,
        help="PSO particles / LDPSO-BT particles at the start, per swarm (default: 60 / 25)",
    )
    c.add_argument(
        "--bounds", default=None,
        help="swarm search box half-widths LENGTH,ANGLE [m, rad] around the start "
        "(default: 1e-3,0.05)",
    )
    c.add_argument(
        "--progress", action=argparse.BooleanOptionalAction, default=None,
        help="progress bar for the swarm solvers (default: when stderr is a terminal)",
    )
    c.add_argument(
        "--true-robot", default=None,
        help="true robot, catalog name or .toml file: adds a true-value column to the report "
        "(dh, mdh; default: none)",
    )
    c.set_defaults(func=run_calibrate)

    s = subparsers.add_parser(
        "simulate-measurements",
        help="simulated measurement CSV from a true robot",
        description="Write the measurement CSV that a laser tracker or a stereo camera rig "
        "would record of the TRUE robot at random poses, with Gaussian noise.",
    )
    s.add_argument(
        "--robot", required=True, help="the TRUE robot: catalog name, .toml file or .urdf file"
    )
    s.add_argument("--tip", default=None, help=TIP_HELP)
    s.add_argument("--out", required=True, help="CSV file to write")
    s.add_argument("--poses", type=int, default=50, help="number of measured poses")
    s.add_argument(
        "--instrument", choices=("tracker", "stereo"), default="tracker",
        help="laser tracker (positions) or stereo camera rig (poses from a board)",
    )
    s.add_argument("--sigma", type=float, default=1e-5, help="tracker noise [m] per axis")
    s.add_argument(
        "--targets", action="store_true",
        help="tracker: one row per target of the robot file's [targets] table",
    )
    s.add_argument("--pixel-sigma", type=float, default=0.1, help="stereo pixel noise [px]")
    s.add_argument(
        "--camera-board", action="store_true",
        help="stereo: write the camera pose in the board frame (the rig's own output) instead "
        "of the flange pose from the known hand-eye and board",
    )
    s.add_argument(
        "--nominal", default=None,
        help="stereo: nominal robot used to plan poses, catalog name, .toml or .urdf file "
        "(default: the TRUE robot)",
    )
    s.add_argument(
        "--q-ref", default=None,
        help="stereo: joint angles [rad] facing the board, comma-separated (required with "
        "--instrument stereo)",
    )
    s.add_argument(
        "--board-distance", type=float, default=0.7, help="stereo: board distance at q-ref [m]"
    )
    s.add_argument(
        "--max-tilt", type=float, default=0.6,
        help="stereo: largest angle between a viewpoint's sight line and the board normal [rad]",
    )
    s.add_argument(
        "--max-tries", type=int, default=2000,
        help="stereo: viewpoints drawn at most (about 1 in 70 sees the whole board from the "
        "MH series at the defaults)",
    )
    s.add_argument("--seed", type=int, default=0, help="random seed of the poses and the noise")
    s.set_defaults(func=run_simulate)

    p = subparsers.add_parser(
        "select-poses",
        help="D-optimal choice of calibration poses from candidates",
        description="Choose --count poses from candidates (a measurement CSV's poses or "
        "random ones), greedily maximising log det J^T J of the identifiable parameters "
        "(D-optimal); writes their joint angles [rad].",
    )
    p.add_argument(
        "--robot", required=True, help="nominal robot: catalog name, .toml file or .urdf file"
    )
    p.add_argument("--tip", default=None, help=TIP_HELP)
    p.add_argument(
        "--model", choices=MODEL_KINDS, default=None,
        help="kinematic error model: DH, modified DH or product of exponentials (default: dh; "
        "poe for a URDF robot)",
    )
    p.add_argument(
        "--base", action="store_true", help="plan for identifying the base frame too (DH models)"
    )
    p.add_argument(
        "--tool", action="store_true", help="plan for identifying the tool frame too (DH models)"
    )
    p.add_argument("--candidates", default=None, help="measurement CSV whose poses are candidates")
    p.add_argument(
        "--random", type=int, default=None,
        help="or: this many random candidate poses (one of --candidates / --random)",
    )
    p.add_argument("--orientation", action="store_true", help="plan for full-pose measurements")
    p.add_argument("--count", type=int, required=True, help="poses to select")
    p.add_argument("--seed", type=int, default=0, help="random seed of the --random candidates")
    p.add_argument("--out", required=True, help="CSV of the selected joint angles [rad]")
    p.set_defaults(func=run_select)


def _fail(command: str, exc: Exception) -> int:
    print(f"robocosim {command}: error: {exc}", file=sys.stderr)
    return 2


def _box(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    v = _floats(text, "--bounds")
    if v.size != 2 or np.any(v <= 0):
        raise ValueError(
            "option --bounds: expected two positive half-widths LENGTH,ANGLE [m, rad], "
            f"got {text!r}"
        )
    return float(v[0]), float(v[1])


def _splits(args: argparse.Namespace, meas: Measurements):
    if args.group_by:
        splits = group_splits(meas, args.group_by, args.folds)
        if args.folds:
            labels = [
                f"{args.group_by} " + "+".join(sorted(np.unique(meas.labels[args.group_by][s])))
                for s in splits
            ]
            return splits, labels, f"{len(splits)} grouped folds by {args.group_by!r}"
        labels = [f"{args.group_by} {meas.labels[args.group_by][s][0]}" for s in splits]
        return splits, labels, f"leave one {args.group_by!r} group out, {len(splits)} folds"
    if args.folds:
        splits = kfold_splits(meas, args.folds, args.seed)
        return splits, None, f"{args.folds}-fold over poses, seed {args.seed}"
    return None, None, ""


def run_calibrate(args: argparse.Namespace) -> int:
    """Handler of ``robocosim calibrate``: calibrate, validate, write the robot file and report.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of the ``calibrate`` subcommand.

    Returns
    -------
    int
        0 on success; 2 for bad input (file, option, unidentifiable poses), the message on
        stderr without a traceback.
    """
    from plant.catalog import load_robot, save_robot

    try:
        robot = load_robot(args.robot, tip=args.tip)
        args.model = error_model_kind(robot, args.model, args.robot)
        if isinstance(robot, ChainRobot):
            check_tool_joint(urdf_chain(robot.urdf_path, robot.tip), source=robot.urdf_path)
        targets = read_targets(args.targets) if args.targets else (robot.targets or None)
        meas = read_csv(args.measurements, n_joints=robot.n, targets=targets)
        test_file = read_csv(args.test, n_joints=robot.n, targets=targets) if args.test else None
        holdout = args.holdout
        if holdout is None:
            holdout = 0.0 if (args.test or args.folds or args.group_by) else 0.3
        rng = np.random.default_rng(args.seed)
        train, test = meas.split(holdout, rng)
        if args.model == "poe" and (args.base or args.tool):
            raise ValueError(
                "options --base/--tool: only for --model dh or mdh "
                "(the minimal POE model already absorbs the base and tool frames)"
            )
        for opt in ("sigma_position", "sigma_rotation"):
            if getattr(args, opt) <= 0:
                raise ValueError(f"option --{opt.replace('_', '-')}: expected a positive noise")
        if args.camera_board:
            if args.model != "dh" or args.base or args.tool:
                raise ValueError(
                    "option --camera-board: only with --model dh and without --base/--tool "
                    "(the board pose and the hand-eye transform take their place)"
                )
            if not meas.has_orientation:
                raise ValueError(
                    f"option --camera-board: {meas.source} has no orientation columns; the "
                    "camera pose in the board frame is a full pose"
                )
            from calibration.handeye import camera_board_model

            model = camera_board_model(robot)
        else:
            model = make_model(args.model, robot, base=args.base, tool=args.tool)
        pso = ldpso = None
        if args.method == "pso":
            pso = PsoOptions(iterations=args.iterations or 500, particles=args.particles or 60)
        if args.method == "ldpso-bt":
            ldpso = LdpsoBtOptions(
                iterations=args.iterations or 500, particles_start=args.particles or 25
            )
        progress = sys.stderr.isatty() if args.progress is None else args.progress
        splits, labels, description = _splits(args, meas)
        kwargs = dict(
            method=args.method, seed=args.seed, sigma_position=args.sigma_position,
            sigma_rotation=args.sigma_rotation, pso=pso, ldpso=ldpso,
            max_iterations=args.iterations or 100, registration=not args.no_registration,
            estimate_sigma=args.estimate_sigma, progress=progress, box=_box(args.bounds),
        )
        result = calibrate(model, train, **kwargs)
        cv = None
        if splits is not None:
            cv_kwargs = {**kwargs, "progress": False}
            cv = cross_validate(model, meas, splits, description, labels, **cv_kwargs)
        truth = None
        if args.true_robot and model.selection is not None:
            true = load_robot(args.true_robot)
            truth = model.selection.T @ (true.kinematic_parameters() - robot.kinematic_parameters())
    except (ValueError, MeasurementFileError, UnidentifiableError, OSError) as exc:
        return _fail("calibrate", exc)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sets = {"training": train, "held-out": test}
    if test_file is not None:
        sets["test file"] = test_file
    summary = error_summary(result, sets)
    extra = {}
    if test_file is not None:
        extra = {"test_file": Path(args.test).name, "test_sha256": test_file.sha256}
    if cv is not None:
        extra["cross_validation"] = cv.description
    table = provenance(result, meas, summary, extra)
    if isinstance(robot, ChainRobot):
        twists, home = (np.asarray(v) for v in result.model.screws(result.x))
        robot_file = write_calibrated_urdf(
            robot, twists.reshape(-1, 6), home, out / f"{result.robot.name}.urdf"
        )
        table = {**table, "urdf": robot_file.name, "tip": robot.tip}
        with (out / f"{result.robot.name}.calibration.toml").open("wb") as fh:
            tomli_w.dump({"calibration": table}, fh)
    else:
        robot_file = out / f"{result.robot.name}.toml"
        save_robot(replace(result.robot, calibration=table), robot_file)
    report = write_report(
        result, train, test, out, robot_file=robot_file, truth=truth, test_file=test_file, cv=cv
    )
    for w in result.warnings:
        print(f"robocosim calibrate: warning: {w}", file=sys.stderr)
    if cv is not None:
        for f in cv.folds:
            for w in f.warnings:
                print(f"robocosim calibrate: warning: {w}", file=sys.stderr)
    for label, e in summary.items():
        rot = ""
        if not np.isnan(e["after"]["rot_rms_mrad"]):
            rot = (
                f", orientation {e['before']['rot_rms_mrad']:.4g} -> "
                f"{e['after']['rot_rms_mrad']:.4g} mrad"
            )
        print(
            f"{label}: {e['poses']} poses, position RMS {e['before']['pos_rms_mm']:.4g} -> "
            f"{e['after']['pos_rms_mm']:.4g} mm{rot}"
        )
    if cv is not None:
        from calibration.report import set_errors

        pa = set_errors(cv.dp_after, cv.dr_after)
        pb = set_errors(cv.dp_before, cv.dr_before)
        print(
            f"cross-validation ({cv.description}): held-out position RMS "
            f"{pb['pos_rms_mm']:.4g} -> {pa['pos_rms_mm']:.4g} mm"
        )
    if isinstance(robot, ChainRobot):
        print(f"calibrated URDF: {robot_file} (tip {robot.tip})\nreport: {report}")
    else:
        print(f"calibrated robot: {robot_file}\nreport: {report}")
    return 0


def run_select(args: argparse.Namespace) -> int:
    """Handler of ``robocosim select-poses``: write the D-optimal poses' joint angles [rad].

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of the ``select-poses`` subcommand.

    Returns
    -------
    int
        0 on success, 2 for bad input (message on stderr).
    """
    from plant.catalog import load_robot

    try:
        robot = load_robot(args.robot, tip=args.tip)
        args.model = error_model_kind(robot, args.model, args.robot)
        if (args.candidates is None) == (args.random is None):
            raise ValueError("options --candidates / --random: give exactly one of them")
        if args.candidates:
            cand = read_csv(args.candidates, n_joints=robot.n, targets=robot.targets or None)
            q = cand.q
        else:
            if args.random < 1:
                raise ValueError(f"option --random: expected a positive count, got {args.random}")
            rng = np.random.default_rng(args.seed)
            q = robot.to_controller_angles(robot.random_configurations(args.random, rng))
        if not 1 <= args.count <= q.shape[0]:
            raise ValueError(
                f"option --count: expected 1 to {q.shape[0]} (the candidates), got {args.count}"
            )
        if args.model == "poe" and (args.base or args.tool):
            raise ValueError("options --base/--tool: only for --model dh or mdh")
        model = make_model(args.model, robot, base=args.base, tool=args.tool)
        R = np.repeat(np.eye(3)[None], q.shape[0], axis=0) if args.orientation else None
        candidates = Measurements(q, np.zeros((q.shape[0], 3)), None, rotation=R)
        chosen = select_poses(model, candidates, args.count)
    except (ValueError, MeasurementFileError, OSError) as exc:
        return _fail("select-poses", exc)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.candidates:
        write_csv(cand.subset(np.sort(chosen)), out,
                  comment=f"{args.count} D-optimal poses of {args.candidates}")
    else:
        header = ",".join([f"q{i + 1}" for i in range(robot.n)] + ["candidate"])
        rows = np.column_stack([q[chosen], chosen])
        with out.open("w", encoding="utf-8") as fh:
            fh.write(f"# {args.count} D-optimal poses of {q.shape[0]} random candidates "
                     f"(seed {args.seed}), controller angles in rad, model {args.model}\n")
            fh.write(header + "\n")
            for row in rows:
                fh.write(",".join(repr(float(v)) for v in row[:-1]) + f",{int(row[-1])}\n")
    print(f"selected {args.count} of {q.shape[0]} candidate poses: {out}")
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``robocosim simulate-measurements``: write a simulated measurement CSV.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of the ``simulate-measurements`` subcommand.

    Returns
    -------
    int
        0 on success, 2 for bad input (message on stderr).
    """
    from plant.catalog import load_robot

    try:
        true = load_robot(args.robot, tip=args.tip)
        rng = np.random.default_rng(args.seed)
        if args.poses < 1:
            raise ValueError(f"option --poses: expected a positive count, got {args.poses}")
        if args.instrument == "tracker":
            q = true.random_configurations(args.poses, rng)
            if args.targets:
                if not true.targets:
                    raise ValueError(
                        f"option --targets: robot {true.name!r} has no [targets] table"
                    )
                meas = tracker_targets(true, q, true.targets, args.sigma, rng)
            else:
                meas = tracker_measurements(true, q, args.sigma, rng)
            comment = (
                f"laser tracker simulated from {true.name}, sigma {args.sigma} m, seed {args.seed}"
            )
        else:
            nominal = true
            if args.nominal:
                urdf = str(args.nominal).endswith(".urdf")
                nominal = load_robot(args.nominal, tip=args.tip if urdf else None)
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
            q = stereo_poses(nominal, true, camera, board, q_ref, args.poses, rng,
                             max_tilt=args.max_tilt, max_tries=args.max_tries)  # fmt: skip
            if args.camera_board:
                meas = stereo_camera_board(true, camera, board, q, rng)
            else:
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


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m calibration.cli``: the three subcommands, with the help
    formatter of every robocosim command line (:mod:`plant.cli_help`: defaults shown).

    Returns
    -------
    argparse.ArgumentParser
        A parser whose subparsers are those :func:`register` adds to ``robocosim``.
    """
    parser = HelpParser(prog="python -m calibration.cli")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Standalone entry point with the three subcommands.

    Parameters
    ----------
    argv : list of str or None, optional
        The arguments (default ``None``: ``sys.argv[1:]``).

    Returns
    -------
    int
        The handler's exit code.
    """
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
