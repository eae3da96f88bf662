"""Recorder at full stack rate: twil_wam world in realtime mode (1 kHz), effort players for the
base and the arm, the recorder service recording everything. Prints msgs/s and lost messages,
and the baseline: an independent subscriber in this process counting the same traffic.

``python benchmarks/recorder.py [SECONDS]``
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mobman.msgs import Empty, SimControlReply, SimStats  # noqa: E402
from mobman.record.reader import bag_info  # noqa: E402
from mobman.runtime.launch import bus_args  # noqa: E402
from services.sim.harness import Player, SimHarness  # noqa: E402

WHEELS = ("twil_wheel_left_joint", "twil_wheel_right_joint")
ARM = tuple(f"wam_joint_{i}" for i in range(1, 8))


def measure(seconds: float = 10.0, verbose: bool = False) -> dict[str, float]:
    """Recorder msgs/s vs an in-process baseline subscriber, lost messages and the sim's stats."""
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        claims = [a for j in WHEELS for a in ("--claim", f"{j}/effort=base")] + [
            a for j in ARM for a in ("--claim", f"{j}/effort=arm")
        ]
        players = [Player("twil", "base", WHEELS, (f"{WHEELS[0]}@0=0.2",)), Player("wam", "arm", ARM)]
        with SimHarness(tmp / "logs", "twil_wam", ["--mode", "realtime", "--start-paused", *claims], players) as h:
            assert h.bus is not None
            seen: Counter[str] = Counter()
            h.bus.session.declare_subscriber(h.keys.all(), lambda s: seen.update((str(s.key_expr),)))
            out = tmp / "bench.mcap"
            rec = h.group.start_module("recorder", "services.recorder", ["-a", "-o", str(out), *bus_args(h.peer_config())])
            watcher = h.bus.liveliness_watcher(h.keys.alive("**"))
            assert watcher.wait_for(h.keys.alive("recorder"), True, 30.0), rec.log_tail()
            time.sleep(0.5)
            h.call("resume", Empty(), SimControlReply)
            t0 = time.monotonic()
            time.sleep(seconds)
            h.call("pause", Empty(), SimControlReply)
            wall = time.monotonic() - t0
            stats = h.call("stats", Empty(), SimStats)
            time.sleep(0.5)
            rec.stop()
            if verbose:
                print(rec.log_tail(1))
            info = bag_info(out)
        recorded = sum(c.count for c in info.channels.values() if not c.derived)
        baseline = sum(seen.values())
    result = {
        "seconds": wall, "ticks": float(stats.ticks), "real_time_factor": stats.real_time_factor, "misses": float(stats.misses),
        "recorded": float(recorded), "recorded_per_s": recorded / wall, "lost": float(info.lost_total),
        "baseline": float(baseline), "baseline_per_s": baseline / wall, "ratio": recorded / max(baseline, 1),
    }
    if verbose:
        print(f"sim: {stats.ticks} ticks in {wall:.1f} s (real-time factor {stats.real_time_factor:.3f}, misses {stats.misses})")
        print(f"recorder: {recorded} msgs, {recorded / wall:.0f} msgs/s, lost (tick gaps) {info.lost_total}")
        print(f"baseline subscriber in this process: {baseline} msgs, {baseline / wall:.0f} msgs/s")
        print(f"recorded / baseline = {recorded / max(baseline, 1):.4f}")
        for key, c in sorted(info.channels.items()):
            if not c.derived:
                print(f"  {key:<45} {c.count:>7} {c.rate_hz:>8.1f} Hz lost {c.lost}  (baseline {seen.get(key, 0)})")
    return result


def main(seconds: float = 10.0) -> None:
    measure(seconds, verbose=True)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
