"""Scenario ``reach``: an arm's tool to a world-frame point, base and arm moving together.

Issue 18, "tasks in the world frame" (an extension: thesis chapter 6). On the ``twil_wam`` world
the base starts at the world's origin (so the odom frame is the world) with the arm at its
``initial`` pose; both halves of the whole-body law (:mod:`mobman.control.whole_body_reach`) run
at once: ``twil_reach`` (twil_ctrl, the wheels) and ``wam_reach`` (wam_ctrl, the seven arm joints),
given the same ``point_in_world_m`` through ``set_parameters`` before the first tick. The law is
resolved rate on the whole-body Jacobian of eqs. (190)–(192) with a weighted damped
pseudo-inverse; the base only ever gets a unicycle velocity (v, ω), tracked through the
feedback linearization (195) with K's scheduled on the arm; the arm integrates its q̇ and tracks
it with computed torque (257).

Measured in **ground truth**: the tool position in the world is the chassis's 6-DOF ground truth
(``twil/base_state``, the simulator's ``publish_base_state``: position and orientation of
``twil_base_link``) composed with the arm's forward kinematics (192) at the measured joint angles
(:meth:`mobman.models.mobile_manipulator.MobileManipulator.tool_in_world_6dof`; equal to PyBullet's
``wam_tool`` link within 1e-5 m, measured 8e-8 m, ``tests/test_models_mobile_manipulator.py``).
``tool_error_world_level_m`` is the same with the planar ground truth (``twil/ground_truth``,
level at the wheel radius, as (191)): it ignores the chassis's pitch and roll on its wheels and
castor, which moved the tool by up to 3.7 mm in that test. ``tool_error_world_m`` is the final
distance to the point; also the time from which the error
stays below ``tolerance_m`` (``time_to_converge_s``), the final base pose, the odometry's drift
(controllers' pose against ground truth), the lateral (non-holonomic) slip speed of the base
in ground truth, and efforts against the limits.

**Any robot file** (``run(..., robot=FILE)``, ``mobman scenario reach --robot FILE``) with one
``diff_drive`` and one ``arm`` group: the generated ``<base>_reach`` and ``<arm>_reach``
(:func:`mobman.control.generate.controllers_for_robot`) in one host per group
(:func:`mobman.scenarios.any_robot.robot_stack`), the root link at the world's origin, the arm
at its group's initial pose, the odom frame's origin where the base frame (the floor below the
axle centre) starts. The ground truth is the root link's 6-DOF pose (``<base>/base_state``)
composed with the arm's FK of the URDF
(:class:`~mobman.models.mobile_arm_kinematics.MobileArmKinematics`). Measured on the TIAGo
(lockstep, colocated; the arm from its tucked pose, its law's nominal the middle of its joint
ranges): (2.0, 0.2, 0.9) 2.3 mm, (1.5, 0.3, 0.8) 3.2 mm, (1.5, −0.3, 0.8) 4.8 mm, converged
within 5 mm after 9–12 s, the controllers' own error 0.2–0.3 mm: the rest is the odometry's
drift. PyBullet stands each of the TIAGo's cylinder wheels on one rim (the right wheel on its
outer, the left on its inner one: the contact points 19 mm right of the axle centre), so the base
turns about a point its odometry does not know and drifts 19 mm per radian of net turning:
points that need the base to turn more than about 0.25 rad end beyond 5 mm in ground truth with
the controllers at the point (the Twil's spherical wheels touch in their mid-plane).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mobman.models.differential_drive import wrap_angle
from mobman.msgs import BasePose, BaseState, ControllerStatus, JointEffortCommand
from mobman.scenarios.harness import (
    TWIL_WHEELS,
    WAM_JOINTS,
    Stack,
    claims_for,
    command_rows,
    joint_rows,
    pose_rows,
    status_table,
    twil_host,
    wam_host,
)
from mobman.scenarios.plotting import line_plot

BASE = "twil_reach"
ARM = "wam_reach"
#: The default point (x, y, z) [m] in the world: 2 m ahead and to the left, 0.9 m high.
POINT = (2.0, 1.0, 0.9)
#: The main job's points: in front, beside and behind the robot, at different heights (the
#: arm alone reaches about 1 m from its shoulder, 0.36 m behind the axle).
JOB_POINTS: tuple[tuple[float, float, float], ...] = (
    (2.5, 0.5, 0.8),
    (0.0, 2.0, 1.2),
    (-2.0, -1.0, 0.6),
)


@dataclass
class _Setup:
    """One run's stack and what it names: the robots, controllers, hosts and joints."""

    stack: Stack
    base: str
    arm: str
    base_controller: str
    arm_controller: str
    base_host: str
    arm_host: str
    wheels: tuple[str, ...]
    arm_joints: tuple[str, ...]
    initial: dict[str, float]
    law: dict[str, Any] = field(default_factory=dict)
    robot_file: str = ""
    arm_effort_limit_nm: tuple[float, ...] = ()


