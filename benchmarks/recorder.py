"""Recorder at full stack rate.

Twil_wam world in realtime mode (1 kHz), effort players for the base and the arm, the recorder
service recording everything. Prints msgs/s and lost messages, and the baseline: an independent
subscriber in this process counting the same traffic.

``python benchmarks/recorder.py [SECONDS]``

``python benchmarks/recorder.py --cpu [SECONDS]``: CPU per simulated tick (from ``/proc``,
per thread) of the recorder service and of its floor, measured in the same lockstep
``twil_wam`` run (two effort players): the floor is a process that joins the bus the same way,
subscribes to everything and only takes each sample from Zenoh (no decoding, no writing), i.e.
what receiving the stack's per-tick traffic costs a process before any Python work.
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mobman.msgs import Empty, SimControlReply, SimStats
from mobman.record.reader import bag_info
from mobman.runtime.launch import bus_args
from services.sim.harness import Player, SimHarness

WHEELS = ("twil_wheel_left_joint", "twil_wheel_right_joint")
ARM = tuple(f"wam_joint_{i}" for i in range(1, 8))


def two_player_harness(tmp: Path, mode: str) -> SimHarness:
    """twil_wam in ``mode``, paused, with one effort player for the wheels and one for the arm."""
    claims = [a for j in WHEELS for a in ("--claim", f"{j}/effort=base")] + [
        a for j in ARM for a in ("--claim", f"{j}/effort=arm")
    ]
    players = [Player("twil", "base", WHEELS, (f"{WHEELS[0]}@0=0.2",)), Player("wam", "arm", ARM)]
    return SimHarness(
        tmp / "logs", "twil_wam", ["--mode", mode, "--start-paused", *claims], players
    )


def measure(seconds: float = 10.0, verbose: bool = False) -> dict[str, float]:
    """Recorder msgs/s vs an in-process baseline subscriber, lost messages and the sim's stats."""
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        with two_player_harness(tmp, "realtime") as h:
            assert h.bus is not None
            seen: Counter[str] = Counter()
            h.bus.session.declare_subscriber(
                h.keys.all(), lambda s: seen.update((str(s.key_expr),))
            )
            out = tmp / "bench.mcap"
            rec = h.group.start_module(
                "recorder", "services.recorder", ["-a", "-o", str(out), *bus_args(h.peer_config())]
            )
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
        "seconds": wall,
        "ticks": float(stats.ticks),
        "real_time_factor": stats.real_time_factor,
        "misses": float(stats.misses),
        "recorded": float(recorded),
        "recorded_per_s": recorded / wall,
        "lost": float(info.lost_total),
        "baseline": float(baseline),
        "baseline_per_s": baseline / wall,
        "ratio": recorded / max(baseline, 1),
    }
    if verbose:
        print(
            f"sim: {stats.ticks} ticks in {wall:.1f} s (real-time factor {stats.real_time_factor:.3f}, misses {stats.misses})"
        )
        print(
            f"recorder: {recorded} msgs, {recorded / wall:.0f} msgs/s, lost (tick gaps) {info.lost_total}"
        )
        print(f"baseline subscriber in this process: {baseline} msgs, {baseline / wall:.0f} msgs/s")
        print(f"recorded / baseline = {recorded / max(baseline, 1):.4f}")
        for key, c in sorted(info.channels.items()):
            if not c.derived:
                print(
                    f"  {key:<45} {c.count:>7} {c.rate_hz:>8.1f} Hz lost {c.lost}  (baseline {seen.get(key, 0)})"
                )
    return result


def thread_cpu_s(pid: int) -> dict[str, float]:
    """User + system CPU [s] of each thread of ``pid`` (Linux /proc), keyed ``tid:name``."""
    out = {}
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{task}/stat") as f:
                stat = f.read()
        except OSError:  # the thread ended meanwhile
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat.rsplit(")", 1)[1].split()
        out[f"{task}:{name}"] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return out


