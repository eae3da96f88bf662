"""Ticks per second of the simulator in lockstep with minimal remote controllers over Zenoh
(one effort player per robot part), against the bare PyBullet step of the same world measured
in this run. Prints one line per world with its real-time factor at the 1 ms control period.

    python benchmarks/sim_step.py [--seconds 3] [--worlds twil,wam,twil_wam]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from mobman.msgs import JointState, SimControlReply, SimStats
from services.sim.harness import Player, SimHarness
from services.sim.world import World

TWIL = ("twil_wheel_right_joint", "twil_wheel_left_joint")
WAM = tuple(f"wam_joint_{i}" for i in range(1, 8))
PARTS = {"twil": [("twil", "base", TWIL)], "wam": [("wam", "arm", WAM)], "twil_wam": [("twil", "base", TWIL), ("wam", "arm", WAM)]}


def bare_ticks_per_s(world: str, ticks: int = 3000) -> float:
    """Physics step + joint read + base pose of the world, in process, ticks per second."""
    w = World(world)
    zeros = [0.0] * len(w.actuated_names)
    t0 = time.perf_counter()
    for _ in range(ticks):
        w.step(zeros)
        w.read_joints()
        if not w.fixed_base:
            w.base_pose()
    rate = ticks / (time.perf_counter() - t0)
    w.close()
    return rate


def remote_ticks_per_s(world: str, seconds: float, log_dir: Path) -> tuple[float, SimStats]:
    """Lockstep ticks per second with one remote effort player per robot part."""
    rate, stats, _ = remote_cycle(world, seconds, log_dir)
    return rate, stats


def remote_cycle(world: str, seconds: float, log_dir: Path) -> tuple[float, SimStats, list[float]]:
    """Lockstep ticks per second with one remote effort player per robot part, the final stats and
    the tick-to-tick intervals [µs] of the first robot's JointState as this process receives them
    (one full control cycle each: publish → controller → command → step)."""
    claims: list[str] = []
    players = []
    for robot, name, joints in PARTS[world]:
        claims += [a for j in joints for a in ("--claim", f"{j}/effort={name}")]
        players.append(Player(robot, name, joints, tuple(f"{j}@0=0.0" for j in joints)))
    with SimHarness(log_dir, world, [*claims, "--start-paused", "--log-level", "WARNING"], players) as h:
        assert h.bus is not None
        states = h.bus.subscriber(h.keys.joint_states(PARTS[world][0][0]), JointState, mode="queue")
        h.call("resume", None, SimControlReply)
        time.sleep(0.5)  # warm-up
        states.drain()
        s0 = h.call("stats", None, SimStats)
        received: list[tuple[int, int]] = []  # (tick, arrival [ns]) stamped as each one is taken
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            got = states.recv(0.5)
            if got is not None:
                received.append((got.message.tick, time.perf_counter_ns()))
        s1 = h.call("stats", None, SimStats)
        h.call("pause", None, SimControlReply)
    intervals = [(b[1] - a[1]) / 1e3 for a, b in zip(received, received[1:]) if b[0] == a[0] + 1]
    return (s1.ticks - s0.ticks) / (s1.wall_s - s0.wall_s), s1, intervals


def measure(world: str, seconds: float = 3.0, log_dir: Path | None = None) -> dict[str, float]:
    """Bare PyBullet and remote-lockstep rates of ``world``; cycle p50/p99 [µs] from received ticks."""
    with tempfile.TemporaryDirectory() as tmp:
        bare = bare_ticks_per_s(world)
        rate, stats, intervals = remote_cycle(world, seconds, Path(log_dir or tmp) / world)
    intervals.sort()
    p = lambda q: intervals[min(len(intervals) - 1, int(q * len(intervals)))] if intervals else float("nan")  # noqa: E731
    return {
        "ticks_per_s": rate, "real_time_factor": rate * 0.001, "bare_ticks_per_s": bare,
        "bare_step_us": 1e6 / bare, "bus_overhead_per_tick_us": (1 / rate - 1 / bare) * 1e6,
        "cycle_p50_us": p(0.5), "cycle_p99_us": p(0.99), "controllers": float(len(PARTS[world])),
        "misses": float(stats.misses), "late": float(stats.late_commands),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--worlds", default="twil,wam,twil_wam")
    args = parser.parse_args()
    period_s = 0.001
    for world in args.worlds.split(","):
        r = measure(world, args.seconds)
        rate, bare = r["ticks_per_s"], r["bare_ticks_per_s"]
        print(
            f"sim_step world={world} mode=lockstep controllers={len(PARTS[world])} "
            f"ticks_per_s={rate:.0f} real_time_factor={rate * period_s:.2f} "
            f"bare_pybullet_ticks_per_s={bare:.0f} bare_real_time_factor={bare * period_s:.2f} "
            f"bus_overhead_per_tick_us={r['bus_overhead_per_tick_us']:.0f} "
            f"cycle_p50_us={r['cycle_p50_us']:.0f} cycle_p99_us={r['cycle_p99_us']:.0f} "
            f"misses={r['misses']:.0f} late={r['late']:.0f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
