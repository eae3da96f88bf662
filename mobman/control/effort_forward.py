"""``effort_forward``: forwards an effort reference to the joints, with a command timeout.

The thesis drives the base open loop with ROS's ``JointEffortController`` (§5.2). That controller
(and ros2_controllers' forward controllers) holds the last command forever; this one holds it for
``command_timeout_s`` of **simulation** time and then commands zero effort, so a dead publisher
cannot leave torques on the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobman.control.interface import (
    Controller,
    FloatArray,
    JointStateView,
    per_joint,
    register_controller_type,
)
from mobman.errors import ControllerError
from mobman.msgs.types import EffortReference

__all__ = ["EffortForwardParams", "EffortForwardController"]


@dataclass(frozen=True)
class EffortForwardParams:
    """Parameters of ``effort_forward``.

    Attributes:
        joints: Joints commanded (required).
        command_timeout_s: Age [s, sim time] after which a reference is dropped and zero effort
            commanded; ``inf`` holds forever (ros2_controllers' behaviour).
        effort_limits: |effort| limit per joint [N·m] (one number or one per joint); ``inf``: none.
    """

    joints: tuple[str, ...] = ()
    command_timeout_s: float = 0.5
    effort_limits: float | tuple[float, ...] = math.inf

    def __post_init__(self) -> None:
        if not self.command_timeout_s > 0.0:
            raise ValueError(f"command_timeout_s must be > 0 s, got {self.command_timeout_s}")


class EffortForwardController(Controller):
    """Forwards :class:`EffortReference` efforts; zero before the first and after a timeout.

    Status: ``age_s`` (age of the reference, −1 when none), ``timed_out`` (1/0), ``saturated``
    (number of clamped joints).
    """

    type_name = "effort_forward"
    description = "forwards EffortReference efforts to the joints; zero after command_timeout_s"
    reference_type = EffortReference
    params_type = EffortForwardParams

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._effort: FloatArray = np.zeros(0)
        self._limits: FloatArray = np.zeros(0)
        self._stamp_s: float | None = None

    @property
    def status_names(self) -> tuple[str, ...]:
        """Age of the effort command [s], whether it timed out, and how many joints saturated."""
        return ("age_s", "timed_out", "saturated")

    def on_configure(self, params: EffortForwardParams) -> None:
        """Check the limits; start with zero efforts and no command."""
        self._limits = self._check_limits(params)
        self._effort = np.zeros(len(self.joints))
        self._stamp_s = None

    def _check_limits(self, params: EffortForwardParams) -> FloatArray:
        limits = per_joint(params.effort_limits, len(self.joints), "effort_limits", allow_inf=True)
        if np.any(limits <= 0.0):
            raise ControllerError(
                "effort_limits must be > 0", hint="give positive limits [N·m]", key="effort_limits"
            )
        return limits

    def on_parameters(self, old: EffortForwardParams, new: EffortForwardParams) -> None:
        """Take new effort limits."""
        self._limits = self._check_limits(new)

    def on_activate(self, state: JointStateView) -> None:
        """Forget any earlier command: zero efforts until one arrives."""
        self._effort[:] = 0.0
        self._stamp_s = None

    def accept_reference(
        self, reference: EffortReference, t_s: float, state: JointStateView
    ) -> None:
        """Take the efforts [N·m] in the reference's joint order and when they came."""
        order = self.joint_order(reference.names)
        effort = np.asarray(reference.effort, dtype=np.float64)
        self._effort = effort if order is None else effort[order]
        self._stamp_s = t_s

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """The last efforts, clamped; zero before the first command and once it is older than its timeout."""
        self.select(state)  # checks the joints are present
        if self._stamp_s is None:
            return np.zeros(len(self.joints)), (-1.0, 0.0, 0.0)
        age = t_s - self._stamp_s
        if age > self.params.command_timeout_s:
            return np.zeros(len(self.joints)), (age, 1.0, 0.0)
        out = np.clip(self._effort, -self._limits, self._limits)
        saturated = float(np.count_nonzero(out != self._effort))
        return out, (age, 0.0, saturated)


register_controller_type(EffortForwardController.type_name, EffortForwardController)
