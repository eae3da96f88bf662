"""Cartesian tool goals with ``wam_cartesian``.

Analytic IK (thesis §2.3.3) → trajectory → computed torque, one goal after the other from the
initial pose.

The goals are reachable by construction: the tool poses (shoulder frame, d7 = 0.06 m) of joint
configurations drawn with a seeded generator inside the joint limits shrunk by 20 %. Measured per
goal: the tool position error of the final joint state (forward kinematics of the measured q)
and the orientation error [rad].
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mobman.msgs import CartesianTarget
from mobman.scenarios.wam_step import POSES, arm_summary, run_arm
from mobman.scenarios.wam_step import plot as _plot

CONTROLLER = "wam_cartesian"
D7_M = 0.06


def reachable_goals(count: int = 5, seed: int = 1234) -> list[tuple[np.ndarray, np.ndarray]]:
    """(joint configuration, 4x4 tool pose) pairs, seeded."""
    from mobman.models import wam

    rng = np.random.default_rng(seed)
    lower, upper = np.asarray(wam.POSITION_LOWER_RAD), np.asarray(wam.POSITION_UPPER_RAD)
    mid, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
    out = []
    while len(out) < count:
        q = mid + 0.8 * half * rng.uniform(-1.0, 1.0, 7)
        pose = wam.forward_kinematics(q, D7_M)
        if pose[2, 3] < 0.1:  # keep the tool well above the shoulder plane
            continue
        out.append((q, pose))
    return out


def run(
    *, count: int = 5, seed: int = 1234, move_s: float = 5.0, log_dir: Path | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Send ``count`` reachable goals, ``move_s`` apart; returns (summary, data)."""
    from scipy.spatial.transform import Rotation

    from mobman.models import wam

    goals = reachable_goals(count, seed)
    refs = []
    for i, (_, pose) in enumerate(goals):
        quat = Rotation.from_matrix(pose[:3, :3]).as_quat()  # x, y, z, w
        refs.append(
            (
                0.001 + i * move_s,
                CartesianTarget(
                    position_m=tuple(float(v) for v in pose[:3, 3]),
                    quaternion_xyzw=tuple(float(v) for v in quat),
                ),
            )
        )
    data = run_arm(CONTROLLER, POSES["initial"], refs, 0.001 + count * move_s, log_dir=log_dir)
    t, q = data["t"], data["q"]
    errors, orientation = [], []
    for i, (_, pose) in enumerate(goals):
        end = 0.001 + (i + 1) * move_s - 0.002
        k = int(np.searchsorted(t, end)) - 1
        reached = wam.forward_kinematics(q[k], D7_M)
        errors.append(float(np.linalg.norm(reached[:3, 3] - pose[:3, 3])))
        rot = reached[:3, :3].T @ pose[:3, :3]
        orientation.append(float(np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))))
    summary = arm_summary("wam_cartesian", q[-1], data)
    for key in ("target_rad", "final_joint_error_rad"):  # no joint target: the IK picks it
        summary.pop(key)
    summary.update(
        {
            "goal_positions_m": [[float(v) for v in p[:3, 3]] for _, p in goals],
            "position_error_m": errors,
            "orientation_error_rad": orientation,
            "max_position_error_m": max(errors),
        }
    )
    return summary, data


def plot(data: dict[str, Any], directory: Path) -> list:
    """Joint positions and torques."""
    return _plot(data, directory, tag="wam_cartesian")


__all__ = ["run", "plot", "reachable_goals", "CONTROLLER"]