def floor_main(argv: list[str]) -> None:
    """The floor process.

    Join the bus like the recorder service (one rx worker, timestamping on), subscribe to
    everything, take every sample and drop it; sleep like the recorder.
    """
    os.environ.setdefault("ZENOH_RUNTIME", "(rx: (worker_threads: 1))")
    from mobman.bus import Bus, BusConfig
    from mobman.record.recorder import IDLE_POLL_S, RECEIVE_TIMESTAMPING, idle_period_s

    prefix, connect, listen = argv
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with Bus(
        BusConfig(prefix=prefix, connect=(connect,), listen=(listen,)),
        zenoh_overrides=RECEIVE_TIMESTAMPING,
    ) as bus:
        sub = bus.session.declare_subscriber(bus.key("**"))
        bus.liveliness_token(bus.key("alive", "floor"))
        taken = window = 0
        idle_s, t0 = IDLE_POLL_S, time.monotonic()
        while not stop.is_set():
            while sub.try_recv() is not None:
                taken += 1
                window += 1
            now = time.monotonic()
            if now - t0 >= 0.1:
                idle_s, window, t0 = idle_period_s(window / (now - t0)), 0, now
            time.sleep(idle_s)
    print(f"floor took {taken} samples", flush=True)


def measure_cpu(seconds: float = 10.0, verbose: bool = False) -> dict[str, float]:
    """CPU per simulated tick [µs] of the recorder service and of the floor, same lockstep run."""
    from mobman.runtime.launch import free_port

    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        with two_player_harness(tmp, "lockstep") as h:
            assert h.bus is not None
            rec = h.group.start_module(
                "recorder",
                "services.recorder",
                ["-a", "-o", str(tmp / "bench.mcap"), *bus_args(h.peer_config())],
            )
            floor = h.group.start(
                "floor",
                [
                    sys.executable,
                    str(Path(__file__).resolve()),
                    "--floor",
                    h.prefix,
                    f"tcp/127.0.0.1:{h.sim_port}",
                    f"tcp/127.0.0.1:{free_port()}",
                ],
            )
            watcher = h.bus.liveliness_watcher(h.keys.alive("**"))
            for name, proc in (("recorder", rec), ("floor", floor)):
                assert watcher.wait_for(h.keys.alive(name), True, 30.0), proc.log_tail()
            h.call("resume", Empty(), SimControlReply)
            time.sleep(2.0)  # past the start-up (routes settle, caches warm)
            pids = {"recorder": rec.pid, "floor": floor.pid}
            c0 = {name: thread_cpu_s(pid) for name, pid in pids.items()}
            s0 = h.call("stats", Empty(), SimStats)
            time.sleep(seconds)
            s1 = h.call("stats", Empty(), SimStats)
            c1 = {name: thread_cpu_s(pid) for name, pid in pids.items()}
            h.call("pause", Empty(), SimControlReply)
            ticks = max(s1.ticks - s0.ticks, 1)
            result: dict[str, float] = {
                "ticks": float(ticks),
                "real_time_factor": ticks / max(s1.wall_s - s0.wall_s, 1e-9) * 1e-3,
            }
            for name in pids:
                per_thread = {
                    t: (c1[name][t] - c0[name].get(t, 0.0)) / ticks * 1e6 for t in c1[name]
                }
                result[f"cpu_us.{name}"] = sum(per_thread.values())
                by_name: Counter[str] = Counter()
                for t, v in per_thread.items():
                    by_name[t.split(":", 1)[1]] += v
                for thread, v in by_name.items():
                    result[f"cpu_us.{name}.{thread}"] = v
    if verbose:
        print(
            f"{result['ticks']:.0f} lockstep twil_wam ticks, real-time factor {result['real_time_factor']:.2f}"
        )
        for name in ("recorder", "floor"):
            threads = sorted(
                (
                    (k.rsplit(".", 1)[1], v)
                    for k, v in result.items()
                    if k.startswith(f"cpu_us.{name}.")
                ),
                key=lambda kv: -kv[1],
            )
            print(
                f"  {name:<9} {result[f'cpu_us.{name}']:6.0f} µs CPU per tick  ("
                + ", ".join(f"{t} {v:.0f}" for t, v in threads if v >= 1)
                + ")"
            )
    return result


def main(argv: list[str]) -> None:
    if argv[:1] == ["--floor"]:
        floor_main(argv[1:])
    elif argv[:1] == ["--cpu"]:
        measure_cpu(float(argv[1]) if len(argv) > 1 else 10.0, verbose=True)
    else:
        measure(float(argv[0]) if argv else 10.0, verbose=True)


if __name__ == "__main__":
    main(sys.argv[1:])
