"""Scenarios on any robot file: hold an arm against gravity, move it along a joint trajectory.

Both run the robot file's simulator and one generated controller host per group
(:func:`mobman.control.generate.controllers_for_robot`, ``python -m services.ctrl``) in lockstep,
with the arm starting at its group's initial pose (:meth:`RobotFile.initial_pose`) and a base's
wheels unclaimed (zero effort: it stands where it is). Holding the base with its pose controller
instead shakes the arm: on the TIAGo the held arm drifted 0.040 rad in 10 s with
``base_backstepping`` active at its activation pose, 1.3e-4 rad with the wheels free.

* :func:`run_hold`: ``<group>_hold`` (gravity compensation + inertia-scaled PD about the
  activation pose) for ``seconds``; ``max_drift_rad`` is the largest |q(t) − q(0)| over the joints.
* :func:`run_trajectory`: ``<group>_trajectory`` (computed torque along a ruckig trajectory, limits
  from the URDF) to a target; ``final_joint_error_rad`` is max |q_goal − q| at the end,
  ``max_tracking_error_rad`` the largest |q_r(t) − q(t)| along the way.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.control.generate import controllers_yaml, host_of_group
from mobman.description import ArmGroup, RobotFile, load_robot_file
from mobman.msgs import ControllerStatus, JointEffortCommand, JointTarget
from mobman.scenarios.harness import (
    HostSpec,
    Stack,
    claims_for,
    command_rows,
    joint_rows,
    status_table,
)

__all__ = ["arm_group", "plot", "robot_stack", "run_hold", "run_trajectory"]


def arm_group(robot: RobotFile, group: str | None) -> ArmGroup:
    """The arm group ``group`` of ``robot`` (its only arm when None).

    Raises:
        ValueError: No such arm group, or several and none named.
    """
    arms = robot.arms
    if group is None:
        if len(arms) != 1:
            names = ", ".join(a.name for a in arms) or "none"
            raise ValueError(f"robot {robot.name} has arm groups {names}: name one with --group")
        return arms[0]
    g = robot.groups.get(group)
    if not isinstance(g, ArmGroup):
        names = ", ".join(a.name for a in arms) or "none"
        raise ValueError(f"{group!r} is no arm group of robot {robot.name} (arms: {names})")
    return g


def robot_stack(
    robot: RobotFile,
    spec: str | Path,
    controllers: dict[str, str],
    *,
    log_dir: Path | None = None,
    host_args: tuple[str, ...] = ("--status-every", "1", "--no-preload"),
) -> Stack:
    """A lockstep stack of ``robot``: its simulator and one generated host per group.

    Args:
        robot: The robot file.
        spec: How it was named (its path, or a packaged name).
        controllers: Group → the controller its host activates and the claim table gives its
            joints (groups not named get a host with nothing active).
        log_dir: Where the logs and the generated ``controllers.yaml`` go.
        host_args: More options of every host.
    """
    stack = Stack(str(robot.path or spec), [], {}, log_dir=log_dir)
    assert stack.log_dir is not None
    stack.log_dir.mkdir(parents=True, exist_ok=True)
    config = stack.log_dir / f"controllers_{robot.name}.yaml"
    config.write_text(controllers_yaml(robot))
    where = str(robot.path or spec)
    stack.hosts = [
        HostSpec(
            "services.ctrl",
            host_of_group(g.name),
            (controllers[g.name],) if g.name in controllers else (),
            config,
            ("--robot", g.name, "--robot-file", where, *host_args),
        )
        for g in robot.groups.values()
        if g.name in controllers
    ]
    for group, controller in controllers.items():
        stack.claims.update(claims_for(controller, robot.group(group).actuated))
    return stack


def _run(
    robot_spec: str | Path,
    group: str | None,
    controller_suffix: str,
    seconds: float,
    target: tuple[float, ...] | None,
    log_dir: Path | None,
) -> tuple[RobotFile, ArmGroup, dict[str, Any]]:
    robot = load_robot_file(robot_spec)
    arm = arm_group(robot, group)
    controller = f"{arm.name}_{controller_suffix}"
    stack = robot_stack(robot, robot_spec, {arm.name: controller}, log_dir=log_dir)
    start = robot.initial_pose(arm.name)
    with stack as s:
        s.set_initial_state(dict(zip(arm.joints, (float(v) for v in start))))
        states = s.joint_states(arm.name)
        commands = s.collect(s.keys.effort_command(arm.name, controller), JointEffortCommand)
        status = s.collect(s.keys.status(arm.name, controller), ControllerStatus)
        s.step(1)
        if target is not None:
            s.publish(
                s.keys.reference(arm.name, controller),
                JointTarget(names=arm.joints, position=target),
            )
            time.sleep(0.05)
        left = max(1, int(round(seconds * 1000)))
        while left > 0:  # drain each chunk: undrained channels stall the publishers
            n = min(2000, left)
            s.step(n)
            left -= n
            states.messages()
            commands.messages()
            status.messages()
        time.sleep(0.1)
        t, q, qd, _ = joint_rows(states.messages(), arm.joints)
        cmd = command_rows(commands.messages(), arm.joints)
        st = status_table(status.messages())
    data = {"t": t, "q": q, "qd": qd, "commands": cmd, "status": st, "start": np.array(start)}
    return robot, arm, {**data, "joints": arm.joints}


def _common(robot: RobotFile, arm: ArmGroup, scenario: str, data: dict[str, Any]) -> dict[str, Any]:
    cmd, st = data["commands"], data["status"]
    limits = np.array([robot.effort_limits[j] for j in arm.joints])
    max_effort = np.abs(cmd[:, 1:]).max(axis=0) if len(cmd) else np.zeros(len(arm.joints))
    return {
        "scenario": scenario,
        "robot": robot.name,
        "group": arm.name,
        "joints": list(arm.joints),
        "start_rad": [float(v) for v in data["start"]],
        "final_joint_position_rad": [float(v) for v in data["q"][-1]],
        "max_abs_effort_nm": [float(v) for v in max_effort],
        "effort_limit_nm": [float(v) for v in limits],
        "saturated_updates": int(np.count_nonzero(st.get("saturated", np.zeros(0)) > 0)),
        "status_ok": bool(st["ok"].all()) if len(st.get("ok", ())) else False,
        "duration_s": float(data["t"][-1] - data["t"][0]) if len(data["t"]) else 0.0,
    }


def run_hold(
    robot: str | Path,
    group: str | None = None,
    *,
    seconds: float = 10.0,
    log_dir: Path | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Hold the arm at its initial pose for ``seconds`` (module docstring); returns (summary, data)."""
    rf, arm, data = _run(robot, group, "hold", seconds, None, log_dir)
    q = data["q"]
    drift = np.abs(q - q[0]) if len(q) else np.zeros((0, len(arm.joints)))
    summary = _common(rf, arm, "hold", data)
    summary.update(
        {
            "max_drift_rad": float(drift.max()) if drift.size else float("nan"),
            "max_drift_per_joint_rad": [float(v) for v in drift.max(axis=0)] if drift.size else [],
        }
    )
    return summary, data


