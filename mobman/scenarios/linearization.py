"""Thesis §5.4: the feedback-linearized base (195) driven by constant accelerations u̇ = a.

Cases (a = 0.075 by default, as in the thesis): ``linear`` a = (0.075 m/s², 0): a straight line;
``angular`` a = (0, 0.075 rad/s²): a turn in place; ``both`` a = (0.075, 0.075): both grow at
once. The ``twil_linearizing`` controller runs in the Twil host; the acceleration reference is
sent once, at tick 1, and held. Measured: the slopes of v(t) and ω(t) from the simulator's ground
truth (least squares over t ≥ 0.5 s) against the commanded a, the largest distance from the
straight line through the start along the initial heading, the largest distance from the start,
and the path radius v/ω.

With an exact linearization and u(0) = 0, v = a1·t and ω = a2·t, so the curvature ω/v = a2/a1 is
constant: ``both`` moves on a circle of radius a1/a2 (1 m) whose distance from the start grows
over the 5 s of the experiment; the thesis calls its path a spiral.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.msgs import BaseAcceleration, BasePose, ControllerStatus, JointEffortCommand
from mobman.scenarios.harness import (
    TWIL_WHEELS,
    Stack,
    claims_for,
    command_rows,
    pose_rows,
    twil_host,
)
from mobman.scenarios.plotting import line_plot

CONTROLLER = "twil_linearizing"
CASES: dict[str, tuple[float, float]] = {"linear": (1.0, 0.0), "angular": (0.0, 1.0), "both": (1.0, 1.0)}


def run(case: str = "linear", *, acceleration: float = 0.075, duration_s: float = 5.0, log_dir: Path | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Run one case; returns (summary, data).

    Args:
        case: ``linear``, ``angular`` or ``both``.
        acceleration: Magnitude of the commanded accelerations [m/s², rad/s²].
        duration_s: Simulated time [s].
        log_dir: Where the processes' logs go.
    """
    if case not in CASES:
        raise ValueError(f"case must be one of {', '.join(CASES)}, got {case!r}")
    a1, a2 = (acceleration * c for c in CASES[case])
    stack = Stack("twil", [twil_host(CONTROLLER)], claims_for(CONTROLLER, TWIL_WHEELS), log_dir=log_dir)
    with stack as s:
        truth = s.collect(s.keys.ground_truth("twil"), BasePose)
        commands = s.collect(s.keys.effort_command("twil", CONTROLLER), JointEffortCommand)
        s.step(1)
        s.publish(s.keys.reference("twil", CONTROLLER), BaseAcceleration(v_dot_m_s2=a1, omega_dot_rad_s2=a2))
        time.sleep(0.05)
        s.step(int(round(duration_s * 1000)))
        time.sleep(0.1)
        gt = pose_rows(truth.messages())
        cmd = command_rows(commands.messages(), TWIL_WHEELS)
    return summarize(case, a1, a2, gt, cmd), {"ground_truth": gt, "commands": cmd}


def summarize(case: str, a1: float, a2: float, gt: np.ndarray, cmd: np.ndarray) -> dict[str, Any]:
    """The summary of one case from the ground truth rows and the command rows."""
    t, x, y, th, v, w = gt.T
    fit = t >= 0.5
    v_slope = float(np.polyfit(t[fit], v[fit], 1)[0])
    w_slope = float(np.polyfit(t[fit], w[fit], 1)[0])
    x0, y0, th0 = x[0], y[0], th[0]
    line_distance = np.abs(-(x - x0) * np.sin(th0) + (y - y0) * np.cos(th0))
    distance = np.hypot(x - x0, y - y0)
    moving = (np.abs(v) > 1e-3) & (np.abs(w) > 1e-3)
    radius = v[moving] / w[moving] if np.any(moving) else np.array([])

    def rel(measured: float, commanded: float) -> float | None:
        return None if commanded == 0 else abs(measured - commanded) / abs(commanded)

    return {
        "scenario": "linearization",
        "case": case,
        "commanded_acceleration": [a1, a2],
        "measured_acceleration": [v_slope, w_slope],
        "relative_error": [rel(v_slope, a1), rel(w_slope, a2)],
        "duration_s": float(t[-1] - t[0]),
        "final_pose_ground_truth": [float(x[-1]), float(y[-1]), float(th[-1])],
        "max_distance_from_straight_line_m": float(line_distance.max()),
        "max_distance_from_start_m": float(distance.max()),
        "distance_from_start_monotonic": bool(np.all(np.diff(distance[t >= 0.1]) >= -1e-6)),
        "path_radius_m": [float(radius.min()), float(radius.max())] if radius.size else None,
        "max_abs_effort_nm": [float(np.abs(cmd[:, 1]).max()), float(np.abs(cmd[:, 2]).max())],
        "ticks": int(len(t)),
    }


def plot(data: dict[str, np.ndarray], directory: Path, case: str = "") -> list[Path]:
    """x(t), y(t), x–y, v(t), ω(t), torques."""
    gt, cmd = data["ground_truth"], data["commands"]
    t, x, y, th, v, w = gt.T
    tag = f"linearization_{case}" if case else "linearization"
    return [
        line_plot(directory / f"{tag}_xy.png", x, {"path": y}, xlabel="x [m]", ylabel="y [m]", title=f"{tag}: x–y", equal_axes=True),
        line_plot(directory / f"{tag}_x_y.png", t, {"x": x, "y": y}, xlabel="t [s]", ylabel="[m]", title=f"{tag}: x(t), y(t)"),
        line_plot(directory / f"{tag}_u.png", t, {"v [m/s]": v, "ω [rad/s]": w}, xlabel="t [s]", ylabel="u", title=f"{tag}: u(t)"),
        line_plot(
            directory / f"{tag}_torques.png", cmd[:, 0], {"τ right": cmd[:, 1], "τ left": cmd[:, 2]},
            xlabel="t [s]", ylabel="τ [N·m]", title=f"{tag}: wheel torques",
        ),
    ]


__all__ = ["run", "plot", "summarize", "CASES", "CONTROLLER"]
