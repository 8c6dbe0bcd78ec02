"""Calibration measurements and the one measurement CSV format.

A measurement row is one measured point at one robot pose: the joint angles ``q`` [rad] as the
controller reports them (the robot file's ``[joint_map]`` turns them into model angles), the
measured position [m] of a target point in the world (instrument) frame, optionally with the
measured orientation of the tool frame. The target point is the tool point itself, or a named
reflector fixed to the flange (several rows per pose, one per target).

CSV format (UTF-8, comma separated, one header line, one row per measured point, ``#`` lines
are comments)::

    # any comment, e.g. the instrument and its noise
    q1,q2,q3,q4,q5,q6,x,y,z[,orientation columns][,target][,pose][,other columns]

- ``q1..qn``: joint angles in **radians** (n = number of joints, taken from the header).
- ``x,y,z``: measured point position in the world frame in **metres**.
- orientation (optional, one of three spellings, all columns of it or none):
  ``roll,pitch,yaw`` in radians (``R = Rz(yaw) Ry(pitch) Rx(roll)``, the robot-file convention);
  ``qw,qx,qy,qz`` a unit quaternion (scalar first, norm within 1e-3 of 1, normalised on reading);
  ``r11,r12,...,r33`` the rotation matrix row by row (orthonormal within 1e-3, det +1).
- ``target`` (optional): the name of the measured target; its position in the tool frame comes
  from the robot file's ``[targets]`` table or a side file (``read_targets``). Without it the
  point is the tool point. ``tx,ty,tz`` (optional, metres) give the point in the tool frame
  directly (a ``target`` column is then only a label).
- ``pose`` (optional): rows with the same value are one pose (kept together by every split);
  without it, rows with identical joint angles are one pose.
- Other columns (e.g. ``sweep``, ``timestamp``) are kept as text labels, usable by
  ``--group-by``.

Reading checks every cell: a file that is not UTF-8, a duplicated header, a row with more or
fewer cells than the header, a missing column, an empty or non-numeric cell, NaN or inf, a joint
angle beyond 2*pi (looks like degrees), a position beyond 20 m (looks like millimetres), a
quaternion that is not unit or a matrix that is not a rotation is a :class:`MeasurementFileError`
that names the file, the line and the column.

Examples
--------
Two poses of a two-joint arm, the first measured at two points; written and read back (in a
temporary folder), and a joint angle in degrees caught with file, line and column:

>>> import tempfile
>>> from pathlib import Path
>>> meas = Measurements(
...     q=[[0.1, 0.2], [0.1, 0.2], [0.3, 0.4]],
...     position=[[1.0, 0.0, 0.0], [1.1, 0.0, 0.0], [0.5, 0.5, 0.0]],
...     point=[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]],
... )
>>> meas.count, meas.pose_count, meas.pose_ids().tolist()
(3, 2, [0, 0, 1])
>>> with tempfile.TemporaryDirectory() as folder:
...     path = write_csv(meas, Path(folder) / "meas.csv", comment="two poses")
...     print(path.read_text().splitlines()[2])
...     back = read_csv(path, n_joints=2)
...     bad = Path(folder) / "degrees.csv"
...     _ = bad.write_text("q1,q2,x,y,z\\n0.1,90,1,0,0\\n")
...     try:
...         read_csv(bad)
...     except MeasurementFileError as exc:
...         print(exc)
q1,q2,x,y,z,tx,ty,tz
/...degrees.csv: line 2, column 'q2': joint angle 90.0 exceeds 2*pi; this looks like degrees, ...
>>> bool(np.array_equal(back.q, meas.q) and np.array_equal(back.point, meas.point))
True
"""

from __future__ import annotations

import csv
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.robot import matrix_to_rpy, rpy_to_matrix