def run_trajectory(
    robot: str | Path,
    target: tuple[float, ...],
    group: str | None = None,
    *,
    settle_s: float = 2.0,
    log_dir: Path | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Move the arm from its initial pose to ``target`` [rad] (module docstring); returns (summary, data).

    Raises:
        ValueError: ``target`` does not have one value per joint of the group.
    """
    from mobman.control.joint_trajectory import RAMP_TIME_S, plan_trajectory

    rf = load_robot_file(robot)
    arm = arm_group(rf, group)
    if len(target) != len(arm.joints):
        raise ValueError(
            f"--to gives {len(target)} positions for the {len(arm.joints)} joints {arm.joints}"
        )
    urdf = rf.urdf
    vmax = np.array([urdf.joint[j].velocity for j in arm.joints])
    z = np.zeros(len(arm.joints))
    duration = plan_trajectory(
        np.array(rf.initial_pose(arm.name)),
        z,
        z,
        np.array(target),
        z,
        z,
        vmax,
        vmax / RAMP_TIME_S,
        10 * vmax / RAMP_TIME_S,
    ).duration
    rf, arm, data = _run(robot, group, "trajectory", duration + settle_s, tuple(target), log_dir)
    st = data["status"]
    errors = (
        np.column_stack([st[f"error_{j}"] for j in arm.joints])
        if f"error_{arm.joints[0]}" in st
        else np.zeros((0, 1))
    )
    summary = _common(rf, arm, "trajectory", data)
    final = np.abs(np.asarray(target) - data["q"][-1])
    summary.update(
        {
            "target_rad": [float(v) for v in target],
            "planned_duration_s": float(duration),
            "final_joint_error_rad": float(final.max()),
            "final_joint_error_per_joint_rad": [float(v) for v in final],
            "max_tracking_error_rad": float(np.abs(errors).max()) if errors.size else float("nan"),
        }
    )
    return summary, data


def plot(data: dict[str, Any], directory: Path, tag: str = "arm") -> list[Path]:
    """Joint positions and commanded efforts of the arm."""
    from mobman.scenarios.plotting import line_plot

    t, q, cmd, joints = data["t"], data["q"], data["commands"], data["joints"]
    return [
        line_plot(
            directory / f"{tag}_positions.png",
            t,
            {j: q[:, i] for i, j in enumerate(joints)},
            xlabel="t [s]",
            ylabel="q [rad]",
            title=f"{tag}: joint positions",
        ),
        line_plot(
            directory / f"{tag}_efforts.png",
            cmd[:, 0],
            {j: cmd[:, 1 + i] for i, j in enumerate(joints)},
            xlabel="t [s]",
            ylabel="τ [N·m]",
            title=f"{tag}: commanded efforts",
        ),
    ]
