"""Imports the built-in controller modules, which register their types."""

from mobman.control import (  # noqa: F401
    backstepping,
    cartesian_goal,
    computed_torque,
    effort_forward,
    gravity_hold,
    joint_trajectory,
    linearization,
    whole_body_reach,
)
