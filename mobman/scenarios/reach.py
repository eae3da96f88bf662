"""Scenario ``reach``: the WAM's tool to a world-frame point, base and arm moving together.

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
"""

from __future__ import annotations

import math
import time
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
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run the reach to ``point`` (world frame, metres); returns (summary, data).

    Stops ``settle_s`` after both controllers report ``goal_reached`` (their own tolerance, on
    the odometry), or at ``duration_s`` of simulated time. ``parameters`` are extra law
    parameters for both halves (:class:`~mobman.control.whole_body_reach.ReachLawParams`).
    """
    from mobman.control.whole_body_reach import NOMINAL_ARM_RAD

    target = tuple(float(v) for v in point)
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
    law = {"point_in_world_m": list(target), **(parameters or {})}
    with stack as s:
        s.set_initial_state(
            dict(zip(WAM_JOINTS, (float(v) for v in NOMINAL_ARM_RAD))), base_pose=(0.0, 0.0, 0.0)
        )
        s.set_parameters("twil_ctrl", BASE, law)
        s.set_parameters("wam_ctrl", ARM, law)
        truth = s.collect(s.keys.ground_truth("twil"), BasePose)
        base_state = s.collect(s.keys.base_state("twil"), BaseState)
        arm = s.joint_states("wam")
        base_cmd = s.collect(s.keys.effort_command("twil", BASE), JointEffortCommand)
        arm_cmd = s.collect(s.keys.effort_command("wam", ARM), JointEffortCommand)
        base_status = s.collect(s.keys.status("twil", BASE), ControllerStatus)
        arm_status = s.collect(s.keys.status("wam", ARM), ControllerStatus)
        collectors = {
            "gt": truth,
            "bst": base_state,
            "arm": arm,
            "bc": base_cmd,
            "ac": arm_cmd,
            "bs": base_status,
            "as": arm_status,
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
    t, q, qd, _ = joint_rows(kept["arm"], WAM_JOINTS)
    data = {
        "point": target,
        "ground_truth": pose_rows(kept["gt"]),
        "base_state": base_state_rows(kept["bst"]),
        "t": t,
        "q": q,
        "qd": qd,
        "base_commands": command_rows(kept["bc"], TWIL_WHEELS),
        "arm_commands": command_rows(kept["ac"], WAM_JOINTS),
        "base_status": status_table(kept["bs"]),
        "arm_status": status_table(kept["as"]),
        "wall_s": wall_s,
        "reached": reached_at is not None,
    }
    return summarize(data, tolerance_m), data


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
    """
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
        poses = [mm.tool_in_world(gt[k, 1:4], qi) for k, qi in zip(index, q, strict=True)]
    else:
        poses = [
            mm.tool_in_world_6dof(gt[k, 1:4], gt[k, 4:8], qi)
            for k, qi in zip(index, q, strict=True)
        ]
    return t, np.array([p[:3, 3] for p in poses])


def summarize(data: dict[str, Any], tolerance_m: float = 0.005) -> dict[str, Any]:
    """The summary of one run (module docstring)."""
    from mobman.models.wam import EFFORT_LIMITS_NM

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
        drift_m = float(np.hypot(bs["x_m"][-1] - gt[k, 1], bs["y_m"][-1] - gt[k, 2]))
        drift_rad = abs(wrap_angle(float(bs["theta_rad"][-1] - gt[k, 3])))
    lateral = np.zeros(0)
    if len(gt) > 2:  # ground-truth velocity across the heading (the constraint's violation)
        dt = np.diff(gt[:, 0])
        vx, vy = np.diff(gt[:, 1]) / dt, np.diff(gt[:, 2]) / dt
        th = gt[1:, 3]
        lateral = -np.sin(th) * vx + np.cos(th) * vy
    arm_max = (
        np.abs(data["arm_commands"][:, 1:]).max(axis=0)
        if len(data["arm_commands"])
        else np.zeros(7)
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
        "arm_effort_within_limits": bool(np.all(arm_max <= EFFORT_LIMITS_NM + 1e-9)),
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
