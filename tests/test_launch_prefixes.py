"""Two stacks with different key prefixes on ONE Zenoh network (one router) do not interfere."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from mobman.bus import Bus, BusConfig, Keys
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import Empty, JointState, SimControlReply, SimStats, StepRequest
from mobman.runtime.launch import ProcessGroup, bus_args, free_port

WHEELS = WHEEL_JOINTS


def _peer(router: str, prefix: str) -> BusConfig:
    return BusConfig(
        mode="peer", connect=(router,), listen=(f"tcp/127.0.0.1:{free_port()}",), prefix=prefix
    )


@pytest.mark.slow
def test_two_prefixes_on_one_router_do_not_interfere(tmp_path: Path) -> None:
    """Stepping one stack moves only its own clock and joint states; no stack sees the other's commands."""
    port = free_port()
    router = f"tcp/127.0.0.1:{port}"
    prefixes = (f"a{port}", f"b{port}")
    claims = [a for w in WHEELS for a in ("--claim", f"{w}/effort=twil_effort")]
    with ProcessGroup(tmp_path) as group:
        group.start_module("router", "services.router", ["--listen", router])
        time.sleep(0.5)
        for p in prefixes:
            group.start_module(
                f"sim_{p}",
                "services.sim",
                [
                    "--world",
                    "twil",
                    "--mode",
                    "lockstep",
                    "--start-paused",
                    *claims,
                    *bus_args(_peer(router, p)),
                ],
            )
            group.start_module(
                f"host_{p}",
                "services.twil_ctrl",
                ["--activate", "twil_effort", "--no-preload", *bus_args(_peer(router, p))],
            )
        with Bus(_peer(router, "observer")) as bus:
            watcher = bus.liveliness_watcher("**")
            for p in prefixes:
                for key in ("sim", "host/twil_ctrl"):
                    assert watcher.wait_for(f"{p}/alive/{key}", True, 60.0), (
                        key,
                        [x.log_tail() for x in group.processes],
                    )
            states = {
                p: bus.subscriber(
                    Keys(p).joint_states("twil"), JointState, mode="queue", depth=100_000
                )
                for p in prefixes
            }
            time.sleep(0.5)
            a, b = (Keys(p) for p in prefixes)
            reply_a = bus.call(a.sim("step"), StepRequest(ticks=300), SimControlReply, timeout_s=60)
            reply_b = bus.call(b.sim("step"), StepRequest(ticks=100), SimControlReply, timeout_s=60)
            time.sleep(0.3)
            stats = {
                p: bus.call(Keys(p).sim("stats"), Empty(), SimStats, timeout_s=10) for p in prefixes
            }
            ticks = {p: {r.message.tick for r in states[p].drain()} for p in prefixes}
    assert (reply_a.tick, reply_b.tick) == (300, 100)
    assert max(ticks[prefixes[0]]) == 299 and max(ticks[prefixes[1]]) == 99
    for p in prefixes:
        assert (
            stats[p].misses == 0 and stats[p].rejected_commands == 0 and stats[p].late_commands == 0
        ), stats[p]
