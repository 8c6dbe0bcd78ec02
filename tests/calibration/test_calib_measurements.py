"""The measurement CSV format: round trip and errors naming file, line and column."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.measurements import MeasurementFileError, Measurements, read_csv, write_csv


def _meas(orientation: bool) -> Measurements:
    rng = np.random.default_rng(1)
    q = rng.uniform(-3, 3, (5, 6))
    p = rng.uniform(-1, 1, (5, 3))
    rpy = rng.uniform(-1, 1, (5, 3)) if orientation else None
    return Measurements(q, p, rpy)


@pytest.mark.parametrize("orientation", [False, True])
def test_round_trip_is_exact(tmp_path, orientation):
    m = _meas(orientation)
    path = write_csv(m, tmp_path / "m.csv", comment="two\nlines")
    back = read_csv(path, n_joints=6)
    np.testing.assert_array_equal(back.q, m.q)
    np.testing.assert_array_equal(back.position, m.position)
    assert back.has_orientation == orientation
    if orientation:
        np.testing.assert_array_equal(back.rpy, m.rpy)


def _write(tmp_path, text: str):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


GOOD_HEADER = "q1,q2,q3,q4,q5,q6,x,y,z\n"
GOOD_ROW = "0.1,0.2,0.3,0.4,0.5,0.6,0.5,0.1,0.7\n"


def test_missing_column_names_file_line_and_column(tmp_path):
    path = _write(tmp_path, "# comment\nq1,q2,q3,q4,q5,q6,x,y\n0,0,0,0,0,0,1,1\n")
    with pytest.raises(MeasurementFileError) as err:
        read_csv(path, n_joints=6)
    msg = str(err.value)
    assert str(path) in msg and "line 2" in msg and "z" in msg


def test_nan_names_line_and_column(tmp_path):
    path = _write(tmp_path, GOOD_HEADER + GOOD_ROW + "0.1,0.2,nan,0.4,0.5,0.6,0.5,0.1,0.7\n")
    with pytest.raises(MeasurementFileError, match=r"line 3, column 'q3'.*finite"):
        read_csv(path, n_joints=6)


def test_degrees_are_detected(tmp_path):
    path = _write(tmp_path, GOOD_HEADER + GOOD_ROW + GOOD_ROW + "10,45.0,30,0,0,0,0.5,0.1,0.7\n")
    with pytest.raises(MeasurementFileError, match=r"line 4, column 'q1'.*degrees"):
        read_csv(path, n_joints=6)


def test_millimetres_are_detected(tmp_path):
    path = _write(tmp_path, GOOD_HEADER + "0.1,0.2,0.3,0.4,0.5,0.6,500,100,700\n")
    with pytest.raises(MeasurementFileError, match=r"line 2, column 'x'.*millimetres"):
        read_csv(path, n_joints=6)


def test_empty_and_text_cells(tmp_path):
    path = _write(tmp_path, GOOD_HEADER + "0.1,,0.3,0.4,0.5,0.6,0.5,0.1,0.7\n")
    with pytest.raises(MeasurementFileError, match=r"line 2, column 'q2'.*empty"):
        read_csv(path, n_joints=6)
    path = _write(tmp_path, GOOD_HEADER + "0.1,abc,0.3,0.4,0.5,0.6,0.5,0.1,0.7\n")
    with pytest.raises(MeasurementFileError, match=r"line 2, column 'q2'.*not a number"):
        read_csv(path, n_joints=6)


def test_wrong_joint_count_and_partial_orientation(tmp_path):
    path = _write(tmp_path, "q1,q2,q3,x,y,z\n0,0,0,1,1,1\n")
    with pytest.raises(MeasurementFileError, match="missing column"):
        read_csv(path, n_joints=6)
    path = _write(tmp_path, "q1,q2,q3,q4,q5,q6,x,y,z,roll,pitch\n" + "0,0,0,0,0,0,1,1,1,0,0\n")
    with pytest.raises(MeasurementFileError, match="yaw"):
        read_csv(path, n_joints=6)


def test_missing_file(tmp_path):
    with pytest.raises(MeasurementFileError, match="not found"):
        read_csv(tmp_path / "nope.csv")
