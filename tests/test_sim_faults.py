"""Fault injection: a controller killed mid-run, commands from non-owners, malformed payloads."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from mobman.msgs import ActivityEvent, Clock, JointEffortCommand, JointState, SimStats
from mobman.runtime.launch import wait_until
from services.sim.harness import Player, SimHarness

pytestmark = [pytest.mark.slow, pytest.mark.faults]

LEFT = "twil_wheel_left_joint"
RIGHT = "twil_wheel_right_joint"
CLAIMS = ["--claim", f"{LEFT}/effort=player", "--claim", f"{RIGHT}/effort=player"]
PLAYER = Player("twil", "player", (RIGHT, LEFT), (f"{RIGHT}@0=0.05", f"{LEFT}@0=0.05"))
WATCHDOG_TICKS = 10


def wheel_efforts(state: JointState) -> tuple[float, float]:
    by_name = dict(zip(state.names, state.effort))
    return by_name[RIGHT], by_name[LEFT]


def test_killed_controller_gets_the_safe_command_and_the_sim_goes_on(tmp_path: Path) -> None:
    """SIGKILL of the owner.

    Its wheels get zero effort within the watchdog window, a watchdog event is published, the sim
    keeps stepping, and a restarted owner recovers (another event).
    """
    args = [
        *CLAIMS,
        "--set",
        "lockstep_deadline_s=0.02",
        "--set",
        f"watchdog_ticks={WATCHDOG_TICKS}",
    ]
    with SimHarness(tmp_path, "twil", args, [PLAYER]) as h:
        assert h.bus is not None
        events = h.bus.subscriber(h.keys.activity("sim"), ActivityEvent, mode="queue")
        states = h.bus.subscriber(h.keys.joint_states("twil"), JointState, mode="queue")
        clock = h.bus.subscriber(h.keys.clock(), Clock, mode="latest")
        assert wait_until(lambda: h.call("stats", None, SimStats).ticks > 200, 10.0)
        h.player_procs["player"].kill()
        assert wait_until(lambda: "player" in h.call("stats", None, SimStats).tripped, 10.0)
        trip = next(
            e.message
            for e in iter(lambda: events.recv(2.0), None)
            if e.message.details.get("state") == "tripped"
        )
        assert (
            trip.details["controller"] == "player"
            and f"{LEFT}/effort" in trip.details["interfaces"]
        )
        # the sim keeps running without waiting for the dead owner
        tick_at_trip = h.call("stats", None, SimStats).tick
        time.sleep(0.3)
        assert clock.recv(1.0).message.tick > tick_at_trip + 100
        # safe command: the last tick with the player's efforts is followed by zeros, within the window
        stream = [r.message for r in states.drain()]
        driven = [s.tick for s in stream if wheel_efforts(s) == (0.05, 0.05)]
        last_driven = max(driven)
        after = [s for s in stream if s.tick > last_driven]
        assert after and all(wheel_efforts(s) == (0.0, 0.0) for s in after)
        assert trip.tick - last_driven <= WATCHDOG_TICKS + 1
        # a new player with the same name takes the interfaces back
        h.start_player(PLAYER)
        assert wait_until(lambda: not h.call("stats", None, SimStats).tripped, 10.0)
        recovered = [
            r.message for r in events.drain() if r.message.details.get("state") == "recovered"
        ]
        assert recovered and recovered[0].details["controller"] == "player"
        assert h.sim is not None and h.sim.alive()


def test_non_owner_and_malformed_commands_are_counted_and_harmless(tmp_path: Path) -> None:
    """Commands from a non-owner are rejected and counted, malformed payloads are counted by the bus, the owner's efforts stay applied and the sim never stops."""
    with SimHarness(tmp_path, "twil", CLAIMS, [PLAYER]) as h:
        assert h.bus is not None
        key = h.keys.effort_command("twil", "intruder")
        intruder = h.bus.publisher(key, JointEffortCommand)
        raw = h.bus.publisher(h.keys.effort_command("twil", "player"), JointEffortCommand)
        states = h.bus.subscriber(h.keys.joint_states("twil"), JointState, mode="latest")
        before = h.call("stats", None, SimStats)
        n = 20
        for _ in range(n):
            tick = states.recv(2.0).message.tick
            intruder.put(
                JointEffortCommand(controller="intruder", tick=tick, names=(LEFT,), effort=(9.0,))
            )
            # a sender lying about its name on another controller's key
            raw.put(
                JointEffortCommand(controller="intruder", tick=tick, names=(LEFT,), effort=(9.0,))
            )
        garbage = [
            b"\x00\xff garbage",
            b"{not json",
            b'{"controller": 5, "tick": "x", "names": [], "effort": []}',
            b'{"controller": "player", "tick": 1, "names": ["a", "b"], "effort": [1.0]}',
            b'{"controller": "player", "tick": 1, "names": ["a"], "effort": [NaN]}',
            b"[" * 100_000,
        ]
        for payload in garbage:
            raw.put_raw(payload, "application/json;mobman.JointEffortCommand")
        raw.put_raw(
            b'{"robot": "twil"}', "application/json;mobman.JointState"
        )  # wrong type on the key
        raw.put_raw(b"no encoding at all")
        expected_malformed = len(garbage) + 2
        assert wait_until(
            lambda: (
                h.call("stats", None, SimStats).malformed - before.malformed >= expected_malformed
            ),
            10.0,
        )
        after = h.call("stats", None, SimStats)
        assert after.rejected_commands - before.rejected_commands >= n
        assert after.ticks > before.ticks
        # the owner's efforts are what the wheels got, never the intruder's 9 N·m
        tail = [states.recv(2.0).message for _ in range(5)]
        assert all(wheel_efforts(s) in ((0.05, 0.05), (0.0, 0.0)) for s in tail)
        assert any(wheel_efforts(s) == (0.05, 0.05) for s in tail)
        assert h.sim is not None and h.sim.alive()
