"""The calibrate / simulate-measurements commands end to end, and their user errors."""

from __future__ import annotations

import argparse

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
