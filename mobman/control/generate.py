"""The controllers a robot file gets when its user writes none: one host per group.

:func:`controllers_for_robot` returns the mapping of a ``controllers.yaml``
(:mod:`mobman.control.config`) for any robot file, so ``mobman up --robot robot.yaml`` and the
scenarios run a robot nobody configured. Every group gets a host ``<group>_ctrl``:

* an arm group: ``<group>_effort`` (``effort_forward``), ``<group>_hold`` (``gravity_hold``,
  active at start), ``<group>_computed_torque``, ``<group>_trajectory`` (``joint_trajectory``,
  velocity limits from the URDF) and ``<group>_cartesian`` (``cartesian_goal``: numerical IK in
  the URDF's root frame), falling back to the hold;
* a ``diff_drive`` group: ``<group>_effort`` (active at start), ``<group>_linearizing`` and
  ``<group>_backstepping`` (``nonsmooth_backstepping``), falling back to the effort controller;
* a robot with one ``diff_drive`` group and one ``arm`` group, both halves of the whole-body reach
  (:mod:`mobman.control.whole_body_reach`, switched in together): ``<base>_reach``
  (``whole_body_reach_base``, constant K's of the URDF, falling back to the base's effort
  controller) and ``<arm>_reach`` (``whole_body_reach_arm``, computed torque at
  :data:`REACH_ARM_KP` / :data:`REACH_ARM_KD`, falling back to the arm's hold).

Effort limits come from the robot file (the URDF's unless it overrides them); gains are the
types' defaults. A user's own ``controllers.yaml`` replaces all of this.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import yaml

if TYPE_CHECKING:
    from mobman.description import RobotFile

__all__ = ["controllers_for_robot", "controllers_yaml", "host_of_group"]

#: ωn of the generated gravity holds [rad/s] (GravityHoldParams: the PD is ωn² D_ii, 2 ζ ωn D_ii).
HOLD_NATURAL_FREQUENCY_RAD_S = 30.0
#: controller_manager.update_rate of the generated configuration [Hz] (the simulator's tick).
UPDATE_RATE_HZ = 1000
#: Computed-torque gains of the generated ``<arm>_reach`` (ωn = 20 rad/s, ζ = 1, as the Twil +
#: WAM's ``wam_reach``; the generated holds run at ωn = 30 rad/s on the same models).
REACH_ARM_KP = 400.0
REACH_ARM_KD = 40.0


def host_of_group(group: str) -> str:
    """The controller host of a group: ``<group>_ctrl``."""
    return f"{group}_ctrl"


def controllers_for_robot(robot: RobotFile) -> dict[str, Any]:
    """The ``controllers.yaml`` mapping of ``robot`` (module docstring)."""
    out: dict[str, Any] = {"controller_manager": {"update_rate": UPDATE_RATE_HZ}}
    for g in robot.arms:
        host = host_of_group(g.name)
        limits = [robot.effort_limits[j] for j in g.joints]
        common = {"robot": g.name, "host": host, "joints": list(g.joints)}
        out[f"{g.name}_effort"] = {
            **common,
            "type": "effort_forward",
            "params": {"command_timeout_s": 0.5, "effort_limits": limits},
        }
        out[f"{g.name}_hold"] = {
            **common,
            "type": "gravity_hold",
            "params": {
                "model": "pinocchio",
                "natural_frequency_rad_s": HOLD_NATURAL_FREQUENCY_RAD_S,
            },
            "active": True,
        }
        out[f"{g.name}_computed_torque"] = {
            **common,
            "type": "computed_torque",
            "params": {"model": "pinocchio"},
            "fallback_controllers": [f"{g.name}_hold"],
        }
        out[f"{g.name}_trajectory"] = {
            **common,
            "type": "joint_trajectory",
            "params": {"model": "pinocchio"},
            "fallback_controllers": [f"{g.name}_hold"],
        }
        out[f"{g.name}_cartesian"] = {
            **common,
            "type": "cartesian_goal",
            "params": {"model": "pinocchio"},
            "fallback_controllers": [f"{g.name}_hold"],
        }
    for b in robot.bases:
        host = host_of_group(b.name)
        limits = [robot.effort_limits[j] for j in b.wheels]
        common = {"robot": b.name, "host": host, "joints": list(b.wheels)}
        out[f"{b.name}_effort"] = {
            **common,
            "type": "effort_forward",
            "params": {"command_timeout_s": 0.5, "effort_limits": limits},
            "active": True,
        }
        out[f"{b.name}_linearizing"] = {
            **common,
            "type": "linearizing",
            "params": {"effort_limits": limits},
            "fallback_controllers": [f"{b.name}_effort"],
        }
        out[f"{b.name}_backstepping"] = {
            **common,
            "type": "nonsmooth_backstepping",
            "params": {"effort_limits": limits},
            "fallback_controllers": [f"{b.name}_effort"],
        }
    if len(robot.bases) == 1 and len(robot.arms) == 1:
        b, g = robot.bases[0], robot.arms[0]
        out[f"{b.name}_reach"] = {
            "robot": b.name,
            "host": host_of_group(b.name),
            "joints": list(b.wheels),
            "type": "whole_body_reach_base",
            "params": {
                "effort_limits": [robot.effort_limits[j] for j in b.wheels],
                "gain_schedule": False,
            },
            "fallback_controllers": [f"{b.name}_effort"],
        }
        out[f"{g.name}_reach"] = {
            "robot": g.name,
            "host": host_of_group(g.name),
            "joints": list(g.joints),
            "type": "whole_body_reach_arm",
            "params": {"model": "pinocchio", "kp": REACH_ARM_KP, "kd": REACH_ARM_KD},
            "fallback_controllers": [f"{g.name}_hold"],
        }
    return out


def controllers_yaml(robot: RobotFile) -> str:
    """:func:`controllers_for_robot` as YAML text, with a header saying where it came from."""
    head = (
        f"# Controllers generated for robot {robot.name} ({robot.path or robot.urdf_path}):\n"
        "# one host <group>_ctrl per group (mobman.control.generate). Edit and pass it with\n"
        "# --controllers to change gains or limits.\n"
    )
    return head + yaml.safe_dump(controllers_for_robot(robot), sort_keys=False)
