"""Realtime pacing with an owner that is always late (a controller 2 ms away at 1 kHz).

The simulator stops waiting for its command in time to step, so the tick itself is never late.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from mobman.msgs import Clock, SimStats
from services.sim.harness import Player, SimHarness

pytestmark = pytest.mark.slow

LEFT = "twil_wheel_left_joint"
RIGHT = "twil_wheel_right_joint"
CLAIMS = ["--claim", f"{LEFT}/effort=late", "--claim", f"{RIGHT}/effort=late"]
RUN_S = 3.0


def test_an_always_late_owner_does_not_make_the_realtime_loop_overrun(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An owner answering every state 2 ms late at 1 kHz gets the safe command, and the realtime simulator keeps its period: overruns under half the ticks (every tick overran when it waited to the period's end), real time kept, and it never gives up SCHED_FIFO.

    Measured on a loaded 2-core machine: 10-22 % of ticks overran (preemptions of a few ms), 100 %
    before.
    """
    monkeypatch.setenv("MOBMAN_RT_PRIORITY", "10")  # what the compose file gives the control path
    player = Player(
        "twil", "late", (RIGHT, LEFT), (f"{RIGHT}@0=0.05", f"{LEFT}@0=0.05"), delay_ms=2.0
    )
    with SimHarness(
        tmp_path / "logs", world="twil", sim_args=["--mode", "realtime", *CLAIMS], players=[player]
    ) as h:
        assert h.bus is not None
        clock = h.bus.subscriber(h.keys.clock(), Clock, mode="latest")
        time.sleep(1.0)
        first = h.call("stats", None, SimStats)
        wall_first = time.monotonic()
        time.sleep(RUN_S)
        last = h.call("stats", None, SimStats)
        wall_last = time.monotonic()
        assert clock.recv(1.0) is not None
        log = h.sim.log_tail() if h.sim is not None else ""
    ticks = last.ticks - first.ticks
    overruns = last.overruns - first.overruns
    real_time_fraction = ticks * 1e-3 / (wall_last - wall_first)
    safe = last.safe_by_controller.get("late", 0) - first.safe_by_controller.get("late", 0)
    fresh = last.fresh_by_controller.get("late", 0) - first.fresh_by_controller.get("late", 0)
    print(
        f"{ticks} ticks in {wall_last - wall_first:.2f} s ({real_time_fraction:.3f} of real time): "
        f"{overruns} overruns, late owner fresh {fresh}, safe {safe}"
    )
    assert fresh < 0.05 * ticks, "the owner answered 2 ms late: its commands cannot be fresh"
    assert overruns < 0.5 * ticks, f"{overruns} of {ticks} ticks overran"
    assert real_time_fraction > 0.9
    if os.geteuid() == 0:  # the right to SCHED_FIFO: it must keep it
        assert "leaves SCHED_FIFO" not in log, log