def _thesis(placement: str | None, log_dir: Path | None) -> _Setup:
    """The Twil + WAM of the thesis's configuration (``twil_reach``, ``wam_reach``)."""
    from mobman.control.whole_body_reach import NOMINAL_ARM_RAD

    stack = Stack(
        "twil_wam",
        [
            twil_host(BASE, args=("--status-every", "20", "--robot-description", "twil_wam.urdf")),
            wam_host(ARM, args=("--status-every", "20")),
        ],
        {**claims_for(BASE, TWIL_WHEELS), **claims_for(ARM, WAM_JOINTS)},
        log_dir=log_dir,
        sim_args=["--set", "publish_base_state=true"],  # the tool's ground truth in 6 DOF
        **({"placement": placement} if placement else {}),
    )
    initial = dict(zip(WAM_JOINTS, (float(v) for v in NOMINAL_ARM_RAD)))
    return _Setup(
        stack, "twil", "wam", BASE, ARM, "twil_ctrl", "wam_ctrl", TWIL_WHEELS, WAM_JOINTS, initial
    )


def _robot_file(robot: str | Path, placement: str | None, log_dir: Path | None) -> _Setup:
    """A robot file with one base and one arm group: its generated ``<group>_reach`` controllers.

    Raises:
        ValueError: The robot file has not exactly one ``diff_drive`` and one ``arm`` group.
    """
    from mobman.control.generate import host_of_group
    from mobman.description import load_robot_file
    from mobman.scenarios.any_robot import robot_stack

    rf = load_robot_file(robot)
    if len(rf.bases) != 1 or len(rf.arms) != 1:
        raise ValueError(
            f"robot {rf.name} has {len(rf.bases)} diff_drive and {len(rf.arms)} arm groups: "
            "the reach needs one of each"
        )
    base, arm = rf.bases[0], rf.arms[0]
    controllers = {base.name: f"{base.name}_reach", arm.name: f"{arm.name}_reach"}
    stack = robot_stack(
        rf, robot, controllers, log_dir=log_dir, host_args=("--status-every", "20", "--no-preload")
    )
    stack.sim_args = ["--set", "publish_base_state=true"]  # the root link's 6-DOF ground truth
    if placement:
        stack.placement = placement
    # the base starts with its root link at the world's origin: the odom frame's origin is the
    # base frame's (the floor point below the axle centre) there
    odom = _kinematics_of(str(rf.path or robot)).base_pose_of_root((0.0, 0.0, 0.0))
    return _Setup(
        stack,
        base.name,
        arm.name,
        controllers[base.name],
        controllers[arm.name],
        host_of_group(base.name),
        host_of_group(arm.name),
        base.wheels,
        arm.joints,
        dict(zip(arm.joints, (float(v) for v in rf.initial_pose(arm.name)))),
        {"odom_in_world": list(odom)},
        str(rf.path or robot),
        tuple(rf.effort_limits[j] for j in arm.joints),
    )