#: Largest plausible ``|joint angle|`` in radians; beyond it the column looks like degrees.
MAX_ANGLE_RAD = 2.0 * math.pi + 1e-6
#: Largest plausible ``|position|`` in metres; beyond it the column looks like millimetres.
MAX_POSITION_M = 20.0
POSITION_COLUMNS = ("x", "y", "z")
ORIENTATION_COLUMNS = ("roll", "pitch", "yaw")
QUATERNION_COLUMNS = ("qw", "qx", "qy", "qz")
MATRIX_COLUMNS = tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
POINT_COLUMNS = ("tx", "ty", "tz")
#: Tolerance on ``|quaternion| - 1`` and on ``||R^T R - I||`` for the orientation columns.
ROTATION_TOL = 1e-3


class MeasurementFileError(ValueError):
    """A measurement file that cannot be used; the message names file, line and column.

    A ``ValueError``: the command line reports it in one line and exits with status 2.
    """


@dataclass(frozen=True)
class Measurements:
    """Measured rows: ``q`` (N, n) [rad, controller angles], ``position`` (N, 3) [m].

    Orientation: ``rpy`` (N, 3) [rad] or ``rotation`` (N, 3, 3), or neither. The arrays are
    converted to float arrays (a single row may be given 1-D) and their shapes checked.

    Parameters
    ----------
    q : numpy.ndarray
        Joint angles as the controller reports them [rad], shape (N, n).
    position : numpy.ndarray
        Measured point positions in the world (instrument) frame [m], shape (N, 3).
    rpy : numpy.ndarray or None, optional
        Measured tool orientation as roll, pitch, yaw [rad] (``R = Rz(yaw) Ry(pitch)
        Rx(roll)``), shape (N, 3) (default ``None``).
    source : str, optional
        Where the data come from (the file path, or a description); used in messages.
    rotation : numpy.ndarray or None, optional
        Measured tool orientation as rotation matrices, shape (N, 3, 3) (default ``None``).
    point : numpy.ndarray or None, optional
        The measured target in the tool frame [m], shape (N, 3) (default ``None``: the tool
        point).
    labels : dict of str to numpy.ndarray, optional
        The text columns (``pose``, ``target``, ``sweep``...), one string per row.
    sha256 : str, optional
        The hash of the file read (empty in memory).

    Raises
    ------
    ValueError
        When an array's shape does not match the N rows of ``q``.
    """

    q: np.ndarray
    position: np.ndarray
    rpy: np.ndarray | None = None
    source: str = ""
    rotation: np.ndarray | None = None
    point: np.ndarray | None = None
    labels: dict[str, np.ndarray] = field(default_factory=dict)
    sha256: str = ""

    def __post_init__(self) -> None:
        q = np.atleast_2d(np.asarray(self.q, dtype=float))
        p = np.atleast_2d(np.asarray(self.position, dtype=float))
        N = q.shape[0]
        if p.shape != (N, 3):
            raise ValueError(f"position must be ({N}, 3) to match q, got {p.shape}")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "position", p)
        if self.rpy is not None:
            r = np.atleast_2d(np.asarray(self.rpy, dtype=float))
            if r.shape != (N, 3):
                raise ValueError(f"rpy must be ({N}, 3) to match q, got {r.shape}")
            object.__setattr__(self, "rpy", r)
        if self.rotation is not None:
            R = np.asarray(self.rotation, dtype=float).reshape(-1, 3, 3)
            if R.shape[0] != N:
                raise ValueError(f"rotation must be ({N}, 3, 3) to match q, got {R.shape}")
            object.__setattr__(self, "rotation", R)
        if self.point is not None:
            t = np.atleast_2d(np.asarray(self.point, dtype=float))
            if t.shape != (N, 3):
                raise ValueError(f"point must be ({N}, 3) to match q, got {t.shape}")
            object.__setattr__(self, "point", t)
        labels = {k: np.asarray(v, dtype=str) for k, v in self.labels.items()}
        for k, v in labels.items():
            if v.shape != (N,):
                raise ValueError(f"label column {k!r} must have {N} entries, got {v.shape}")
        object.__setattr__(self, "labels", labels)

    @property
    def count(self) -> int:
        """Number of rows (measured points)."""
        return self.q.shape[0]

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return self.q.shape[1]

    @property
    def has_orientation(self) -> bool:
        """True when the orientation was measured too (full pose)."""
        return self.rpy is not None or self.rotation is not None

    def rotations(self) -> np.ndarray:
        """Measured rotation matrices.

        Returns
        -------
        numpy.ndarray
            Shape (N, 3, 3): ``rotation``, or the matrices of ``rpy``.

        Raises
        ------
        ValueError
            When the measurements have no orientation.
        """
        if self.rotation is not None:
            return self.rotation
        if self.rpy is None:
            raise ValueError("these measurements have no orientation")
        return np.stack([rpy_to_matrix(*r) for r in self.rpy])

    def points(self) -> np.ndarray:
        """Target points in the tool frame.

        Returns
        -------
        numpy.ndarray
            Shape (N, 3) [m]; zeros for the tool point.
        """
        return np.zeros((self.count, 3)) if self.point is None else self.point

    def pose_ids(self) -> np.ndarray:
        """One integer per row naming its pose: the ``pose`` column, else identical joint
        angles (rounded to 1e-12 rad).

        Returns
        -------
        numpy.ndarray
            Integers 0, 1, ... in order of first appearance, shape (N,).
        """
        if "pose" in self.labels:
            _, first, ids = np.unique(self.labels["pose"], return_index=True, return_inverse=True)
        else:
            _, first, ids = np.unique(
                np.round(self.q, 12), axis=0, return_index=True, return_inverse=True
            )
        rank = np.empty(first.size, dtype=int)
        rank[np.argsort(first)] = np.arange(first.size)
        return rank[ids.ravel()]

    @property
    def pose_count(self) -> int:
        """Number of distinct poses."""
        return int(np.unique(self.pose_ids()).size) if self.count else 0

    def subset(self, index: np.ndarray) -> Measurements:
        """The measurements at the given row indices.

        Parameters
        ----------
        index : numpy.ndarray
            Row indices (any order; repeats allowed).

        Returns
        -------
        Measurements
            Those rows, with the same ``source`` and ``sha256``.
        """
        index = np.asarray(index, dtype=int)

        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[index]

        return Measurements(
            self.q[index],
            self.position[index],
            pick(self.rpy),
            self.source,
            pick(self.rotation),
            pick(self.point),
            {k: v[index] for k, v in self.labels.items()},
            self.sha256,
        )

    def split(self, holdout: float, rng: np.random.Generator) -> tuple[Measurements, Measurements]:
        """Random split by pose into training and held-out rows.

        Parameters
        ----------
        holdout : float
            Held-out fraction of the poses, in [0, 1) (rounded to whole poses).
        rng : numpy.random.Generator
            Source of the permutation.

        Returns
        -------
        train, test : Measurements
            The training and the held-out rows (the rows of a pose stay together).

        Raises
        ------
        ValueError
            When ``holdout`` is outside [0, 1).
        """
        if not 0.0 <= holdout < 1.0:
            raise ValueError(f"holdout fraction must be in [0, 1), got {holdout}")
        ids = self.pose_ids()
        poses = np.unique(ids)
        order = rng.permutation(poses.size)
        n_test = int(round(holdout * poses.size))
        test = np.isin(ids, poses[order[:n_test]])
        return self.subset(np.flatnonzero(~test)), self.subset(np.flatnonzero(test))

    @staticmethod
    def from_poses(
        q: np.ndarray, T: np.ndarray, orientation: bool, source: str = ""
    ) -> Measurements:
        """Build from joint angles and measured tool poses.

        Parameters
        ----------
        q : numpy.ndarray
            Controller joint angles [rad], shape (N, n).
        T : numpy.ndarray
            Measured tool poses in the world, shape (N, 4, 4) [m].
        orientation : bool
            Keep the orientation (as ``rpy``) too.
        source : str, optional
            Description of the data (default empty).

        Returns
        -------
        Measurements
            Positions ``T[:, :3, 3]`` and, with ``orientation``, roll, pitch, yaw.
        """
        T = np.asarray(T)
        rpy = np.array([matrix_to_rpy(Ti[:3, :3]) for Ti in T]) if orientation else None
        return Measurements(q, T[:, :3, 3], rpy, source)


