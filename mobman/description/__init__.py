"""Robots as data: a URDF and a robot file naming its joint groups.

:mod:`mobman.description.robot_file` loads and checks a robot file (:class:`RobotFile`),
:mod:`mobman.description.package_path` resolves ``package://`` URIs as ROS and Pinocchio do,
:mod:`mobman.description.urdf_prepare` writes the URDF a simulator loads (meshes resolved, held
joints welded), and :mod:`mobman.description.inspect` reads a URDF's joints, limits and masses and
proposes groups. Pure Python: no simulator, no bus.
"""

from mobman.description.package_path import package_path, resolve_package_uri
from mobman.description.robot_file import (
    ArmGroup,
    DiffDriveGroup,
    Group,
    RobotFile,
    load_robot_file,
    packaged_robot_names,
)

__all__ = [
    "ArmGroup",
    "DiffDriveGroup",
    "Group",
    "RobotFile",
    "load_robot_file",
    "package_path",
    "packaged_robot_names",
    "resolve_package_uri",
]