def run(
    point: tuple[float, float, float] = POINT,
    *,
    duration_s: float = 30.0,
    tolerance_m: float = 0.005,
    settle_s: float = 1.0,
    chunk_ticks: int = 500,
    log_dir: Path | None = None,
    placement: str | None = None,
    parameters: dict[str, Any] | None = None,
    robot: str | Path | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run the reach to ``point`` (world frame, metres); returns (summary, data).

    Stops ``settle_s`` after both controllers report ``goal_reached`` (their own tolerance, on
    the odometry), or at ``duration_s`` of simulated time. ``parameters`` are extra law
    parameters for both halves (:class:`~mobman.control.whole_body_reach.ReachLawParams`).

    ``robot``: a robot file (path or packaged name) with one ``diff_drive`` and one ``arm`` group
    to run instead of the thesis's Twil + WAM: its generated ``<base>_reach`` and ``<arm>_reach``
    (:func:`mobman.control.generate.controllers_for_robot`) in a stack of
    :func:`mobman.scenarios.any_robot.robot_stack`, the base's root link at the world's origin,
    the arm at its group's initial pose.

    Raises:
        ValueError: The robot file has not one base and one arm group.
    """
    target = tuple(float(v) for v in point)
    setup = _thesis(placement, log_dir) if robot is None else _robot_file(robot, placement, log_dir)
    law = {**setup.law, "point_in_world_m": list(target), **(parameters or {})}
    base, arm = setup.base, setup.arm
    with setup.stack as s:
        s.set_initial_state(setup.initial, base_pose=(0.0, 0.0, 0.0))
        s.set_parameters(setup.base_host, setup.base_controller, law)
        s.set_parameters(setup.arm_host, setup.arm_controller, law)
        collectors: dict[str, Any] = {
            "gt": s.collect(s.keys.ground_truth(base), BasePose),
            "bst": s.collect(s.keys.base_state(base), BaseState),
            "arm": s.joint_states(arm),
            "bc": s.collect(s.keys.effort_command(base, setup.base_controller), JointEffortCommand),
            "ac": s.collect(s.keys.effort_command(arm, setup.arm_controller), JointEffortCommand),
            "bs": s.collect(s.keys.status(base, setup.base_controller), ControllerStatus),
            "as": s.collect(s.keys.status(arm, setup.arm_controller), ControllerStatus),
        }
        time.sleep(0.05)
        ticks, total = 0, int(round(duration_s * 1000))
        reached_at: int | None = None
        wall = time.monotonic()
        while ticks < total:
            n = min(chunk_ticks, total - ticks)
            s.step(n)
            ticks += n
            time.sleep(0.01)
            for c in collectors.values():
                c.messages()  # drains the subscribers' queues (keeps them short)
            both = all((m := collectors[k].messages()) and m[-1].goal_reached for k in ("bs", "as"))
            if both and reached_at is None:
                reached_at = ticks
            elif not both:
                reached_at = None
            if reached_at is not None and ticks - reached_at >= settle_s * 1000:
                break
        wall_s = time.monotonic() - wall
        time.sleep(0.1)
        kept = {key: c.messages() for key, c in collectors.items()}
    t, q, qd, _ = joint_rows(kept["arm"], setup.arm_joints)
    data = {
        "point": target,
        "ground_truth": pose_rows(kept["gt"]),
        "base_state": base_state_rows(kept["bst"]),
        "t": t,
        "q": q,
        "qd": qd,
        "base_commands": command_rows(kept["bc"], setup.wheels),
        "arm_commands": command_rows(kept["ac"], setup.arm_joints),
        "base_status": status_table(kept["bs"]),
        "arm_status": status_table(kept["as"]),
        "wall_s": wall_s,
        "reached": reached_at is not None,
    }
    if robot is None:
        return summarize(data, tolerance_m), data
    data["robot_file"] = setup.robot_file
    data["arm_effort_limit_nm"] = np.array(setup.arm_effort_limit_nm)
    return {**summarize(data, tolerance_m), "robot_file": setup.robot_file}, data


@functools.lru_cache(maxsize=8)
def _kinematics_of(robot_file: str) -> Any:
    """The :class:`~mobman.models.mobile_arm_kinematics.MobileArmKinematics` of a robot file."""
    from mobman.description import load_robot_file
    from mobman.models.mobile_arm_kinematics import MobileArmKinematics

    return MobileArmKinematics.from_robot_file(load_robot_file(robot_file))


def base_state_rows(states: list[BaseState]) -> np.ndarray:
    """(n, 8): t [s], position (3) [m], orientation (x, y, z, w) of the chassis (6-DOF truth)."""
    return np.array(
        [(m.stamp_ns * 1e-9, *m.position_m, *m.orientation_xyzw) for m in states], dtype=float
    ).reshape(-1, 8)


def tool_in_world_ground_truth(
    data: dict[str, Any], level: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], tool positions (n, 3) [m]): the chassis's ground truth ∘ FK of the measured joints.

    The chassis's 6-DOF base state (:meth:`MobileManipulator.tool_in_world_6dof`); ``level``: its
    planar ground truth at the wheel radius, level, as (191) (off by the chassis's pitch and roll).
    With a robot file (``data["robot_file"]``) the root link's ground truth and the arm's FK of
    its URDF (:class:`~mobman.models.mobile_arm_kinematics.MobileArmKinematics`); ``level``: the
    root's planar pose as the base frame's, level on the floor.
    """
    mm: Any
    if data.get("robot_file"):
        mm = _kinematics_of(str(data["robot_file"]))
    else:
        from mobman import ROBOTS_DIR
        from mobman.control.whole_body_reach import ReachLawParams
        from mobman.models.mobile_manipulator import MobileManipulator

        mm = MobileManipulator.from_urdf(ROBOTS_DIR / "twil_wam.urdf", ReachLawParams().d7_m)
    if not level and not len(data.get("base_state", ())):  # data saved before base states
        level = True
    gt = data["ground_truth"] if level else data["base_state"]
    t, q = data["t"], data["q"]
    if not len(gt) or not len(t):
        return np.zeros(0), np.zeros((0, 3))
    # the same tick: ground truth and joint states share the simulator's stamps
    index = np.clip(np.searchsorted(gt[:, 0], t - 1e-7), 0, len(gt) - 1)
    if level:
        poses = [
            mm.tool_in_world(_base_pose(mm, data, gt[k, 1:4]), qi)
            for k, qi in zip(index, q, strict=True)
        ]
    else:
        poses = [
            mm.tool_in_world_6dof(gt[k, 1:4], gt[k, 4:8], qi)
            for k, qi in zip(index, q, strict=True)
        ]
    return t, np.array([p[:3, 3] for p in poses])


def _base_pose(kinematics: Any, data: dict[str, Any], pose: np.ndarray) -> np.ndarray:
    """The base frame's pose of a planar ground truth (a robot file's: of its root link)."""
    if data.get("robot_file"):
        return np.array(kinematics.base_pose_of_root(pose))
    return pose


def summarize(data: dict[str, Any], tolerance_m: float = 0.005) -> dict[str, Any]:
    """The summary of one run (module docstring)."""
    from mobman.models.wam import EFFORT_LIMITS_NM

    effort_limits = np.asarray(data.get("arm_effort_limit_nm", EFFORT_LIMITS_NM), dtype=float)

    point = np.asarray(data["point"])
    t, tool = tool_in_world_ground_truth(data)
    _, level = tool_in_world_ground_truth(data, level=True)
    err = np.linalg.norm(tool - point, axis=1) if len(tool) else np.array([math.inf])
    outside = np.nonzero(err >= tolerance_m)[0]
    converged = None
    if len(err) and err[-1] < tolerance_m:
        converged = float(t[outside[-1] + 1]) if len(outside) else float(t[0])
    gt = data["ground_truth"]
    bs, ast = data["base_status"], data["arm_status"]
    final_gt = [float(v) for v in gt[-1, 1:4]] if len(gt) else [math.nan] * 3
    drift_m = drift_rad = math.nan
    if len(gt) and "x_m" in bs and len(bs["x_m"]):
        k = int(np.searchsorted(gt[:, 0], bs["t"][-1] - 1e-7).clip(0, len(gt) - 1))
        true = gt[k, 1:4]
        if data.get("robot_file"):  # the controllers' pose is the base frame's, not the root's
            true = _base_pose(_kinematics_of(str(data["robot_file"])), data, true)
        drift_m = float(np.hypot(bs["x_m"][-1] - true[0], bs["y_m"][-1] - true[1]))
        drift_rad = abs(wrap_angle(float(bs["theta_rad"][-1] - true[2])))
    lateral = np.zeros(0)
    if len(gt) > 2:  # ground-truth velocity across the heading (the constraint's violation)
        dt = np.diff(gt[:, 0])
        vx, vy = np.diff(gt[:, 1]) / dt, np.diff(gt[:, 2]) / dt
        th = gt[1:, 3]
        lateral = -np.sin(th) * vx + np.cos(th) * vy
    arm_max = (
        np.abs(data["arm_commands"][:, 1:]).max(axis=0)
        if len(data["arm_commands"])
        else np.zeros(len(effort_limits))
    )
    statuses = [d["ok"] for d in (bs, ast) if len(d.get("ok", ()))]
    dist0 = float(np.linalg.norm(point - tool[0])) if len(tool) else math.nan
    return {
        "scenario": "reach",
        "point_in_world_m": [float(v) for v in point],
        "tool_error_world_m": float(err[-1]),
        "tool_final_in_world_m": [float(v) for v in tool[-1]] if len(tool) else [],
        "tool_error_world_level_m": float(np.linalg.norm(level[-1] - point))
        if len(level)
        else math.nan,
        "initial_distance_m": dist0,
        "time_to_converge_s": converged,
        "tolerance_m": tolerance_m,
        "final_base_pose_ground_truth": final_gt,
        "base_travel_m": float(np.hypot(final_gt[0], final_gt[1])) if len(gt) else math.nan,
        "odometry_drift_m": drift_m,
        "odometry_drift_rad": drift_rad,
        "controller_error_m": float(bs["error_m"][-1]) if len(bs.get("error_m", ())) else math.nan,
        "arm_controller_error_m": float(ast["error_m"][-1])
        if len(ast.get("error_m", ()))
        else math.nan,
        "goal_reached": bool(data.get("reached", False)),
        "max_lateral_speed_ground_truth_m_s": float(np.abs(lateral).max()) if len(lateral) else 0.0,
        "max_abs_wheel_effort_nm": float(np.abs(data["base_commands"][:, 1:]).max())
        if len(data["base_commands"])
        else 0.0,
        "arm_effort_within_limits": bool(np.all(arm_max <= effort_limits + 1e-9)),
        "status_ok": bool(all(np.all(s) for s in statuses)),
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "wall_s": float(data.get("wall_s", math.nan)),
    }


def run_points(
    points: tuple[tuple[float, float, float], ...] = JOB_POINTS, **kwargs: Any
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run :func:`run` for each point.

    The summary has each run's under ``points`` and the largest error as
    ``tool_error_world_m``; the data is the last run's.
    """
    runs, data = [], {}
    log_dir = kwargs.pop("log_dir", None)
    for i, point in enumerate(points):
        logs = None if log_dir is None else Path(log_dir) / f"point_{i + 1}"
        summary, data = run(point, log_dir=logs, **kwargs)
        runs.append(summary)
    return {
        "scenario": "reach",
        "tool_error_world_m": max(r["tool_error_world_m"] for r in runs),
        "time_to_converge_s": max(
            (r["time_to_converge_s"] for r in runs if r["time_to_converge_s"] is not None),
            default=None,
        ),
        "all_converged": all(r["time_to_converge_s"] is not None for r in runs),
        "points": runs,
    }, data


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """Base and tool x–y paths in the world; the tool's ground-truth error (all, the last 5 s)."""
    gt = data["ground_truth"]
    t, tool = tool_in_world_ground_truth(data)
    point = np.asarray(data["point"])
    err = np.linalg.norm(tool - point, axis=1) if len(tool) else np.zeros(0)
    late = t >= (t[-1] - 5.0 if len(t) else 0.0)
    d = Path(directory)
    return [
        line_plot(
            d / "reach_xy.png",
            gt[:, 1],
            {"base (axle centre)": gt[:, 2]},
            xlabel="x [m]",
            ylabel="y [m]",
            title=f"reach {tuple(round(float(v), 2) for v in point)}: base path (ground truth)",
            equal_axes=True,
        ),
        line_plot(
            d / "reach_tool_xy.png",
            tool[:, 0],
            {"tool": tool[:, 1]},
            xlabel="x [m]",
            ylabel="y [m]",
            title="tool path in the world (ground truth)",
            equal_axes=True,
        ),
        line_plot(
            d / "reach_error.png",
            t,
            {"|p* − p| (ground truth)": err},
            xlabel="t [s]",
            ylabel="[m]",
            title="tool error in the world",
        ),
        line_plot(
            d / "reach_error_final.png",
            t[late],
            {"|p* − p| (ground truth)": 1000.0 * err[late], "5 mm": np.full(late.sum(), 5.0)},
            xlabel="t [s]",
            ylabel="[mm]",
            title="tool error in the world, the last 5 s",
        ),
    ]


__all__ = [
    "run",
    "run_points",
    "summarize",
    "plot",
    "tool_in_world_ground_truth",
    "POINT",
    "JOB_POINTS",
]
