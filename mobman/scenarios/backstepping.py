"""Thesis §5.5: drive the Twil base to a goal pose with the non-smooth backstepping controller.

``twil_backstepping`` (linearization ∘ coordinate transform ∘ non-smooth law ∘ backstepping,
thesis §3.3) runs in the Twil host from the start pose (0, 0, 0); the goal (odom frame, which
starts at the world origin) is sent at tick 1. The run ends ``settle_s`` after the ground truth is
within the tolerances (default 2 cm, 2°), or at ``duration_s`` (``until="settled"``: ``settle_s`` after
the controller's own ``goal_reached`` flag, for :mod:`mobman.scenarios.backstepping_set`). Measured: the final ground-truth
and odometry poses and their errors, the time the tolerances were first reached (and held to the
end), the largest wheel torque, and u − η (the backstepping errors e1, e2, which must vanish).

:func:`run_realtime` runs the same goal on the whole stack of ``docker-compose.yml`` (router,
simulator in ``realtime`` mode at 1 kHz, both controller hosts, ident, supervisor and the
recorder), switched to ``twil_backstepping`` through the supervisor as an operator would, in
wall-clock time; it adds the simulator's counters (fresh / held / safe owner-ticks, watchdog trips)
to the summary.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.models.differential_drive import wrap_angle
from mobman.msgs import (
    BaseGoal,
    BasePose,
    ClaimsReply,
    ControllerStatus,
    Empty,
    JointEffortCommand,
    ListControllersReply,
    SimStats,
    SwitchReply,
    SwitchRequest,
)
from mobman.runtime.launch import Machine
from mobman.scenarios.harness import (
    TWIL_WHEELS,
    Stack,
    claims_for,
    command_rows,
    pose_rows,
    status_table,
    twil_host,
)
from mobman.scenarios.plotting import line_plot

CONTROLLER = "twil_backstepping"


def run(
    goal: tuple[float, float, float],
    *,
    duration_s: float = 30.0,
    tolerance_m: float = 0.02,
    tolerance_rad: float = math.radians(2.0),
    settle_s: float = 1.0,
    chunk_ticks: int = 500,
    parameters: dict[str, Any] | None = None,
    log_dir: Path | None = None,
    placement: str | None = None,
    sim_args: tuple[str, ...] = (),
    until: str = "ground_truth",
    robot: str | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Drive from (0, 0, 0) to ``goal`` = (x [m], y [m], θ [rad]); returns (summary, data).

    ``robot``: a robot file (path or packaged name) to drive instead of the thesis's bare Twil:
    its base group's generated ``<base>_backstepping``, every arm holding its initial pose
    (:func:`mobman.scenarios.any_robot.robot_stack`).

    ``parameters`` are set on the controller (``set_parameters``) before the goal is sent;
    ``placement`` says where the controller host runs (:class:`Stack`). ``until`` says when the
    run ends: ``ground_truth`` — ``settle_s`` after the ground truth is within the tolerances;
    ``settled`` — ``settle_s`` after the controller's own ``goal_reached`` flag (judged on its
    odometry, :mod:`mobman.control.goal`) rose and held, so the final ground-truth error is where
    the base *ends* on its own, not where an outside observer stopped it. Either way at most
    ``duration_s`` of simulation time.
    """
    if until not in ("ground_truth", "settled"):
        raise ValueError(f"until {until!r}: use ground_truth or settled")
    gx, gy, gth = (float(v) for v in goal)
    base, controller, wheels, host = "twil", CONTROLLER, TWIL_WHEELS, "twil_ctrl"
    if robot is None:
        stack = Stack(
            "twil",
            [twil_host(CONTROLLER, args=("--status-every", "1"))],
            claims_for(CONTROLLER, TWIL_WHEELS),
            log_dir=log_dir,
            sim_args=sim_args,
            **({"placement": placement} if placement else {}),
        )
    else:
        from mobman.control.generate import host_of_group
        from mobman.description import load_robot_file
        from mobman.scenarios.any_robot import robot_stack

        rf = load_robot_file(robot)
        if not rf.bases:
            raise ValueError(f"robot {rf.name} has no diff_drive group to drive")
        group = rf.bases[0]
        base, controller, wheels = group.name, f"{group.name}_backstepping", group.wheels
        host = host_of_group(base)
        activate = {a.name: f"{a.name}_hold" for a in rf.arms}
        stack = robot_stack(
            rf,
            robot,
            {**activate, base: controller},
            log_dir=log_dir,
            host_args=("--status-every", "1"),
        )
        stack.sim_args = sim_args
        if placement:
            stack.placement = placement
    reached_at: float | None = None
    settled_at: float | None = None  # since when the controller's goal_reached has held
    examined = 0  # status messages looked at
    with stack as s:
        truth = s.collect(s.keys.ground_truth(base), BasePose)
        odometry = s.collect(s.keys.odometry(base), BasePose)
        commands = s.collect(s.keys.effort_command(base, controller), JointEffortCommand)
        status = s.collect(s.keys.status(base, controller), ControllerStatus)
        if parameters:
            s.set_parameters(host, controller, parameters)  # raises if the host refuses them
        s.step(1)
        s.publish(
            s.keys.reference(base, controller),
            BaseGoal(x_m=gx, y_m=gy, theta_rad=gth, frame="odom"),
        )
        time.sleep(0.05)
        total = int(round(duration_s * 1000))
        done = 0
        while done < total:
            n = min(chunk_ticks, total - done)
            s.step(n)
            done += n
            # drain every collector each chunk: undrained Zenoh channels stall the publishers
            # (BLOCK congestion control) after ~14 s of sim time at 1 kHz
            odometry.messages()
            commands.messages()
            statuses = status.messages()
            rows = truth.messages()
            if until == "settled":
                for m in statuses[examined:]:
                    if not (m.goal_reached and m.accepted_references >= 1):  # about our goal only
                        settled_at = None
                    elif settled_at is None:
                        settled_at = m.stamp_ns * 1e-9
                examined = len(statuses)
                if (
                    settled_at is not None
                    and statuses
                    and statuses[-1].stamp_ns * 1e-9 >= settled_at + settle_s
                ):
                    break
                continue
            if not rows:
                continue
            if reached_at is None:
                last = rows[-1]
                if _within(last, gx, gy, gth, tolerance_m, tolerance_rad):
                    # first time inside (and held since): search back in this chunk
                    reached_at = last.stamp_ns * 1e-9
                    for m in reversed(rows[-n:]):
                        if not _within(m, gx, gy, gth, tolerance_m, tolerance_rad):
                            break
                        reached_at = m.stamp_ns * 1e-9
            elif rows[-1].stamp_ns * 1e-9 >= reached_at + settle_s:
                break
        time.sleep(0.1)
        gt = pose_rows(truth.messages())
        od = pose_rows(odometry.messages())
        cmd = command_rows(commands.messages(), wheels)
        st = status_table(status.messages())
    # holding to the end: the tolerance must hold from reached_at on
    inside = np.array(
        [_within_row(r, gx, gy, gth, tolerance_m, tolerance_rad) for r in gt], dtype=bool
    )
    if until == "settled" and len(inside) and inside[-1]:
        outside = np.nonzero(~inside)[0]
        reached_at = float(gt[outside[-1] + 1, 0]) if len(outside) else float(gt[0, 0])
    if reached_at is not None and not inside[gt[:, 0] >= reached_at].all():
        later = np.nonzero(~inside)[0]
        reached_at = float(gt[later[-1] + 1, 0]) if later[-1] + 1 < len(gt) else None
    data = {
        "ground_truth": gt,
        "odometry": od,
        "commands": cmd,
        "status": st,
        "parameters": dict(parameters or {}),
    }
    summary = summarize((gx, gy, gth), data, reached_at)
    summary["until"] = until
    if until == "settled":
        summary["settled_time_s"] = settled_at
    return summary, data


