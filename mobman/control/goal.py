"""When is a goal reached: errors within tolerance and the robot still, held for a settle time.

A controller that drives to a goal (``nonsmooth_backstepping``, ``computed_torque``,
``joint_trajectory``, ``cartesian_goal``) decides on every update whether the robot is *within*
its goal region: every error within its tolerance and the robot (nearly) still, with the
tolerances as the controller's parameters. :class:`GoalMonitor` turns that per-update verdict
into the ``goal_reached`` flag of ``ControllerStatus``: it is raised once *within* has held
without a break for ``settle_time_s`` of simulation time, and lowered as soon as it stops
holding, or when a new goal arrives. The settle time is in simulation seconds, not in updates
or status samples, so neither the controller's update rate nor the host's status decimation
changes when a goal counts as reached, and a paused simulator never reaches one.
"""

from __future__ import annotations

import math

__all__ = ["GoalMonitor", "check_goal_tolerances"]


class GoalMonitor:
    """The settle rule of the ``goal_reached`` flag (module docstring). Pure; no I/O.

    Attributes:
        reached: Whether the goal is reached after the last :meth:`update`.
        within_since_s: Simulation time [s] from which the robot has been within the goal
            region without a break (``None`` when it is not within).
    """

    def __init__(self) -> None:
        self.reached = False
        self.within_since_s: float | None = None

    def reset(self) -> None:
        """Forget the past (a new goal, an activation): not reached, not within."""
        self.reached = False
        self.within_since_s = None

    def update(self, t_s: float, within: bool, settle_time_s: float) -> bool:
        """Take one update's verdict and return whether the goal is reached.

        Args:
            t_s: Simulation time of the update [s].
            within: Whether every error is within its tolerance and the robot is still, now.
            settle_time_s: How long [s, simulation time] ``within`` must hold without a break.

        Returns:
            True once ``within`` has held for at least ``settle_time_s`` (0: at once), False
            otherwise.
        """
        if not within or not math.isfinite(t_s):
            self.within_since_s = None
            self.reached = False
            return False
        if self.within_since_s is None or t_s < self.within_since_s:
            self.within_since_s = t_s
        self.reached = t_s - self.within_since_s >= settle_time_s
        return self.reached


def check_goal_tolerances(**values: float) -> None:
    """Check goal-region parameters: tolerances finite and > 0, settle times finite and >= 0.

    Args:
        values: Parameter name → value; names ending in ``settle_time_s`` may be 0.

    Raises:
        ValueError: A value out of range (the message names the parameter).
    """
    for key, value in values.items():
        minimum_ok = value >= 0.0 if key.endswith("settle_time_s") else value > 0.0
        if not (math.isfinite(value) and minimum_ok):
            bound = ">= 0" if key.endswith("settle_time_s") else "> 0"
            raise ValueError(f"{key} must be a finite number {bound}, got {value}")
