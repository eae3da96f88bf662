"""Thesis §5.2: open-loop torque steps on the Twil's wheels, from rest at the origin.

Through ``twil_effort`` (``effort_forward``, its EffortReference topic).

Cases: ``left`` (τ on the left wheel only), ``right``, ``both`` (right at 0, the same torque on
the left ``delay_s`` later). The reference is sent at tick 1 (and the left one of ``both`` at
``delay_s``); the controller's command timeout is lifted for the run.

Figures (``plot``), per case, as the thesis's Figs. 37–48: the torque step on the wheels (the
efforts the simulator applied, from the joint states: Figs. 37, 41, 45), the x–y path (38, 42,
46), x(t) and y(t) (39, 43, 47) and the wheel speeds (40, 44, 48).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.msgs import BasePose, EffortReference, LifecycleReply, SetParametersRequest
from mobman.scenarios.harness import (
    TWIL_WHEELS,
    Stack,
    claims_for,
    joint_rows,
    pose_rows,
    twil_host,
)
from mobman.scenarios.plotting import line_plot

CONTROLLER = "twil_effort"
RIGHT, LEFT = TWIL_WHEELS
#: Thesis figure numbers per case: (torque step, x–y, x(t) and y(t), wheel speeds).
FIGURES: dict[str, tuple[int, int, int, int]] = {
    "left": (37, 38, 39, 40),
    "right": (41, 42, 43, 44),
    "both": (45, 46, 47, 48),
}
TITLES = {
    "left": "torque step on the left wheel",
    "right": "torque step on the right wheel",
    "both": "torque steps on both wheels, the left one delayed",
}


def run_case(
    case: str,
    *,
    torque_nm: float = 0.2,
    delay_s: float = 0.5,
    duration_s: float = 3.0,
    log_dir: Path | None = None,
) -> dict[str, Any]:
    """One case; returns its data.

    Returns:
        ``ground_truth`` rows (t [s], x [m], y [m], θ [rad], v [m/s], ω [rad/s]), ``t`` [s] of the
        joint states, ``wheel_speeds`` [rad/s] and ``wheel_efforts`` [N·m] (applied by the
        simulator) at ``t``, columns (right, left).
    """
    steps = {
        "left": [(0.001, (0.0, torque_nm))],
        "right": [(0.001, (torque_nm, 0.0))],
        "both": [(0.001, (torque_nm, 0.0)), (delay_s, (torque_nm, torque_nm))],
    }[case]
    with Stack(
        "twil", [twil_host(CONTROLLER)], claims_for(CONTROLLER, TWIL_WHEELS), log_dir=log_dir
    ) as s:
        s.call_host(
            "twil_ctrl",
            "set_parameters",
            SetParametersRequest(name=CONTROLLER, parameters={"command_timeout_s": 1e6}),
            LifecycleReply,
        )
        truth = s.collect(s.keys.ground_truth("twil"), BasePose)
        states = s.joint_states("twil")
        s.step(1)
        now = 0.001
        for t_ref, (tr, tl) in steps:
            ticks = int(round((t_ref - now) * 1000))
            if ticks > 0:
                s.step(ticks)
                now += ticks / 1000
            s.publish(
                s.keys.reference("twil", CONTROLLER),
                EffortReference(names=TWIL_WHEELS, effort=(tr, tl)),
            )
            time.sleep(0.05)
        s.step(int(round((duration_s - now) * 1000)))
        time.sleep(0.1)
        gt = pose_rows(truth.messages())
        t, _, qd, tau = joint_rows(states.messages(), TWIL_WHEELS)
    return {"ground_truth": gt, "t": t, "wheel_speeds": qd, "wheel_efforts": tau}


def run(
    *,
    torque_nm: float = 0.2,
    delay_s: float = 0.5,
    duration_s: float = 3.0,
    log_dir: Path | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """All three cases; returns (summary, data by case)."""
    data = {
        case: run_case(
            case, torque_nm=torque_nm, delay_s=delay_s, duration_s=duration_s, log_dir=log_dir
        )
        for case in ("left", "right", "both")
    }
    summary: dict[str, Any] = {
        "scenario": "open_loop",
        "torque_nm": torque_nm,
        "delay_s": delay_s,
        "duration_s": duration_s,
    }
    for case, d in data.items():
        gt = d["ground_truth"]
        moving = gt[:, 4] > 1e-3
        kappa = gt[moving, 5] / gt[moving, 4]
        summary[case] = {
            "final_pose_ground_truth": [float(v) for v in gt[-1, 1:4]],
            "final_u": [float(gt[-1, 4]), float(gt[-1, 5])],
            "curvature_1_m": [float(kappa.min()), float(kappa.max())] if kappa.size else None,
            "max_wheel_speed_rad_s": [float(v) for v in np.abs(d["wheel_speeds"]).max(axis=0)],
        }
    return summary, data


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """Per case: torque step (Figs. 37, 41, 45), x–y (38, 42, 46), x(t) and y(t) (39, 43, 47), wheel speeds (40, 44, 48).

    The torque figure needs ``wheel_efforts`` (what :func:`run_case` returns); data without it gets
    the other three.
    """
    out = []
    for case, d in data.items():
        gt = d["ground_truth"]
        n_tau, n_xy, n_x_y, n_speeds = (
            (f" (thesis Fig. {n})" for n in FIGURES[case]) if case in FIGURES else ("",) * 4
        )
        what = TITLES.get(case, case)
        if "wheel_efforts" in d:
            tau = np.asarray(d["wheel_efforts"])
            out.append(
                line_plot(
                    directory / f"open_loop_{case}_torques.png",
                    d["t"],
                    {"τ right": tau[:, 0], "τ left": tau[:, 1]},
                    xlabel="t [s]",
                    ylabel="τ [N·m]",
                    styles={"τ left": "--"},
                    title=f"open loop: {what}{n_tau}\napplied wheel torques",
                )
            )
        out += [
            line_plot(
                directory / f"open_loop_{case}_xy.png",
                gt[:, 1],
                {"path (ground truth)": gt[:, 2]},
                xlabel="x [m]",
                ylabel="y [m]",
                equal_axes=True,
                markers={"start": (float(gt[0, 1]), float(gt[0, 2]))},
                title=f"open loop: {what}\nx(t) × y(t){n_xy}",
            ),
            line_plot(
                directory / f"open_loop_{case}_x_y.png",
                gt[:, 0],
                {"x": gt[:, 1], "y": gt[:, 2]},
                xlabel="t [s]",
                ylabel="position [m]",
                title=f"open loop: {what}\nx(t) and y(t){n_x_y}",
            ),
            line_plot(
                directory / f"open_loop_{case}_wheel_speeds.png",
                d["t"],
                {"right": d["wheel_speeds"][:, 0], "left": d["wheel_speeds"][:, 1]},
                xlabel="t [s]",
                ylabel="φ̇ [rad/s]",
                title=f"open loop: {what}\nwheel speeds{n_speeds}",
            ),
        ]
    return out


__all__ = ["run", "run_case", "plot", "CONTROLLER", "FIGURES"]
