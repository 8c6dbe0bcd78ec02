"""The robot a Python FMU was built for (``robocosim build-fmus --robot FILE``).

A RobotPlant or TrajectoryController FMU built for one robot carries that robot beside the FMU's
script, in its resources: ``embedded_robot.toml`` (:func:`plant.catalog.save_robot`) for a robot
file, or ``embedded_robot.urdf`` (the URDF as given) with its tip link in ``embedded_robot.tip``.
Its shell reads the file when the script is imported, so that the FMU's ports are sized to the
robot (:func:`fmus.controller_ports.robot_specs`), and the ``robot`` parameter's default, the
robot's name, means that robot. Without the file (the FMUs of ``make fmus``, or the checkout
itself) the shells are the 6-joint FMUs of the catalog.

Examples
--------
A folder without the file has no embedded robot; with it, the robot is the one written, and its
name wins over the catalog:

>>> import tempfile
>>> from plant.catalog import load_robot, save_robot
>>> with tempfile.TemporaryDirectory() as folder:
...     print(embedded_robot(folder))
...     _ = save_robot(load_robot("planar2"), Path(folder) / EMBEDDED_ROBOT)
...     robot = embedded_robot(folder)
...     print(robot.name, robot.n, resolve_robot("planar2", robot) is robot)
None
planar2 2 True
"""

from __future__ import annotations

from pathlib import Path

#: File name of the embedded robot in an FMU's resources (beside the shell's script).
EMBEDDED_ROBOT = "embedded_robot.toml"
#: File name of an embedded URDF robot, and of its tip link's name.
EMBEDDED_URDF, EMBEDDED_TIP = "embedded_robot.urdf", "embedded_robot.tip"


def embedded_files(robot) -> dict[str, bytes]:
    """The files that embed ``robot`` in an FMU's resources (read back by :func:`embedded_robot`).

    Parameters
    ----------
    robot : plant.robot.Robot or plant.chain_robot.ChainRobot
        The robot; a URDF robot (``urdf_path`` set) is embedded as its URDF and tip link.

    Returns
    -------
    dict of str to bytes
        File name -> content.
    """
    urdf = getattr(robot, "urdf_path", None)
    if urdf:
        return {EMBEDDED_URDF: Path(urdf).read_bytes(), EMBEDDED_TIP: robot.tip.encode()}
    import tomli_w

    from plant.catalog import robot_to_data

    return {EMBEDDED_ROBOT: tomli_w.dumps(robot_to_data(robot)).encode()}


def chain_spec(robot):
    """The structure spec the function builders get for ``robot``.

    Parameters
    ----------
    robot : plant.robot.Robot or plant.chain_robot.ChainRobot
        The robot.

    Returns
    -------
    int or plant.structure.ChainStructure
        The joint count for a DH robot (the catalog's functions), else its structure.
    """
    structure = robot.structure
    return robot.n if structure.kind == "dh" else structure


def embedded_robot(folder: str | Path):
    """The robot embedded in ``folder`` (:func:`embedded_files`), or ``None`` when there is none.

    Parameters
    ----------
    folder : str or pathlib.Path
        The folder of the FMU's script (its resources).

    Returns
    -------
    plant.robot.Robot or None
        The embedded robot.

    Raises
    ------
    ValueError
        When the file exists but is no valid robot file (the message names it).
    """
    from plant.catalog import load_robot

    folder = Path(folder)
    if (folder / EMBEDDED_URDF).is_file():
        tip = (folder / EMBEDDED_TIP).read_text().strip()
        return load_robot(folder / EMBEDDED_URDF, tip=tip)
    path = folder / EMBEDDED_ROBOT
    if not path.is_file():
        return None
    return load_robot(path)


def resolve_robot(name_or_path: str, embedded):
    """The robot a ``robot`` parameter names: the embedded one by its name, else the catalog's
    or a robot file (:func:`plant.catalog.load_robot`).

    Parameters
    ----------
    name_or_path : str
        The parameter's value.
    embedded : plant.robot.Robot or None
        The FMU's embedded robot (:func:`embedded_robot`).

    Returns
    -------
    plant.robot.Robot
        The robot.

    Raises
    ------
    ValueError
        When it is neither the embedded robot, a catalog name nor a readable robot file.
    """
    if embedded is not None and name_or_path == embedded.name:
        return embedded
    from plant.catalog import load_robot

    return load_robot(name_or_path)
