"""Large WAM moves with ``wam_trajectory``.

Computed torque (257) along a ruckig trajectory (the thesis's §5.6 remark that large motions need a
trajectory generator), e.g. home → initial.

Measured: final joint errors, the largest tracking error q_r(t) − q(t) along the trajectory, the
largest commanded effort per joint against the WAM's limits, clamped updates.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mobman.msgs import JointTarget
from mobman.scenarios.wam_step import POSES, arm_summary, run_arm
from mobman.scenarios.wam_step import plot as _plot

CONTROLLER = "wam_trajectory"


def run(
    start: str = "home",
    goal: str = "initial",
    *,
    settle_s: float = 1.5,
    log_dir: Path | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Move from pose ``start`` to pose ``goal`` (names in :data:`POSES`); returns (summary, data)."""
    import numpy as np

    from mobman.control.joint_trajectory import (
        WAM_ACCELERATION_LIMITS_RAD_S2,
        WAM_JERK_LIMITS_RAD_S3,
        WAM_VELOCITY_LIMITS_RAD_S,
        plan_trajectory,
    )

    for name in (start, goal):
        if name not in POSES:
            raise ValueError(f"unknown pose {name!r}: use one of {', '.join(POSES)}")
    q0, q1 = np.array(POSES[start]), np.array(POSES[goal])
    z = np.zeros(7)
    duration = plan_trajectory(
        q0,
        z,
        z,
        q1,
        z,
        z,
        np.array(WAM_VELOCITY_LIMITS_RAD_S),
        np.array(WAM_ACCELERATION_LIMITS_RAD_S2),
        np.array(WAM_JERK_LIMITS_RAD_S3),
    ).duration
    data = run_arm(
        CONTROLLER,
        q0,
        [(0.001, JointTarget(position=tuple(float(v) for v in q1)))],
        0.001 + duration + settle_s,
        log_dir=log_dir,
    )
    summary = arm_summary("wam_trajectory", q1, data)
    summary.update({"from": start, "to": goal, "planned_duration_s": float(duration)})
    return summary, data


def plot(data: dict[str, Any], directory: Path) -> list:
    """Joint positions and torques."""
    return _plot(data, directory, tag="wam_trajectory")


__all__ = ["run", "plot", "CONTROLLER"]
