"""FMUs for one robot: ``robocosim build-fmus --robot FILE [--tip LINK] --out DIR``.

For a robot file (a URDF with its tip link, or a robot ``.toml``, calibrated ones included) the
build writes that robot's plant and trajectory controller, Python and native:

- ``RobotPlant.fmu`` and ``TrajectoryController.fmu`` (pythonfmu, :func:`fmus.build.robot_shells`):
  the robot travels in the FMU's resources (:mod:`fmus.embedded`);
- ``RobotPlantNative.fmu`` and ``TrajectoryControllerNative.fmu`` (C,
  :func:`fmus.native.models.robot_models`): the robot's parameters are compiled in, no file is
  read at run time.

All four have the port scheme of the catalog FMUs sized to the robot's ``n`` joints
(:func:`fmus.controller_ports.robot_specs`): ``q0[1..n]``, ``qd0``, ``substeps``, ``tau[1..n]``,
``f_ext[1..6]``, ``tau_d[1..n]``, ``q``, ``qd``, ``x[1..3]``, ``v[1..3]``, ``R_ee[1..9]`` for the
plant; the ``robot`` parameter's default is the robot's name. Gravity is the robot file's
(``[dynamics] gravity``, default -9.81 m/s² along the base z axis).

The trajectory controller's inverse kinematics controls the tool *position* (3 of the 6
Cartesian coordinates) for every ``n``, as for the 6-joint robots: damped least squares on the
3 x n position Jacobian, with the null space (``n - 3`` dimensions for ``n > 3``) pulling towards
``ik_q_rest`` and away from the joint limits (:mod:`controllers.ik`). A robot with fewer than 3
joints tracks the least-squares nearest point of its reachable set (a planar arm: the target's
projection on its plane).

Examples
--------
The FMUs a robot gets, by kind:

>>> [name for kind in KINDS for name in fmu_names(kind)]
['RobotPlant', 'TrajectoryController', 'RobotPlantNative', 'TrajectoryControllerNative']
"""

from __future__ import annotations

from pathlib import Path

#: The two kinds of FMU, in build order.
KINDS = ("python", "native")


def fmu_names(kind: str) -> list[str]:
    """The FMU file stems of one kind built for a robot.

    Parameters
    ----------
    kind : str
        ``"python"`` or ``"native"``.

    Returns
    -------
    list of str
        ``RobotPlant``, ``TrajectoryController``, with ``Native`` appended for native FMUs.
    """
    from fmus.build import ROBOT_SHELLS

    return [name + ("Native" if kind == "native" else "") for name in ROBOT_SHELLS]


def load_robot_file(path: str | Path, tip: str | None = None):
    """The robot of a robot file, checked to have dynamics.

    Parameters
    ----------
    path : str or pathlib.Path
        A robot ``.toml`` or a ``.urdf`` (:func:`plant.catalog.load_robot`).
    tip : str or None, optional
        The tip link of a URDF (default ``None``: its only leaf link).

    Returns
    -------
    plant.robot.Robot or plant.chain_robot.ChainRobot
        The robot.

    Raises
    ------
    ValueError
        When the file cannot be read or names no robot, the tip is unknown or ambiguous, or the
        robot has no dynamics (the message names the file).
    """
    from plant.catalog import load_robot

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such robot file; expected a robot .toml or a .urdf")
    robot = load_robot(path, tip=tip) if tip is not None else load_robot(path)
    if not robot.has_dynamics:
        raise ValueError(f"{path}: the robot has no [dynamics] (masses, inertias); FMUs need them")
    return robot


def build_robot_fmus(
    robot,
    out: Path,
    kinds: tuple[str, ...] = KINDS,
    names: list[str] | None = None,
    force: bool = False,
) -> list[tuple[Path, bool]]:
    """Build the FMUs of one robot into ``out`` (each skipped when up to date).

    Parameters
    ----------
    robot : plant.robot.Robot or plant.chain_robot.ChainRobot
        The robot, with dynamics.
    out : pathlib.Path
        Output folder (created).
    kinds : tuple of str, optional
        Some of :data:`KINDS` (default both).
    names : list of str or None, optional
        Models to build, ``RobotPlant`` and/or ``TrajectoryController`` (default ``None``:
        both).
    force : bool, optional
        Rebuild even if up to date (default False).

    Returns
    -------
    list of tuple
        ``(path, rebuilt)`` per FMU, in the order of :func:`fmu_names`.

    Raises
    ------
    ValueError
        When a name is not a model built for a robot, or the robot has no dynamics.
    fmus.native.build.BuildError
        When compiling a native FMU fails.
    """
    from fmus.build import ROBOT_SHELLS, build_fmu, precompile, robot_shells

    names = list(names or ROBOT_SHELLS)
    unknown = [n for n in names if n not in ROBOT_SHELLS]
    if unknown:
        raise ValueError(f"unknown FMU {unknown[0]!r} for a robot; expected {list(ROBOT_SHELLS)}")
    done = []
    if "python" in kinds:
        shells = robot_shells(robot)
        precompile([shells[n] for n in names])
        done += [build_fmu(shells[n], out, force) for n in names]
    if "native" in kinds:
        from fmus.native.build import build_models
        from fmus.native.models import robot_models

        models = robot_models(robot)
        done += build_models([models[n] for n in names], out, force)
    return done
