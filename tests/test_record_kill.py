"""A recorder killed with SIGKILL leaves a file from which all but the last ≤ 1 s is recovered."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

from mobman.msgs import Clock, Empty, SimControlReply, decode
from mobman.record.reader import bag_info, is_finished, read_messages
from mobman.runtime.launch import bus_args
from services.sim.harness import SimHarness


def test_sigkilled_recorder_loses_at_most_the_last_second(tmp_path: Path) -> None:
    """After SIGKILL the unfinished file is readable and holds every clock tick published up to 1 s before the kill, contiguous from the first one."""
    with SimHarness(tmp_path / "logs", "twil", ["--mode", "realtime", "--start-paused"]) as h:
        assert h.bus is not None
        out = tmp_path / "killed.mcap"
        arrivals: list[
            tuple[int, int]
        ] = []  # (tick, monotonic ns at arrival), stamped in the callback
        clock = h.bus.raw_subscriber(
            h.keys.clock(),
            lambda s: arrivals.append((decode(s.payload, Clock).tick, time.monotonic_ns())),
        )
        rec = h.group.start_module(
            "recorder", "services.recorder", ["-a", "-o", str(out), *bus_args(h.peer_config())]
        )
        watcher = h.bus.liveliness_watcher(h.keys.alive("**"))
        assert watcher.wait_for(h.keys.alive("recorder"), True, 20.0), rec.log_tail()
        time.sleep(0.3)
        h.call("resume", Empty(), SimControlReply)
        time.sleep(3.0)
        kill_ns = time.monotonic_ns()
        rec.signal(signal.SIGKILL)
        rec.popen.wait(timeout=5)
        time.sleep(0.2)
        clock.close()
        seen = list(arrivals)
    assert not is_finished(out)
    before = [tick for tick, t in seen if t <= kill_ns - 1_000_000_000]
    assert len(before) > 1000
    ticks = [
        json.loads(m.payload)["tick"] for m in read_messages(out) if m.key_expr == h.keys.clock()
    ]
    assert ticks[: len(before)] == before
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))
    lost_s = (len([1 for _, t in seen if t <= kill_ns]) - len(ticks)) * 1e-3
    print(f"recovered {len(ticks)} clock ticks; lost the last {lost_s:.3f} s")
    assert bag_info(out).channels[h.keys.clock()].count == len(ticks)
