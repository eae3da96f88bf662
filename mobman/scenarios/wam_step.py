"""Thesis §5.6: the WAM's computed-torque controller (257), a 0.05 rad step on every joint from zero.

``wam_computed_torque`` runs in the WAM host on the fixed-base ``wam`` world; it holds the
initial pose from activation (tick 0) and gets the JointTarget at tick 1. Measured: the final
joint errors, the largest tracking error after ``settle_s`` … (for a step: the step itself at
first), the largest commanded effort per joint against the WAM's limits, and how many updates
were clamped (``saturated``: the law asked for more than the limit).

:func:`run_arm` is shared with :mod:`mobman.scenarios.wam_trajectory` and
:mod:`mobman.scenarios.wam_cartesian`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mobman.msgs import ControllerStatus, JointEffortCommand, Message
from mobman.scenarios.harness import (
    WAM_JOINTS,
    Stack,
    claims_for,
    command_rows,
    joint_rows,
    status_table,
    wam_host,
)
from mobman.scenarios.plotting import line_plot

CONTROLLER = "wam_computed_torque"
POSES: dict[str, tuple[float, ...]] = {
    "zero": (0.0,) * 7,
    "home": (0.0, -2.0, 0.0, 3.1, 0.0, 0.0, 0.0),
    "initial": (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0),
}


def effort_limits() -> list[float]:
    """The WAM's peak torques [N·m] (:data:`mobman.models.wam.EFFORT_LIMITS_NM`)."""
    from mobman.models.wam import EFFORT_LIMITS_NM

    return [float(v) for v in EFFORT_LIMITS_NM]


def run_arm(
    controller: str,
    start: Sequence[float],
    references: Sequence[tuple[float, Message]],
    duration_s: float,
    *,
    log_dir: Path | None = None,
    on_chunk: Callable[[Stack, float], None] | None = None,
) -> dict[str, Any]:
    """Run ``controller`` on the WAM from ``start`` and send each (time [s], reference) in turn.

    Returns the data: ``t``, ``q``, ``qd`` (joint states), ``commands`` rows, ``status`` columns.
    """
    stack = Stack(
        "wam",
        [wam_host(controller, args=("--status-every", "1", "--no-preload"))],
        claims_for(controller, WAM_JOINTS),
        log_dir=log_dir,
    )
    with stack as s:
        s.set_initial_state(dict(zip(WAM_JOINTS, (float(v) for v in start))))
        states = s.joint_states("wam")
        commands = s.collect(s.keys.effort_command("wam", controller), JointEffortCommand)
        status = s.collect(s.keys.status("wam", controller), ControllerStatus)
        s.step(1)
        now = 0.001
        key = s.keys.reference("wam", controller)
        for t_ref, reference in sorted(references, key=lambda r: r[0]):
            ticks = int(round((t_ref - now) * 1000))
            if ticks > 0:
                s.step(ticks)
                now += ticks / 1000
            s.publish(key, reference)
            time.sleep(0.05)
            if on_chunk is not None:
                on_chunk(s, now)
        rest = int(round((duration_s - now) * 1000))
        if rest > 0:
            s.step(rest)
        time.sleep(0.1)
        t, q, qd, _ = joint_rows(states.messages(), WAM_JOINTS)
        cmd = command_rows(commands.messages(), WAM_JOINTS)
        st = status_table(status.messages())
    return {"t": t, "q": q, "qd": qd, "commands": cmd, "status": st}


def arm_summary(
    name: str, target: Sequence[float], data: dict[str, Any], settle_from_s: float = 0.0
) -> dict[str, Any]:
    """Common summary keys of the arm scenarios."""
    q, st, cmd = data["q"], data["status"], data["commands"]
    errors = (
        np.column_stack([st[f"error_{j}"] for j in WAM_JOINTS])
        if f"error_{WAM_JOINTS[0]}" in st
        else np.zeros((0, 7))
    )
    late = st["t"] >= settle_from_s if len(st["t"]) else np.zeros(0, dtype=bool)
    limits = effort_limits()
    max_effort = np.abs(cmd[:, 1:]).max(axis=0) if len(cmd) else np.zeros(7)
    return {
        "scenario": name,
        "target_rad": [float(v) for v in target],
        "final_joint_position_rad": [float(v) for v in q[-1]],
        "final_joint_error_rad": [float(v) for v in np.asarray(target) - q[-1]],
        "max_tracking_error_rad": float(np.abs(errors[late]).max()) if late.any() else 0.0,
        "max_abs_effort_nm": [float(v) for v in max_effort],
        "effort_limit_nm": limits,
        "effort_within_limits": bool(np.all(max_effort <= np.asarray(limits) + 1e-9)),
        "saturated_updates": int(np.count_nonzero(st.get("saturated", np.zeros(0)) > 0)),
        "status_ok": bool(st["ok"].all()) if len(st["ok"]) else True,
        "duration_s": float(data["t"][-1]) if len(data["t"]) else 0.0,
    }


def run(
    *, step_rad: float = 0.05, duration_s: float = 2.0, log_dir: Path | None = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The §5.6 step: all joints from 0 to ``step_rad``; returns (summary, data)."""
    from mobman.msgs import JointTarget

    target = (step_rad,) * 7
    data = run_arm(
        CONTROLLER,
        POSES["zero"],
        [(0.001, JointTarget(position=target))],
        duration_s + 0.001,
        log_dir=log_dir,
    )
    summary = arm_summary("wam_step", target, data, settle_from_s=duration_s)
    summary["step_rad"] = step_rad
    return summary, data


def plot(data: dict[str, Any], directory: Path, tag: str = "wam_step") -> list[Path]:
    """Joint positions and torques (thesis Figs. 74–75)."""
    t, q, cmd = data["t"], data["q"], data["commands"]
    return [
        line_plot(
            directory / f"{tag}_positions.png",
            t,
            {j: q[:, i] for i, j in enumerate(WAM_JOINTS)},
            xlabel="t [s]",
            ylabel="q [rad]",
            title=f"{tag}: joint positions",
        ),
        line_plot(
            directory / f"{tag}_torques.png",
            cmd[:, 0],
            {j: cmd[:, 1 + i] for i, j in enumerate(WAM_JOINTS)},
            xlabel="t [s]",
            ylabel="τ [N·m]",
            title=f"{tag}: joint torques",
        ),
    ]


__all__ = ["run", "run_arm", "arm_summary", "plot", "POSES", "effort_limits", "CONTROLLER"]
