"""An unknown payload at the WAM's tool, identified on line and pushed into the arm's computed torque (#18).

The simulator carries a point mass at the tool (``--payload-kg``, ``--payload-com`` in the tool
frame ``wam_tool``) that the arm's controller ``wam_trajectory`` (computed torque (257) along
ruckig trajectories) does not know. World ``wam`` (fixed base), lockstep.

1. **Excite** (payload unknown): the arm moves through :data:`EXCITATION` (joint goals at half
   the WAM's speed limits, ``time_scale``) while the identification service
   (``services.ident --estimator payload``: RLS on joint 7's columns of Pinocchio's torque
   regressor, :mod:`mobman.ident.payload`) reads the joint states.
2. **Gate and push**: once the last :data:`GATE_ESTIMATES` estimates are converged and their
   masses agree within :data:`GATE_MASS_SPREAD` (relative) and their COMs within
   :data:`GATE_COM_SPREAD_M`, the estimate goes to the controller by ``set_parameters``
   (``payload_mass_kg``, ``payload_com_in_tool_m``) on the WAM host, applied at a tick boundary.
3. **Measure**: back to the start pose (:data:`RECOVER_S`, not measured), then the same moves again; the tracking error is max |q_r − q| over the joints and
   this phase (the controller's ``error_<joint>`` status).

A second run knows the payload from the start (the true values set before phase 1) and measures
the same phase 3: ``arm_tracking_error_rad`` should be within 1.5× its
``arm_tracking_error_known_rad``. ``arm_tracking_error_unknown_rad`` is phase 1's error with the
payload unknown (what the identification buys).

Not done here: the base part of the issue's acceptance (a base goal during the run on
``twil_wam``): ``position_error_m`` and ``heading_error_rad`` are ``null``, see the summary's
``base_goal``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mobman.msgs import ControllerStatus, JointTarget, ParameterEstimate
from mobman.runtime.launch import bus_args
from mobman.scenarios.harness import (
    WAM_JOINTS,
    Stack,
    claims_for,
    joint_rows,
    status_table,
    wam_host,
)
from mobman.scenarios.plotting import line_plot

CONTROLLER = "wam_trajectory"
HOST = "wam_ctrl"
START: tuple[float, ...] = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)
#: Joint goals of one pass [rad] (every joint moves; within the WAM's limits).
EXCITATION: tuple[tuple[float, ...], ...] = (
    (0.6, 0.3, 0.5, 1.9, 0.8, -0.5, 1.2),
    (-0.5, 1.0, -0.6, 1.0, -0.9, 0.8, -1.2),
    (0.3, 0.5, 0.8, 2.2, 0.5, -0.9, 0.6),
    START,
)
GATE_ESTIMATES = 3
GATE_MASS_SPREAD = 0.005
GATE_COM_SPREAD_M = 0.001
#: Time after each move's planned end [s].
SETTLE_S = 0.3
#: Between the push and the measured pass: back to :data:`START` [s].
RECOVER_S = 4.0


def _limits(time_scale: float) -> dict[str, Any]:
    from mobman.control.joint_trajectory import (
        WAM_ACCELERATION_LIMITS_RAD_S2,
        WAM_JERK_LIMITS_RAD_S3,
        WAM_VELOCITY_LIMITS_RAD_S,
    )

    s = float(time_scale)
    return {
        "max_velocity": [float(v) * s for v in WAM_VELOCITY_LIMITS_RAD_S],
        "max_acceleration": [float(v) * s**2 for v in WAM_ACCELERATION_LIMITS_RAD_S2],
        "max_jerk": [float(v) * s**3 for v in WAM_JERK_LIMITS_RAD_S3],
    }


def _durations(
    goals: Sequence[Sequence[float]], start: Sequence[float], limits: dict[str, Any]
) -> list[float]:
    from mobman.control.joint_trajectory import plan_trajectory

    z = np.zeros(7)
    out, here = [], np.asarray(start, dtype=float)
    for goal in goals:
        g = np.asarray(goal, dtype=float)
        out.append(
            float(
                plan_trajectory(
                    here,
                    z,
                    z,
                    g,
                    z,
                    z,
                    np.array(limits["max_velocity"]),
                    np.array(limits["max_acceleration"]),
                    np.array(limits["max_jerk"]),
                ).duration
            )
        )
        here = g
    return out


def _one_pass(s: Stack, durations: Sequence[float], t0_s: float) -> tuple[float, float]:
    """Send the excitation goals in turn from simulation time ``t0_s``, each after the previous
    one's planned end (+ :data:`SETTLE_S`); returns the pass's (start, end) times [s].
    """
    key = s.keys.reference("wam", CONTROLLER)
    now = t0_s
    for goal, duration in zip(EXCITATION, durations):
        s.publish(key, JointTarget(position=tuple(float(v) for v in goal)))
        time.sleep(0.05)
        ticks = int(round((duration + SETTLE_S) * 1000))
        s.step(ticks)
        now += ticks / 1000
    return t0_s, now


def _wait_alive(s: Stack, service: str, timeout_s: float = 30.0) -> None:
    watcher = s.bus.liveliness_watcher(s.keys.alive("**"))
    if not watcher.wait_for(s.keys.alive(service), True, timeout_s):
        proc = s.processes.get(service)
        raise TimeoutError(f"{service} did not come up:\n{proc.log_tail() if proc else ''}")


def gate(estimates: Sequence[ParameterEstimate]) -> dict[str, Any] | None:
    """The payload to push, or None: the last :data:`GATE_ESTIMATES` estimates converged, masses
    within :data:`GATE_MASS_SPREAD` (relative) and COMs within :data:`GATE_COM_SPREAD_M` [m].
    """
    last = list(estimates)[-GATE_ESTIMATES:]
    if len(last) < GATE_ESTIMATES or not all(e.converged for e in last):
        return None
    values = np.array([e.values[:4] for e in last])
    mass = float(values[-1, 0])
    if mass <= 0.0 or np.ptp(values[:, 0]) > GATE_MASS_SPREAD * mass:
        return None
    if np.linalg.norm(np.ptp(values[:, 1:4], axis=0)) > GATE_COM_SPREAD_M:
        return None
    return {"payload_mass_kg": mass, "payload_com_in_tool_m": [float(v) for v in values[-1, 1:4]]}


def _phase_error(status: dict[str, np.ndarray], t0: float, t1: float) -> float:
    t = status["t"]
    window = (t >= t0) & (t <= t1)
    if not window.any():
        return float("nan")
    errors = np.column_stack([status[f"error_{j}"] for j in WAM_JOINTS])[window]
    return float(np.abs(errors).max())


def _run_once(
    mass_kg: float,
    com_in_tool_m: Sequence[float],
    *,
    known: bool,
    time_scale: float,
    log_dir: Path | None,
    ident_timeout_s: float,
) -> dict[str, Any]:
    sim_args = [
        "--payload-kg",
        repr(float(mass_kg)),
        "--payload-com",
        *(repr(float(v)) for v in com_in_tool_m),
    ]
    stack = Stack(
        "wam",
        [wam_host(CONTROLLER, args=("--status-every", "1", "--no-preload"))],
        claims_for(CONTROLLER, WAM_JOINTS),
        log_dir=log_dir,
        sim_args=sim_args,
    )
    limits = _limits(time_scale)
    durations = _durations(EXCITATION, START, limits)
    with stack as s:
        s.processes["ident"] = s.group.start_module(
            "ident",
            "services.ident",
            [
                "--estimator",
                "payload",
                "--robot",
                "wam",
                "--decimation",
                "100",
                *bus_args(s.peer_config()),
            ],
        )
        _wait_alive(s, "ident")
        estimates = s.collect(s.keys.estimate("wam"), ParameterEstimate)
        states = s.joint_states("wam")
        status = s.collect(s.keys.status("wam", CONTROLLER), ControllerStatus)
        time.sleep(0.3)
        s.set_initial_state(dict(zip(WAM_JOINTS, START)))
        params: dict[str, Any] = dict(limits)
        if known:
            params.update(
                payload_mass_kg=float(mass_kg),
                payload_com_in_tool_m=[float(v) for v in com_in_tool_m],
            )
        s.set_parameters(HOST, CONTROLLER, params)
        s.step(1)
        excite = _one_pass(s, durations, 0.001)
        # the identifier reads the queue at its own pace: wait until it has the whole pass
        last_tick = int(round(excite[1] * 1000)) - 1
        pushed: dict[str, Any] | None = None
        deadline = time.monotonic() + ident_timeout_s
        while time.monotonic() < deadline:
            got = estimates.messages()
            if got and got[-1].tick >= last_tick - 100:
                break
            time.sleep(0.1)
        got = estimates.messages()
        candidate = gate(got)
        if not known and candidate is not None:
            s.set_parameters(HOST, CONTROLLER, candidate)
            pushed = candidate
        # back to the start pose under the pushed model, unmeasured: the first pass may have left
        # the wrist far off (its tiny inertia gives the unknown payload's torques little resistance)
        s.publish(s.keys.reference("wam", CONTROLLER), JointTarget(position=START))
        time.sleep(0.05)
        s.step(int(round(RECOVER_S * 1000)))
        measure = _one_pass(s, durations, excite[1] + RECOVER_S)
        time.sleep(0.2)
        t, q, _, tau = joint_rows(states.messages(), WAM_JOINTS)
        st = status_table(status.messages())
        got = estimates.messages()
    final = got[-1] if got else None
    return {
        "t": t,
        "q": q,
        "tau": tau,
        "status": st,
        "pushed": pushed,
        "estimates": [(e.stamp_ns * 1e-9, *e.values[:4], e.converged) for e in got],
        "estimate_at_push": candidate,
        "final_estimate": None if final is None else list(final.values[:4]),
        "excite_s": excite,
        "measure_s": measure,
        "error_excite_rad": _phase_error(st, *excite),
        "error_measure_rad": _phase_error(st, *measure),
    }


def run(
    mass_kg: float = 2.0,
    com_in_tool_m: Sequence[float] = (0.05, 0.0, 0.0),
    *,
    time_scale: float = 0.5,
    log_dir: Path | None = None,
    ident_timeout_s: float = 60.0,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The payload scenario (module docstring); returns (summary, data).

    Args:
        mass_kg: The simulator's payload mass [kg].
        com_in_tool_m: Its centre of mass in the tool frame [m].
        time_scale: The WAM's velocity/acceleration/jerk limits × s, s², s³ for the moves.
        log_dir: Where the processes' logs go.
        ident_timeout_s: How long to wait for the identifier to catch up with the pass [s].
    """
    com = [float(v) for v in com_in_tool_m]
    unknown = _run_once(
        mass_kg,
        com,
        known=False,
        time_scale=time_scale,
        log_dir=log_dir,
        ident_timeout_s=ident_timeout_s,
    )
    known = _run_once(
        mass_kg,
        com,
        known=True,
        time_scale=time_scale,
        log_dir=log_dir,
        ident_timeout_s=ident_timeout_s,
    )
    pushed = unknown["pushed"]
    est = unknown["estimate_at_push"] or {}
    m_hat = est.get("payload_mass_kg", float("nan"))
    c_hat = est.get("payload_com_in_tool_m", [float("nan")] * 3)
    err = unknown["error_measure_rad"]
    err_known = known["error_measure_rad"]
    summary = {
        "scenario": "payload",
        "payload_mass_true_kg": float(mass_kg),
        "payload_com_true_in_tool_m": com,
        "payload_mass_estimate_kg": float(m_hat),
        "payload_com_estimate_in_tool_m": [float(v) for v in c_hat],
        "payload_mass_error_relative": float(abs(m_hat - mass_kg) / mass_kg)
        if mass_kg > 0
        else float("nan"),
        "payload_com_error_m": float(np.linalg.norm(np.subtract(c_hat, com))),
        "pushed": pushed is not None,
        "estimates_published": len(unknown["estimates"]),
        "arm_tracking_error_rad": err,
        "arm_tracking_error_known_rad": err_known,
        "arm_tracking_error_ratio_identified_over_known": float(err / err_known)
        if err_known > 0
        else float("nan"),
        "arm_tracking_error_unknown_rad": unknown["error_excite_rad"],
        "position_error_m": None,
        "heading_error_rad": None,
        "base_goal": "not run: the payload scenario runs on the fixed-base wam world (the base part is left to do)",
        "time_scale": float(time_scale),
        "duration_per_pass_s": float(unknown["measure_s"][1] - unknown["measure_s"][0]),
    }
    return summary, {"unknown": unknown, "known": known}


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """The payload estimate against time, and the tracking error of both runs."""
    files: list[Path] = []
    est = np.array([row[:5] for row in data["unknown"]["estimates"]], dtype=float).reshape(-1, 5)
    if len(est):
        files.append(
            line_plot(
                directory / "payload_estimate.png",
                est[:, 0],
                {"mass [kg]": est[:, 1]},
                xlabel="t [s]",
                ylabel="m [kg]",
                title="payload: identified mass",
            )
        )
        files.append(
            line_plot(
                directory / "payload_com_estimate.png",
                est[:, 0],
                {f"c_{a} [m]": est[:, 2 + i] for i, a in enumerate("xyz")},
                xlabel="t [s]",
                ylabel="COM in tool frame [m]",
                title="payload: identified centre of mass",
            )
        )
    series = {}
    for name in ("unknown", "known"):
        st = data[name]["status"]
        if len(st["t"]):
            series[f"{name} run"] = (st["t"], st["error_norm"])
    if series:
        t_ref = next(iter(series.values()))[0]
        files.append(
            line_plot(
                directory / "payload_tracking_error.png",
                t_ref,
                {k: np.interp(t_ref, t, v) for k, (t, v) in series.items()},
                xlabel="t [s]",
                ylabel="|q_r − q| [rad]",
                title="payload: tracking error (identified payload pushed after the first pass)",
            )
        )
    return files


__all__ = ["run", "plot", "gate", "EXCITATION", "CONTROLLER"]
