"""The calibrate / simulate-measurements commands end to end, and their user errors."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from calibration.cli import main, register
from calibration.measurements import read_csv
from plant.catalog import load_robot


def test_register_adds_both_subcommands():
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        ["calibrate", "--robot", "kr5_arc", "--measurements", "m.csv", "--out", "o"]
    )
    assert args.command == "calibrate" and callable(args.func)
    args = parser.parse_args(["simulate-measurements", "--robot", "kr5_arc_true", "--out", "m.csv"])
    assert callable(args.func)


def test_simulate_then_calibrate_writes_a_loadable_robot_and_report(tmp_path):
    csv = tmp_path / "meas.csv"
    assert (
        main(
            [
                "simulate-measurements",
                "--robot",
                "kr5_arc_true",
                "--poses",
                "40",
                "--sigma",
                "0",
                "--seed",
                "3",
                "--out",
                str(csv),
            ]
        )
        == 0
    )
    assert read_csv(csv, 6).count == 40
    out = tmp_path / "out"
    assert (
        main(
            [
                "calibrate",
                "--robot",
                "kr5_arc",
                "--model",
                "mdh",
                "--method",
                "lm",
                "--measurements",
                str(csv),
                "--out",
                str(out),
                "--holdout",
                "0.25",
                "--true-robot",
                "kr5_arc_true",
            ]
        )
        == 0
    )
    for name in ("report.md", "errors.png", "convergence.png", "kr5_arc_calibrated.toml"):
        assert (out / name).is_file()
    cal = load_robot(out / "kr5_arc_calibrated.toml")
    true = load_robot("kr5_arc_true")
    # identifiable, well-separated parameters come back (noise-free data)
    np.testing.assert_allclose(cal.a[:4], true.a[:4], atol=2e-5)
    assert "## Identifiability" in (out / "report.md").read_text()


def test_user_errors_exit_2_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("q1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,0.1,0.2,nan\n")
    code = main(
        [
            "calibrate",
            "--robot",
            "kr5_arc",
            "--measurements",
            str(bad),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert str(bad) in err and "line 2" in err and "'z'" in err
    code = main(
        [
            "calibrate",
            "--robot",
            "no_such_robot",
            "--measurements",
            str(bad),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 2 and "no_such_robot" in capsys.readouterr().err
    few = tmp_path / "few.csv"
    assert (
        main(
            ["simulate-measurements", "--robot", "kr5_arc_true", "--poses", "5", "--out", str(few)]
        )
        == 0
    )
    code = main(
        [
            "calibrate",
            "--robot",
            "kr5_arc",
            "--measurements",
            str(few),
            "--holdout",
            "0",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "not identifiable with these poses" in err and str(few) in err


@pytest.mark.slow
def test_stereo_simulation_and_poe_calibration(tmp_path):
    csv = tmp_path / "stereo.csv"
    assert (
        main(
            [
                "simulate-measurements",
                "--robot",
                "mh_series",
                "--instrument",
                "stereo",
                "--q-ref",
                "0,0.3,0,0,1.2,0",
                "--poses",
                "16",
                "--pixel-sigma",
                "0",
                "--seed",
                "1",
                "--out",
                str(csv),
            ]
        )
        == 0
    )
    meas = read_csv(csv, 6)
    assert meas.count == 16 and meas.has_orientation
    out = tmp_path / "out"
    # noise-free camera on the nominal robot: the calibration must find (almost) nothing
    assert (
        main(
            [
                "calibrate",
                "--robot",
                "mh_series",
                "--model",
                "poe",
                "--measurements",
                str(csv),
                "--holdout",
                "0",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    cal = load_robot(out / "mh_series_calibrated.toml")
    nominal = load_robot("mh_series")
    np.testing.assert_allclose(cal.a, nominal.a, atol=1e-6)
    assert (
        main(
            [
                "calibrate",
                "--robot",
                "mh_series",
                "--model",
                "poe",
                "--base",
                "--measurements",
                str(csv),
                "--out",
                str(out),
            ]
        )
        == 2
    )


def _simulate(tmp_path, name, poses, seed, robot="kr5_arc_true"):
    csv = tmp_path / name
    args = ["simulate-measurements", "--robot", robot, "--poses", str(poses), "--sigma", "1e-5",
            "--seed", str(seed), "--out", str(csv)]
    assert main(args) == 0
    return csv


def test_test_file_folds_and_provenance(tmp_path, capsys):
    import hashlib
    import tomllib

    train = _simulate(tmp_path, "train.csv", 30, 1)
    test = _simulate(tmp_path, "test.csv", 12, 2)
    out = tmp_path / "out"
    code = main(["calibrate", "--robot", "kr5_arc", "--measurements", str(train), "--test",
                 str(test), "--folds", "3", "--sigma-position", "1e-5", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0
    assert "training: 30 poses" in printed and "test file: 12 poses" in printed
    assert "cross-validation (3-fold over poses, seed 0)" in printed
    report = (out / "report.md").read_text()
    assert "## Cross-validation" in report and "| test file test.csv | 12 |" in report
    data = tomllib.loads((out / "kr5_arc_calibrated.toml").read_text())
    cal = data["calibration"]
    assert cal["data_file"] == "train.csv"
    assert cal["data_sha256"] == hashlib.sha256(train.read_bytes()).hexdigest()
    assert cal["test_sha256"] == hashlib.sha256(test.read_bytes()).hexdigest()
    assert cal["model"] == "dh" and cal["method"] == "lm" and cal["converged"] is True
    assert cal["residuals"]["test_file"]["after_rms_mm"] < 0.05 < cal["residuals"]["test_file"][
        "before_rms_mm"]
    assert "robocosim_version" in cal and cal["date"].endswith("Z")
    robot = load_robot(out / "kr5_arc_calibrated.toml")  # reloads, provenance kept
    assert robot.calibration["nominal_robot"] == "kr5_arc"


def test_holdout_zero_still_reports_millimetres(tmp_path):
    csv = _simulate(tmp_path, "m.csv", 30, 4)
    out = tmp_path / "out"
    assert main(["calibrate", "--robot", "kr5_arc", "--measurements", str(csv), "--holdout", "0",
                 "--sigma-position", "1e-5", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "| training | 30 |" in report and "## Per pose (training)" in report
    assert "weighted RMS per equation" in report


def test_group_by_and_bad_options_exit_2(tmp_path, capsys):
    csv = _simulate(tmp_path, "m.csv", 24, 5)
    lines = csv.read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    lines[head] += ",sweep"
    for k in range(head + 1, len(lines)):
        lines[k] += f",s{(k - head) % 3}"
    csv.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["calibrate", "--robot", "kr5_arc", "--measurements", str(csv), "--group-by",
                 "sweep", "--sigma-position", "1e-5", "--out", str(out)]) == 0
    assert "leave one 'sweep' group out, 3 folds" in capsys.readouterr().out
    for extra, message in (
        (["--group-by", "joint"], "m.csv has no column 'joint'"),
        (["--folds", "99"], "--folds: expected 2 to 24"),
        (["--method", "pso", "--bounds", "1e-3"], "--bounds: expected two positive"),
        (["--sigma-position", "0"], "--sigma-position: expected a positive"),
    ):
        code = main(["calibrate", "--robot", "kr5_arc", "--measurements", str(csv), "--out",
                     str(out), *extra])
        err = capsys.readouterr().err
        assert code == 2 and message in err and "Traceback" not in err


def test_strict_csv_exits_2_naming_file_and_line(tmp_path, capsys):
    csv = _simulate(tmp_path, "m.csv", 20, 6)
    text = csv.read_text().rstrip("\n") + ",0.5\n"  # an extra cell on the last row
    csv.write_text(text)
    code = main(["calibrate", "--robot", "kr5_arc", "--measurements", str(csv), "--out",
                 str(tmp_path / "o")])
    err = capsys.readouterr().err
    n = len(text.splitlines())
    assert code == 2 and f"line {n}: 10 cells" in err and str(csv) in err


def test_select_poses_writes_distinct_candidates_and_checks_the_count(tmp_path, capsys):
    out = tmp_path / "sel.csv"
    assert main(["select-poses", "--robot", "kr5_arc", "--random", "200", "--count", "20",
                 "--seed", "1", "--out", str(out)]) == 0
    rows = np.loadtxt(out, delimiter=",", comments="#", skiprows=2)
    assert rows.shape == (20, 7) and len(set(rows[:, 6].astype(int))) == 20
    assert main(["select-poses", "--robot", "kr5_arc", "--random", "10", "--count", "20",
                 "--out", str(out)]) == 2
    assert "--count: expected 1 to 10" in capsys.readouterr().err


def test_pso_bounds_from_the_command_line_and_the_on_bound_warning(tmp_path, capsys):
    csv = _simulate(tmp_path, "m.csv", 30, 7)
    out = tmp_path / "out"
    assert main(["calibrate", "--robot", "kr5_arc", "--measurements", str(csv), "--holdout", "0",
                 "--method", "pso", "--bounds", "1e-4,0.005", "--iterations", "40",
                 "--particles", "10", "--sigma-position", "1e-5", "--no-progress",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: pso result on the search box" in err
    report = (out / "report.md").read_text()
    assert "converged: NO" in report and "search box: " in report and "[-0.005, 0.005]" in report


@pytest.mark.slow
def test_camera_board_simulation_and_calibration(tmp_path):
    csv = tmp_path / "cb.csv"
    assert main(["simulate-measurements", "--robot", "mh_series", "--instrument", "stereo",
                 "--camera-board", "--q-ref", "0,0.3,0,0,1.2,0", "--poses", "16",
                 "--pixel-sigma", "0", "--seed", "1", "--out", str(csv)]) == 0
    out = tmp_path / "out"
    assert main(["calibrate", "--robot", "mh_series", "--camera-board", "--measurements",
                 str(csv), "--holdout", "0", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "| board.x |" in report and "| handeye.yaw |" in report
    assert main(["calibrate", "--robot", "mh_series", "--camera-board", "--model", "poe",
                 "--measurements", str(csv), "--out", str(out)]) == 2


def test_the_documented_stereo_example_runs(tmp_path, monkeypatch):
    import shlex

    docs = (Path(__file__).resolve().parents[2] / "docs" / "calibration.md").read_text()
    text = docs.replace("\\\n", " ")
    (line,) = [
        ln for ln in text.splitlines()
        if ln.startswith("robocosim simulate-measurements") and "--instrument stereo" in ln
    ]  # fmt: skip
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(line)[1:]) == 0
    rows = [r for r in (tmp_path / "stereo.csv").read_text().splitlines() if not r.startswith("#")]
    poses = int(shlex.split(line)[shlex.split(line).index("--poses") + 1])
    assert len(rows) == 1 + poses  # a header and one row per pose
