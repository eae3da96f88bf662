"""Thesis §5.2: open-loop torque steps on the Twil's wheels through ``twil_effort``
(``effort_forward``, its EffortReference topic), from rest at the origin.

Cases: ``left`` (τ on the left wheel only), ``right``, ``both`` (right at 0, the same torque on
the left ``delay_s`` later). The reference is sent at tick 1 (and the left one of ``both`` at
``delay_s``); the controller's command timeout is lifted for the run. Plots x–y, x(t), y(t) and
the wheel speeds.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.msgs import BasePose, EffortReference, LifecycleReply, SetParametersRequest
from mobman.scenarios.harness import TWIL_WHEELS, Stack, claims_for, joint_rows, pose_rows, twil_host
from mobman.scenarios.plotting import line_plot

CONTROLLER = "twil_effort"
RIGHT, LEFT = TWIL_WHEELS


def run_case(case: str, *, torque_nm: float = 0.2, delay_s: float = 0.5, duration_s: float = 3.0, log_dir: Path | None = None) -> dict[str, Any]:
    """One case; returns its data (``ground_truth`` rows, ``t``, ``wheel_speeds``)."""
    steps = {"left": [(0.001, (0.0, torque_nm))], "right": [(0.001, (torque_nm, 0.0))],
             "both": [(0.001, (torque_nm, 0.0)), (delay_s, (torque_nm, torque_nm))]}[case]
    with Stack("twil", [twil_host(CONTROLLER)], claims_for(CONTROLLER, TWIL_WHEELS), log_dir=log_dir) as s:
        s.call_host("twil_ctrl", "set_parameters", SetParametersRequest(name=CONTROLLER, parameters={"command_timeout_s": 1e6}), LifecycleReply)
        truth = s.collect(s.keys.ground_truth("twil"), BasePose)
        states = s.joint_states("twil")
        s.step(1)
        now = 0.001
        for t_ref, (tr, tl) in steps:
            ticks = int(round((t_ref - now) * 1000))
            if ticks > 0:
                s.step(ticks)
                now += ticks / 1000
            s.publish(s.keys.reference("twil", CONTROLLER), EffortReference(names=TWIL_WHEELS, effort=(tr, tl)))
            time.sleep(0.05)
        s.step(int(round((duration_s - now) * 1000)))
        time.sleep(0.1)
        gt = pose_rows(truth.messages())
        t, _, qd, _ = joint_rows(states.messages(), TWIL_WHEELS)
    return {"ground_truth": gt, "t": t, "wheel_speeds": qd}


def run(*, torque_nm: float = 0.2, delay_s: float = 0.5, duration_s: float = 3.0, log_dir: Path | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """All three cases; returns (summary, data by case)."""
    data = {case: run_case(case, torque_nm=torque_nm, delay_s=delay_s, duration_s=duration_s, log_dir=log_dir) for case in ("left", "right", "both")}
    summary: dict[str, Any] = {"scenario": "open_loop", "torque_nm": torque_nm, "delay_s": delay_s, "duration_s": duration_s}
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
    """x–y, x(t), y(t), wheel speeds for each case."""
    out = []
    for case, d in data.items():
        gt = d["ground_truth"]
        out += [
            line_plot(directory / f"open_loop_{case}_xy.png", gt[:, 1], {"path": gt[:, 2]}, xlabel="x [m]", ylabel="y [m]", title=f"open loop ({case}): x–y", equal_axes=True),
            line_plot(directory / f"open_loop_{case}_x.png", gt[:, 0], {"x": gt[:, 1]}, xlabel="t [s]", ylabel="x [m]", title=f"open loop ({case}): x(t)"),
            line_plot(directory / f"open_loop_{case}_y.png", gt[:, 0], {"y": gt[:, 2]}, xlabel="t [s]", ylabel="y [m]", title=f"open loop ({case}): y(t)"),
            line_plot(directory / f"open_loop_{case}_wheel_speeds.png", d["t"], {"right": d["wheel_speeds"][:, 0], "left": d["wheel_speeds"][:, 1]}, xlabel="t [s]", ylabel="φ̇ [rad/s]", title=f"open loop ({case}): wheel speeds"),
        ]
    return out


__all__ = ["run", "run_case", "plot", "CONTROLLER"]
