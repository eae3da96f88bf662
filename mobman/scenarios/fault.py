"""Scenario ``fault``.

The WAM controller host is killed (SIGKILL) mid-motion; the supervisor's fallback takes over from a
second host.

World ``wam``. ``wam_trajectory`` (host ``wam_ctrl``) moves home → initial; its fallback
``wam_backup_hold`` (``gravity_hold``, host ``wam_backup``, config/fault.yaml) waits inactive on
the backup host; the supervisor runs beside them. At ``kill_at_s`` (sim time) wam_ctrl is killed
while the harness keeps stepping the lockstep simulator. Measured:

* ``detection_s``: wall-clock time from the kill to the supervisor's ``host_lost`` event;
* ``safe_command_latency_ticks``: ticks from the kill until the arm's interfaces are safe — the
  simulator's watchdog trip or the fallback's takeover tick (``switched at tick N``), whichever
  comes first (in lockstep the simulator waits for the dead owner up to its deadline on each of
  these ticks and applies the safe command);
* ``fallback_s`` / ``fallback_controller``: the supervisor's ``fallback`` event and the owner of
  the arm's interfaces afterwards; ``fallback_active`` whether its commands are applied;
* the final state: joint velocity and drift of the arm from the pose at the kill.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.msgs import ActivityEvent, ClaimsReply, Empty, JointTarget
from mobman.resources import config_file
from mobman.runtime.launch import bus_args
from mobman.scenarios.harness import WAM_JOINTS, HostSpec, Stack, claims_for, joint_rows, wam_host
from mobman.scenarios.plotting import line_plot

CONFIG = config_file("fault.yaml")
CONTROLLER, FALLBACK = "wam_trajectory", "wam_backup_hold"


def run(
    *,
    kill_at_s: float = 1.0,
    duration_s: float = 4.0,
    chunk_ticks: int = 50,
    log_dir: Path | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Kill wam_ctrl at ``kill_at_s``; returns (summary, data)."""
    from mobman.scenarios.wam_step import POSES

    hosts = [
        wam_host(CONTROLLER, config=CONFIG, args=("--status-every", "10")),
        HostSpec("services.wam_ctrl", "wam_backup", (), CONFIG),
    ]
    stack = Stack(
        "wam", hosts, claims_for(CONTROLLER, WAM_JOINTS), log_dir=log_dir, placement="isolated"
    )
    events: list[tuple[float, ActivityEvent]] = []
    with stack as s:
        s.set_initial_state(dict(zip(WAM_JOINTS, POSES["home"])))
        s.step(1)
        sup = s.group.start_module(
            "supervisor",
            "services.supervisor",
            ["--config", str(CONFIG), "--no-spawn", *bus_args(s.peer_config())],
        )
        s.processes["supervisor"] = sup
        watcher = s.bus.liveliness_watcher(s.keys.alive("supervisor"))
        deadline = time.monotonic() + s.wait_s
        while not watcher.wait_for(s.keys.alive("supervisor"), True, 0.2):
            if not sup.alive() or time.monotonic() > deadline:
                raise RuntimeError(f"supervisor did not come up:\n{sup.log_tail()}")
        activity = s.collect(s.keys.activity("*"), ActivityEvent)
        states = s.joint_states("wam")
        time.sleep(0.5)
        s.publish(
            s.keys.reference("wam", CONTROLLER), JointTarget(position=tuple(POSES["initial"]))
        )
        time.sleep(0.05)
        kill_tick = int(round(kill_at_s * 1000))
        s.step(kill_tick - 1)
        s.processes.pop("wam_ctrl").kill()
        killed_wall = time.monotonic()
        done = kill_tick
        total = int(round(duration_s * 1000))
        while done < total:
            s.step(min(chunk_ticks, total - done))
            done += chunk_ticks
            for m in activity.subscriber.drain():
                events.append((m.receive_ns * 1e-9, m.message))
        time.sleep(0.3)
        for m in activity.subscriber.drain():
            events.append((m.receive_ns * 1e-9, m.message))
        claims = s.call_sim("get_claims", Empty(), ClaimsReply)
        t, q, qd, _ = joint_rows(states.messages(), WAM_JOINTS)
    data = {
        "t": t,
        "q": q,
        "qd": qd,
        "events": events,
        "killed_wall": killed_wall,
        "kill_tick": kill_tick,
        "claims": dict(claims.claims),
    }
    return summarize(data), data


def _first(
    events: list[tuple[float, ActivityEvent]], kind: str, source: str | None = None
) -> tuple[float, ActivityEvent] | None:
    for when, ev in events:
        if ev.kind == kind and (source is None or ev.source == source):
            return when, ev
    return None


def summarize(data: dict[str, Any]) -> dict[str, Any]:
    """The summary (see the module docstring)."""
    t, q, qd, events, k0 = data["t"], data["q"], data["qd"], data["events"], data["kill_tick"]
    killed = data["killed_wall"]
    lost = _first(events, "host_lost")
    fallback = _first(events, "fallback")
    trip = next(
        (
            (w, ev)
            for w, ev in events
            if ev.source == "sim" and "watchdog" in (ev.kind + ev.message) and ev.tick >= k0
        ),
        None,
    )
    owners = {data["claims"].get(f"{j}/effort") for j in WAM_JOINTS}
    owner = owners.pop() if len(owners) == 1 else None
    i0 = int(np.searchsorted(t, k0 * 1e-3))
    import re

    found = (
        re.search(r"switched at tick (\d+)", fallback[1].message) if fallback is not None else None
    )
    takeover = int(found.group(1)) if found else None
    # the lockstep simulator gives the dead owner's interfaces the safe command on every tick it
    # misses (from the kill) until the watchdog trips or the fallback owns them, whichever is first
    ends = [x for x in (None if trip is None else int(trip[1].tick), takeover) if x is not None]
    return {
        "scenario": "fault",
        "kill_tick": k0,
        "detection_s": None if lost is None else float(lost[0] - killed),
        "watchdog_trip_tick": None if trip is None else int(trip[1].tick),
        "takeover_tick": takeover,
        "safe_command_latency_ticks": (min(ends) - k0) if ends else None,
        "fallback_s": None if fallback is None else float(fallback[0] - killed),
        "fallback_message": None if fallback is None else fallback[1].message,
        "fallback_controller": owner,
        "fallback_active": owner == FALLBACK,
        "final_joint_speed_rad_s": float(np.abs(qd[-1]).max()) if len(qd) else None,
        "final_joint_drift_rad": float(np.abs(q[-1] - q[min(i0, len(q) - 1)]).max())
        if len(q)
        else None,
        "events": [f"{ev.source}:{ev.kind}@{ev.tick}" for _, ev in events],
    }


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """Arm joint positions around the kill."""
    t, q = data["t"], data["q"]
    return [
        line_plot(
            directory / "fault_positions.png",
            t,
            {j: q[:, i] for i, j in enumerate(WAM_JOINTS)},
            xlabel="t [s]",
            ylabel="q [rad]",
            title=f"WAM host killed at t = {data['kill_tick'] * 1e-3:.2f} s",
        )
    ]


__all__ = ["run", "summarize", "plot"]
