"""Lockstep runs are reproducible bit for bit."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import Empty, JointState, SimControlReply, encode
from services.sim.harness import Player, SimHarness

pytestmark = pytest.mark.slow

TICKS = 400
WAM = tuple(f"wam_joint_{i}" for i in range(1, 8))
TWIL = WHEEL_JOINTS


def record(log_dir: Path) -> dict[str, list[bytes]]:
    """Encoded JointStates per robot of one twil_wam lockstep run with one player per robot."""
    claims = [a for j in TWIL for a in ("--claim", f"{j}/effort=base")]
    claims += [a for j in WAM for a in ("--claim", f"{j}/effort=arm")]
    players = [
        Player(
            "twil", "base", TWIL, ("twil_wheel_right_joint@0=0.3", "twil_wheel_left_joint@0.1=0.1")
        ),
        Player(
            "wam", "arm", WAM, ("wam_joint_2@0=5.0", "wam_joint_4@0.05=-2.0", "wam_joint_7@0.2=0.1")
        ),
    ]
    sim_args = [*claims, "--max-ticks", str(TICKS), "--start-paused"]
    with SimHarness(log_dir, "twil_wam", sim_args, players) as h:
        assert h.bus is not None
        subs = {
            r: h.bus.subscriber(h.keys.joint_states(r), JointState, mode="queue")
            for r in ("twil", "wam")
        }
        time.sleep(0.2)
        assert h.call("resume", Empty(), SimControlReply).ok
        assert h.wait_sim_exit(30.0) == 0
        streams: dict[str, list[bytes]] = {}
        for robot, sub in subs.items():
            by_tick: dict[int, bytes] = {}
            for r in sub.drain():
                by_tick.setdefault(
                    r.message.tick, encode(r.message)
                )  # re-sent states are identical
            streams[robot] = [by_tick[k] for k in sorted(by_tick)]
    return streams


def test_two_lockstep_runs_give_identical_joint_states(tmp_path: Path) -> None:
    """Two lockstep twil_wam runs with the same inputs publish bit-identical JointState streams."""
    first = record(tmp_path / "a")
    second = record(tmp_path / "b")
    for robot in ("twil", "wam"):
        assert len(first[robot]) == TICKS
        assert first[robot] == second[robot]
    assert first["wam"][0] != first["wam"][-1]  # the arm moved: the comparison is not vacuous