def run_realtime(
    goal: tuple[float, float, float],
    *,
    placement: str | None = None,
    duration_s: float = 30.0,
    tolerance_m: float = 0.02,
    tolerance_rad: float = math.radians(2.0),
    settle_s: float = 1.0,
    log_dir: Path | None = None,
    hosts_on: Machine | None = None,
    address: str = "127.0.0.1",
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The goal on the whole compose stack with the simulator in realtime mode (1 kHz wall clock).

    Returns (summary, data) like :func:`run`, the summary with ``mode``, ``placement`` and the
    simulator's counters of the approach.

    ``hosts_on`` (a :class:`~mobman.runtime.launch.Machine`, placement ``isolated``) runs both
    controller hosts on another machine; ``address`` is where the router and this machine's
    services listen (one that machine reaches; default loopback).

    The supervisor switches ``twil_effort`` → ``twil_backstepping`` (BEST_EFFORT: on ``twil`` the
    WAM host has no robot), then the goal is published; the run ends ``settle_s`` of wall-clock
    time after the ground truth is within the tolerances, or after ``duration_s``.
    """
    import tempfile

    from mobman.runtime.launch import free_port
    from mobman.runtime.stack import COMPOSE_FILE, LocalStack, load_topology, stack_variables
    from mobman.scenarios.harness import default_placement

    placement = placement or default_placement()
    gx, gy, gth = (float(v) for v in goal)
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="mobman_rt_"))
    port = free_port(address)
    prefix = f"rt{port}"
    variables = stack_variables(
        prefix=prefix,
        world="twil",
        realtime=True,
        record=log_dir / "stack.mcap",
        router_port=port,
        router_host=address,
    )
    topology = load_topology(COMPOSE_FILE, variables).placed(placement)
    machines = {} if hosts_on is None else {"twil_ctrl": hosts_on, "wam_ctrl": hosts_on}
    reached_at: float | None = None
    with LocalStack(
        topology,
        prefix,
        log_dir,
        profiles=("record",),
        router_port=port,
        router_host=address,
        wait_s=90.0,
        machines=machines,
    ) as stack:
        bus = stack._bus
        keys = f"{prefix}/twil"
        truth = bus.subscriber(f"{keys}/ground_truth", BasePose, mode="queue", depth=10**7)
        odometry = bus.subscriber(f"{keys}/odometry", BasePose, mode="queue", depth=10**7)
        commands = bus.subscriber(
            f"{keys}/effort_command/{CONTROLLER}", JointEffortCommand, mode="queue", depth=10**7
        )
        status = bus.subscriber(
            f"{keys}/{CONTROLLER}/status", ControllerStatus, mode="queue", depth=10**6
        )
        # every token is up, but the supervisor builds its registry from the hosts asynchronously
        known_by = time.monotonic() + 30.0
        while CONTROLLER not in {
            c.name
            for c in bus.call(
                f"{prefix}/supervisor/list_controllers",
                Empty(),
                ListControllersReply,
                timeout_s=5.0,
            ).controllers
        }:
            if time.monotonic() > known_by:
                raise RuntimeError(
                    f"the supervisor does not know {CONTROLLER} after 30 s (logs in {log_dir})"
                )
            time.sleep(0.1)
        reply = bus.call(
            f"{prefix}/supervisor/switch",
            SwitchRequest(
                activate=(CONTROLLER,),
                deactivate=("twil_effort",),
                strictness="BEST_EFFORT",
                timeout_s=10.0,
            ),
            SwitchReply,
            timeout_s=20.0,
        )
        if (
            not reply.ok
            or CONTROLLER
            not in bus.call(
                f"{prefix}/sim/get_claims", Empty(), ClaimsReply, timeout_s=5.0
            ).claims.values()
        ):
            raise RuntimeError(f"switch to {CONTROLLER} failed: {reply.message}")
        goal_pub = bus.publisher(f"{keys}/{CONTROLLER}/reference", BaseGoal)
        time.sleep(0.2)  # let the new publisher meet the host's subscriber
        for sub in (truth, odometry, commands, status):
            sub.drain()
        s0 = bus.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=5.0)
        goal_pub.put(BaseGoal(x_m=gx, y_m=gy, theta_rad=gth, frame="odom"))
        t_goal = s0.stamp_ns * 1e-9
        rows: list[BasePose] = []
        others: dict[str, list[Any]] = {"odometry": [], "commands": [], "status": []}
        end = time.monotonic() + duration_s
        settled_by = float("inf")
        while time.monotonic() < min(end, settled_by):
            time.sleep(0.1)
            fresh = [r.message for r in truth.drain()]
            rows += fresh
            others["odometry"] += [r.message for r in odometry.drain()]
            others["commands"] += [r.message for r in commands.drain()]
            others["status"] += [r.message for r in status.drain()]
            if (
                fresh
                and settled_by == float("inf")
                and _within(fresh[-1], gx, gy, gth, tolerance_m, tolerance_rad)
            ):
                settled_by = time.monotonic() + settle_s
        s1 = bus.call(f"{prefix}/sim/stats", Empty(), SimStats, timeout_s=5.0)
        stack.poll()
        dead = [r.name for r in stack.status() if not r.running]
        if dead:
            raise RuntimeError(f"services died during the run: {dead} (logs in {log_dir})")
    rows = [m for m in rows if m.stamp_ns * 1e-9 >= t_goal]

    def shifted(a: np.ndarray) -> np.ndarray:
        if len(a):
            a[:, 0] -= t_goal
        return a

    gt = shifted(pose_rows(rows))
    od = shifted(pose_rows(others["odometry"]))
    cmd = shifted(command_rows(others["commands"], TWIL_WHEELS))
    st = status_table(others["status"])
    if "t" in st:
        st["t"] = st["t"] - t_goal
    inside = np.array(
        [_within_row(r, gx, gy, gth, tolerance_m, tolerance_rad) for r in gt], dtype=bool
    )
    if inside.any() and inside[-1]:
        later = np.nonzero(~inside)[0]
        reached_at = float(gt[later[-1] + 1, 0]) if len(later) else float(gt[0, 0])
    data = {"ground_truth": gt, "odometry": od, "commands": cmd, "status": st, "parameters": {}}
    summary = summarize((gx, gy, gth), data, reached_at)

    def delta(a: dict[str, int], b: dict[str, int]) -> int:
        return sum(b.values()) - sum(a.values())

    owner_ticks = max(
        delta(s0.fresh_by_controller, s1.fresh_by_controller)
        + delta(s0.stale_by_controller, s1.stale_by_controller)
        + delta(s0.safe_by_controller, s1.safe_by_controller),
        1,
    )
    summary.update(
        {
            "mode": "realtime",
            "placement": placement,
            "services": sorted(stack.processes),
            "sim_ticks": s1.ticks - s0.ticks,
            "sim_real_time_factor": (s1.stamp_ns - s0.stamp_ns)
            * 1e-9
            / max(s1.wall_s - s0.wall_s, 1e-9),
            "fresh_pct": 100.0
            * delta(s0.fresh_by_controller, s1.fresh_by_controller)
            / owner_ticks,
            "stale_pct": 100.0
            * delta(s0.stale_by_controller, s1.stale_by_controller)
            / owner_ticks,
            "safe_pct": 100.0 * delta(s0.safe_by_controller, s1.safe_by_controller) / owner_ticks,
            "watchdog_trips": s1.watchdog_trips - s0.watchdog_trips,
            "recording": str(log_dir / "stack.mcap"),
        }
    )
    return summary, data


def _within(m: BasePose, gx: float, gy: float, gth: float, tol_m: float, tol_rad: float) -> bool:
    return (
        math.hypot(m.x_m - gx, m.y_m - gy) < tol_m and abs(wrap_angle(m.theta_rad - gth)) < tol_rad
    )


def _within_row(
    r: np.ndarray, gx: float, gy: float, gth: float, tol_m: float, tol_rad: float
) -> bool:
    return math.hypot(r[1] - gx, r[2] - gy) < tol_m and abs(wrap_angle(float(r[3] - gth))) < tol_rad


def summarize(
    goal: tuple[float, float, float], data: dict[str, Any], reached_at: float | None
) -> dict[str, Any]:
    """The summary of one run."""
    gx, gy, gth = goal
    gt, od, cmd, st = data["ground_truth"], data["odometry"], data["commands"], data["status"]
    fx, fy, fth = gt[-1, 1:4]
    ox, oy, oth = od[-1, 1:4]
    e1 = st["u1"] - st["eta1"] if "u1" in st else np.zeros(0)
    e2 = st["u2"] - st["eta2"] if "u2" in st else np.zeros(0)
    late = st["t"] >= 2.0 if "t" in st else np.zeros(0, dtype=bool)
    at_goal = st.get("at_goal", np.zeros(0))
    before_brake = late & (at_goal < 0.5) if len(at_goal) else late
    return {
        "scenario": "backstepping",
        "goal": [gx, gy, gth],
        "parameters": data.get("parameters", {}),
        "final_pose_ground_truth": [float(fx), float(fy), float(fth)],
        "final_pose_odometry": [float(ox), float(oy), float(oth)],
        "position_error_m": float(math.hypot(fx - gx, fy - gy)),
        "heading_error_rad": abs(wrap_angle(float(fth - gth))),
        "odometry_position_error_m": float(math.hypot(ox - gx, oy - gy)),
        "odometry_drift_m": float(math.hypot(ox - fx, oy - fy)),
        "time_s": reached_at,
        "run_time_s": float(gt[-1, 0]),
        "max_abs_effort_nm": float(np.abs(cmd[:, 1:]).max()) if len(cmd) else 0.0,
        "max_abs_u_minus_eta_after_2s": [
            float(np.abs(e1[before_brake]).max()) if before_brake.any() else 0.0,
            float(np.abs(e2[before_brake]).max()) if before_brake.any() else 0.0,
        ],
        "max_abs_u_minus_eta_first_1s": [
            float(np.abs(e1[st["t"] < 1.0]).max()) if len(e1) else 0.0,
            float(np.abs(e2[st["t"] < 1.0]).max()) if len(e2) else 0.0,
        ],
        "final_u_minus_eta": [float(e1[-1]) if len(e1) else 0.0, float(e2[-1]) if len(e2) else 0.0],
        "status_ok": bool(st["ok"].all()) if len(st["ok"]) else True,
        "ticks": int(len(gt)),
    }


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """Thesis Figs. 65–70.

    Wheel torques τ_right, τ_left over time (Fig. 65, ``backstepping_torques.png``, the commanded
    efforts), x, y, x–y, heading, η1, η2, u1, u2.
    """
    gt, cmd, st = data["ground_truth"], data["commands"], data["status"]
    t = gt[:, 0]
    d = directory
    out = [
        line_plot(
            d / "backstepping_torques.png",
            cmd[:, 0],
            {"τ right": cmd[:, 1], "τ left": cmd[:, 2]},
            xlabel="t [s]",
            ylabel="τ [N·m]",
            title="Fig. 65: wheel torques (backstepping)",
        ),
        line_plot(
            d / "backstepping_x.png",
            t,
            {"x": gt[:, 1]},
            xlabel="t [s]",
            ylabel="x [m]",
            title="x(t)",
        ),
        line_plot(
            d / "backstepping_y.png",
            t,
            {"y": gt[:, 2]},
            xlabel="t [s]",
            ylabel="y [m]",
            title="y(t)",
        ),
        line_plot(
            d / "backstepping_xy.png",
            gt[:, 1],
            {"ground truth": gt[:, 2], "odometry": data["odometry"][:, 2]},
            xs={"odometry": data["odometry"][:, 1]},
            xlabel="x [m]",
            ylabel="y [m]",
            title="x–y",
            equal_axes=True,
        ),
        line_plot(
            d / "backstepping_heading.png",
            t,
            {"θ": gt[:, 3]},
            xlabel="t [s]",
            ylabel="θ [rad]",
            title="heading",
        ),
    ]
    if "eta1" in st:
        ts = st["t"]
        out += [
            line_plot(
                d / "backstepping_eta1_u1.png",
                ts,
                {"η1": st["eta1"], "u1": st["u1"]},
                xlabel="t [s]",
                ylabel="[m/s]",
                title="η1 and u1",
            ),
            line_plot(
                d / "backstepping_eta2_u2.png",
                ts,
                {"η2": st["eta2"], "u2": st["u2"]},
                xlabel="t [s]",
                ylabel="[rad/s]",
                title="η2 and u2",
            ),
            line_plot(
                d / "backstepping_eta1.png",
                ts,
                {"η1": st["eta1"]},
                xlabel="t [s]",
                ylabel="η1 [m/s]",
                title="η1",
            ),
            line_plot(
                d / "backstepping_eta2.png",
                ts,
                {"η2": st["eta2"]},
                xlabel="t [s]",
                ylabel="η2 [rad/s]",
                title="η2",
            ),
            line_plot(
                d / "backstepping_u1.png",
                ts,
                {"u1": st["u1"]},
                xlabel="t [s]",
                ylabel="u1 [m/s]",
                title="u1",
            ),
            line_plot(
                d / "backstepping_u2.png",
                ts,
                {"u2": st["u2"]},
                xlabel="t [s]",
                ylabel="u2 [rad/s]",
                title="u2",
            ),
        ]
    return out


__all__ = ["run", "plot", "summarize", "CONTROLLER"]