def write_csv(meas: Measurements, path: str | Path, comment: str = "") -> Path:
    """Write ``meas`` in the measurement CSV format.

    Orientation is written as ``roll,pitch,yaw``, target points as ``tx,ty,tz``, labels as text;
    numbers with ``repr`` (they read back exactly). A ``# units`` comment line follows the
    given comment.

    Parameters
    ----------
    meas : Measurements
        The measurements.
    path : str or pathlib.Path
        The file to write (parent folders are created).
    comment : str, optional
        Lines written first, each prefixed ``#`` (default none).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = [f"q{i + 1}" for i in range(meas.n_joints)] + list(POSITION_COLUMNS)
    rpy = None
    if meas.has_orientation:
        header += list(ORIENTATION_COLUMNS)
        rpy = meas.rpy if meas.rpy is not None else np.array(
            [matrix_to_rpy(R) for R in meas.rotations()]
        )
    if meas.point is not None:
        header += list(POINT_COLUMNS)
    header += list(meas.labels)
    with path.open("w", newline="", encoding="utf-8") as fh:
        for line in comment.splitlines():
            fh.write(f"# {line}\n")
        fh.write(
            "# units: q in rad, x y z in m, roll pitch yaw in rad "
            "(R = Rz(yaw) Ry(pitch) Rx(roll))\n"
        )
        writer = csv.writer(fh)
        writer.writerow(header)
        for i in range(meas.count):
            row = list(meas.q[i]) + list(meas.position[i])
            if rpy is not None:
                row += list(rpy[i])
            if meas.point is not None:
                row += list(meas.point[i])
            cells = [repr(float(v)) for v in row] + [meas.labels[k][i] for k in meas.labels]
            writer.writerow(cells)
    return path


def read_targets(path: str | Path) -> dict[str, np.ndarray]:
    """Target positions in the tool frame [m] from a TOML side file.

    Format: ``length_unit = "mm"`` (or ``"m"``, the default) and a ``[targets]`` table of
    ``name = [x, y, z]``; the robot file's ``[targets]`` table has the same form.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.

    Returns
    -------
    dict of str to numpy.ndarray
        Target name to position in the tool frame, (3,) [m].

    Raises
    ------
    MeasurementFileError
        When the file is missing, not valid TOML, or its table is invalid (message names the
        file).
    """
    path = Path(path)
    if not path.is_file():
        raise MeasurementFileError(f"{path}: target file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise MeasurementFileError(f"{path}: not valid TOML: {exc}") from None
    from plant.catalog import parse_targets

    try:
        return parse_targets(data.get("targets"), data.get("length_unit", "m"), path)
    except ValueError as exc:
        raise MeasurementFileError(str(exc)) from None


def _parse_cell(text: str, path: Path, line: int, column: str) -> float:
    where = f"{path}: line {line}, column {column!r}"
    if text is None or text.strip() == "":
        raise MeasurementFileError(f"{where}: empty cell, expected a number")
    try:
        value = float(text)
    except ValueError:
        raise MeasurementFileError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise MeasurementFileError(f"{where}: {text.strip()} is not a finite number")
    return value


def _decode(path: Path) -> tuple[str, str]:
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8-sig"), hashlib.sha256(raw).hexdigest()
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise MeasurementFileError(
            f"{path}: line {line}, byte {col} of the line: byte 0x{raw[exc.start]:02x} is not "
            "UTF-8; save the file as UTF-8 (plain ASCII numbers are fine)"
        ) from None


def _orientation_family(header: list[str], path: Path, line: int) -> tuple[str, ...]:
    families = [ORIENTATION_COLUMNS, QUATERNION_COLUMNS, MATRIX_COLUMNS]
    found = []
    for fam in families:
        present = [c for c in fam if c in header]
        if present and len(present) != len(fam):
            absent = [c for c in fam if c not in header]
            raise MeasurementFileError(
                f"{path}: line {line}: orientation as {','.join(fam)} needs all of them; "
                f"missing column(s) {', '.join(absent)}"
            )
        if present:
            found.append(fam)
    if len(found) > 1:
        raise MeasurementFileError(
            f"{path}: line {line}: orientation given twice "
            f"({' and '.join(','.join(f) for f in found)}); keep one"
        )
    return found[0] if found else ()


def _rotation_from_cells(
    fam: tuple[str, ...], values: list[float], path: Path, line: int
) -> np.ndarray:
    where = f"{path}: line {line}, columns {','.join(fam)}"
    if fam == ORIENTATION_COLUMNS:
        for c, v in zip(fam, values, strict=True):
            if abs(v) > MAX_ANGLE_RAD:
                raise MeasurementFileError(
                    f"{path}: line {line}, column {c!r}: angle {v} exceeds 2*pi; "
                    "this looks like degrees, expected radians"
                )
        return rpy_to_matrix(*values)
    if fam == QUATERNION_COLUMNS:
        quat = np.array(values)
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > ROTATION_TOL:
            raise MeasurementFileError(
                f"{where}: quaternion norm {norm:.6g}, expected a unit quaternion (qw first)"
            )
        w, x, y, z = quat / norm
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
    R = np.array(values).reshape(3, 3)
    err = float(np.linalg.norm(R.T @ R - np.eye(3)))
    if err > ROTATION_TOL or np.linalg.det(R) < 0:
        raise MeasurementFileError(
            f"{where}: not a rotation matrix (||R^T R - I|| = {err:.3g}, "
            f"det {np.linalg.det(R):.4g})"
        )
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def read_csv(
    path: str | Path,
    n_joints: int | None = None,
    targets: dict[str, np.ndarray] | None = None,
) -> Measurements:
    """Read a measurement CSV (format in the module docstring), checking every cell.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    n_joints : int or None, optional
        If given, the header must have exactly ``q1..q<n_joints>`` (default ``None``: as many
        as the header has).
    targets : dict of str to numpy.ndarray or None, optional
        Maps the ``target`` column's names to points in the tool frame [m] (needed when the
        file has a ``target`` column and no ``tx,ty,tz``; default ``None``).

    Returns
    -------
    Measurements
        With ``source`` the path and ``sha256`` the hash of the file's bytes.

    Raises
    ------
    MeasurementFileError
        For any defect listed in the module docstring; the message names the file, the line
        and the column.
    """
    path = Path(path)
    if not path.is_file():
        raise MeasurementFileError(f"{path}: measurement file not found")
    text, digest = _decode(path)
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines())]
    rows = [(i, ln) for i, ln in numbered if ln.strip() and not ln.lstrip().startswith("#")]
    if not rows:
        raise MeasurementFileError(f"{path}: no header line (expected q1,...,qn,x,y,z)")
    header_line, header_text = rows[0]
    header = [h.strip() for h in next(csv.reader([header_text]))]
    seen: dict[str, int] = {}
    for k, h in enumerate(header):
        if h == "":
            raise MeasurementFileError(f"{path}: line {header_line}: column {k + 1} has no name")
        if h in seen:
            raise MeasurementFileError(
                f"{path}: line {header_line}: column {h!r} appears twice "
                f"(columns {seen[h] + 1} and {k + 1})"
            )
        seen[h] = k
    q_cols = []
    while f"q{len(q_cols) + 1}" in header:
        q_cols.append(f"q{len(q_cols) + 1}")
    expected_q = n_joints if n_joints is not None else max(len(q_cols), 1)
    need = [f"q{i + 1}" for i in range(expected_q)] + list(POSITION_COLUMNS)
    missing = [c for c in need if c not in header]
    if missing:
        raise MeasurementFileError(
            f"{path}: line {header_line}: missing column(s) {', '.join(missing)} "
            f"(header has {', '.join(header)}; expected {', '.join(need)}[,roll,pitch,yaw])"
        )
    if n_joints is not None and len(q_cols) != n_joints:
        raise MeasurementFileError(
            f"{path}: line {header_line}: {len(q_cols)} joint columns q1..q{len(q_cols)}, "
            f"but the robot has {n_joints} joints"
        )
    fam = _orientation_family(header, path, header_line)
    present_t = [c for c in POINT_COLUMNS if c in header]
    if present_t and len(present_t) != 3:
        raise MeasurementFileError(
            f"{path}: line {header_line}: target point needs tx, ty and tz; "
            f"missing column(s) {', '.join(c for c in POINT_COLUMNS if c not in present_t)}"
        )
    by_name = "target" in header and not present_t  # with tx,ty,tz the name is a label
    if by_name and targets is None:
        raise MeasurementFileError(
            f"{path}: line {header_line}: column 'target' needs the target positions in the "
            "tool frame: a [targets] table in the robot file or a targets file (--targets)"
        )
    numeric = q_cols + list(POSITION_COLUMNS) + list(fam) + present_t
    label_cols = [h for h in header if h not in numeric]
    idx = {c: header.index(c) for c in header}
    data, rotations, raw_orient, labels = [], [], [], {c: [] for c in label_cols}
    points = []
    for line, row_text in rows[1:]:
        cells = next(csv.reader([row_text]))
        if len(cells) != len(header):
            raise MeasurementFileError(
                f"{path}: line {line}: {len(cells)} cells, but the header (line {header_line}) "
                f"has {len(header)} columns"
                + (f"; extra cell {cells[len(header)]!r}" if len(cells) > len(header) else "")
            )
        values = []
        for c in q_cols + list(POSITION_COLUMNS):
            v = _parse_cell(cells[idx[c]], path, line, c)
            if c.startswith("q") and abs(v) > MAX_ANGLE_RAD:
                raise MeasurementFileError(
                    f"{path}: line {line}, column {c!r}: joint angle {v} exceeds 2*pi; "
                    "this looks like degrees, expected radians"
                )
            if c in POSITION_COLUMNS and abs(v) > MAX_POSITION_M:
                raise MeasurementFileError(
                    f"{path}: line {line}, column {c!r}: position {v} m is beyond "
                    f"{MAX_POSITION_M} m; this looks like millimetres, expected metres"
                )
            values.append(v)
        data.append(values)
        if fam:
            cell_values = [_parse_cell(cells[idx[c]], path, line, c) for c in fam]
            rotations.append(_rotation_from_cells(fam, cell_values, path, line))
            raw_orient.append(cell_values)
        if present_t:
            points.append([_parse_cell(cells[idx[c]], path, line, c) for c in POINT_COLUMNS])
        for c in label_cols:
            labels[c].append(cells[idx[c]].strip())
        if by_name:
            name = cells[idx["target"]].strip()
            if name not in targets:
                raise MeasurementFileError(
                    f"{path}: line {line}, column 'target': unknown target {name!r}; "
                    f"known: {', '.join(sorted(targets)) or 'none'}"
                )
            points.append(np.asarray(targets[name], dtype=float))
    if not data:
        raise MeasurementFileError(f"{path}: no data lines after the header")
    arr = np.array(data)
    nq = len(q_cols)
    rpy = None
    rotation = None
    if fam == ORIENTATION_COLUMNS:
        rpy = np.array(raw_orient)
    elif fam:
        rotation = np.stack(rotations)
    return Measurements(
        arr[:, :nq],
        arr[:, nq : nq + 3],
        rpy,
        source=str(path),
        rotation=rotation,
        point=np.array(points) if points else None,
        labels={c: np.array(v) for c, v in labels.items()},
        sha256=digest,
    )

