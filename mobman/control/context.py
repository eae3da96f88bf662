"""What a controller is told about where it runs: :class:`ControllerContext`.

The host hands each controller one at configure (ros2_control gives its controllers the robot
description and the node the same way): the robot file and the group the controller commands,
the host's odometry when its group is a base, the control period and a logger. Controllers build
their models and default limits from it; nothing is injected by inspecting their signatures.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mobman.description import ArmGroup, DiffDriveGroup, RobotFile

__all__ = ["ControllerContext"]


@dataclass(frozen=True)
class ControllerContext:
    """Where a controller runs.

    Attributes:
        robot: The robot file of the robot (None: a controller configured outside a stack, with
            its models given or named in its parameters).
        group: The group (bus robot) whose joints it commands.
        odometry: The host's odometry of its base group (None: no base, or no odometry).
        robot_description: The host's ``--robot-description`` (a ``robots/`` file name or a
            path; ros2_control's ``robot_description``): the URDF as simulated, from which a
            controller whose parameters name no ``urdf`` builds its model ('' = none given).
        period_s: The control period [s].
        logger: Where it logs.
    """

    robot: RobotFile | None = None
    group: str = ""
    odometry: Any = None
    robot_description: str = ""
    period_s: float = 0.001
    logger: logging.Logger = field(default_factory=lambda: logging.getLogger("mobman.control"))

    def arm(self) -> ArmGroup | None:
        """The controller's group when it is an arm of the robot file (else None)."""
        from mobman.description import ArmGroup

        if self.robot is None or self.group not in self.robot.groups:
            return None
        g = self.robot.groups[self.group]
        return g if isinstance(g, ArmGroup) else None

    def base(self) -> DiffDriveGroup | None:
        """The controller's group when it is a differential-drive base (else None)."""
        from mobman.description import DiffDriveGroup

        if self.robot is None or self.group not in self.robot.groups:
            return None
        g = self.robot.groups[self.group]
        return g if isinstance(g, DiffDriveGroup) else None

    def description_with(self, joints: tuple[str, ...]) -> str:
        """The robot description if its URDF has every one of ``joints`` (else '')."""
        if not self.robot_description or not joints:
            return ""
        from pathlib import Path

        from mobman.description.urdf import read_urdf
        from mobman.errors import ModelError
        from mobman.resources import robots_dir

        path = Path(self.robot_description)
        if not path.is_absolute():
            path = robots_dir() / path
        try:
            names = read_urdf(path).joint
        except ModelError:
            return ""
        return self.robot_description if all(j in names for j in joints) else ""

    def urdf_joint_limits(self, joints: tuple[str, ...]) -> dict[str, Any] | None:
        """The URDF's joints (:class:`mobman.description.urdf.UrdfJoint`) for ``joints``, if all known."""
        if self.robot is None:
            return None
        urdf = self.robot.urdf
        if not all(j in urdf.joint for j in joints):
            return None
        return {j: urdf.joint[j] for j in joints}
