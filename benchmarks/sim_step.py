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

from mobman.msgs import SimControlReply, SimStats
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
    claims: list[str] = []
    players = []
    for robot, name, joints in PARTS[world]:
        claims += [a for j in joints for a in ("--claim", f"{j}/effort={name}")]
        players.append(Player(robot, name, joints, tuple(f"{j}@0=0.0" for j in joints)))
    with SimHarness(log_dir, world, [*claims, "--start-paused", "--log-level", "WARNING"], players) as h:
        h.call("resume", None, SimControlReply)
        time.sleep(0.5)  # warm-up
        s0 = h.call("stats", None, SimStats)
        time.sleep(seconds)
        s1 = h.call("stats", None, SimStats)
        h.call("pause", None, SimControlReply)
    return (s1.ticks - s0.ticks) / (s1.wall_s - s0.wall_s), s1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--worlds", default="twil,wam,twil_wam")
    args = parser.parse_args()
    period_s = 0.001
    with tempfile.TemporaryDirectory() as tmp:
        for world in args.worlds.split(","):
            bare = bare_ticks_per_s(world)
            rate, stats = remote_ticks_per_s(world, args.seconds, Path(tmp) / world)
            print(
                f"sim_step world={world} mode=lockstep controllers={len(PARTS[world])} "
                f"ticks_per_s={rate:.0f} real_time_factor={rate * period_s:.2f} "
                f"bare_pybullet_ticks_per_s={bare:.0f} bare_real_time_factor={bare * period_s:.2f} "
                f"bus_overhead_per_tick_us={(1 / rate - 1 / bare) * 1e6:.0f} "
                f"misses={stats.misses} late={stats.late_commands}",
                flush=True,
            )


if __name__ == "__main__":
    main()
