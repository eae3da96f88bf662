"""Ticks per second of the simulator in lockstep with minimal remote controllers over Zenoh (one effort player per robot part), against the bare PyBullet step of the same world measured in this run.

Prints one line per world with its real-time factor at the 1 ms control period (measured with no
observer), the control-cycle p50/p99 seen by an observer in a second run, and the ceiling of the
topology: the same tick (same payload sizes, same PyBullet world) with raw zenoh-python echo
processes and no mobman code on the bus.

    python benchmarks/sim_step.py [--seconds 3] [--worlds twil,wam,twil_wam]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh  # the ceiling below is raw zenoh-python by definition
from bus_roundtrip import raw_config  # same directory: the raw baseline's session config

from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import JointState, SimControlReply, SimStats
from services.sim.harness import Player, SimHarness
from services.sim.world import World, copy_joint_name, copy_robot_name

TWIL = WHEEL_JOINTS
WAM = tuple(f"wam_joint_{i}" for i in range(1, 8))
PARTS = {
    "twil": [("twil", "base", TWIL)],
    "wam": [("wam", "arm", WAM)],
    "twil_wam": [("twil", "base", TWIL), ("wam", "arm", WAM)],
}


def physics_tick(w: World, efforts: list[float]) -> None:
    """What the simulator's tick does in PyBullet: step, read every joint, pose every base."""
    w.step(efforts)
    w.read_joints()
    for copy in w.bases.values():
        w.base_pose(copy)


def bare_ticks_per_s(world: str, ticks: int = 3000, copies: int = 1) -> float:
    """:func:`physics_tick` of the world (``copies`` robots), in process, ticks per second."""
    w = World(world, copies=copies)
    zeros = [0.0] * len(w.actuated_names)
    t0 = time.perf_counter()
    for _ in range(ticks):
        physics_tick(w, zeros)
    rate = ticks / (time.perf_counter() - t0)
    w.close()
    return rate


def raw_echo(connect: str, part: str) -> None:
    """A raw zenoh-python controller stand-in: echo every state of ``part`` as its command."""
    with zenoh.open(raw_config(None, connect)) as session:
        states = session.declare_subscriber(f"bench/ceiling/state/{part}")
        commands = session.declare_publisher(f"bench/ceiling/cmd/{part}", express=True)
        token = session.liveliness().declare_token(f"bench/ceiling/alive/{part}")
        while True:
            try:
                sample = states.recv()
            except Exception:  # session closed
                break
            commands.put(sample.payload)
        token.undeclare()


def raw_ceiling_ticks_per_s(world: str, seconds: float) -> float:
    """The same tick with no mobman code on the bus.

    This process publishes one raw payload per robot part (the size of that part's encoded
    JointState), waits for the echo of each from one raw zenoh-python process per part, then steps,
    reads and poses the same PyBullet world. What zenoh-python and PyBullet allow for this topology
    on this machine, ticks per second.
    """
    from mobman.bus.tools import ping_message
    from mobman.msgs import codec
    from mobman.runtime.launch import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    parts = [part for _, part, _ in PARTS[world]]
    sizes = {
        part: len(codec.encode(ping_message(0, len(joints)))) for _, part, joints in PARTS[world]
    }
    w = World(world)
    zeros = [0.0] * len(w.actuated_names)
    procs: list[subprocess.Popen[bytes]] = []
    try:
        with zenoh.open(raw_config(endpoint, None)) as session:
            alive = session.liveliness().declare_subscriber("bench/ceiling/alive/*", history=True)
            pubs = [
                session.declare_publisher(f"bench/ceiling/state/{part}", express=True)
                for part in parts
            ]
            commands = session.declare_subscriber("bench/ceiling/cmd/*")
            procs = [
                subprocess.Popen(
                    [sys.executable, str(Path(__file__).resolve()), "--raw-echo", endpoint, part]
                )
                for part in parts
            ]
            for _ in parts:
                alive.recv()
            time.sleep(0.5)  # let the subscriptions reach every peer
            payloads = [b"x" * sizes[part] for part in parts]

            def tick() -> None:
                for pub, payload in zip(pubs, payloads):
                    pub.put(payload)
                for _ in parts:
                    commands.recv()
                physics_tick(w, zeros)

            for _ in range(300):  # warm-up
                tick()
            ticks, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                tick()
                ticks += 1
            return ticks / (time.perf_counter() - t0)
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()
        w.close()


def parts_of(world: str, copies: int = 1) -> tuple[list[str], list[Player]]:
    """Claims (``--claim`` arguments) and one effort player per robot part of each copy."""
    claims: list[str] = []
    players = []
    for copy in range(1, copies + 1):
        for robot, name, joints in PARTS[world]:
            owner = name if copy == 1 else f"{name}_{copy}"
            claims += [
                a
                for j in joints
                for a in ("--claim", f"{copy_joint_name(j, robot, copy)}/effort={owner}")
            ]
            players.append(
                Player(
                    copy_robot_name(robot, copy), owner, joints, tuple(f"{j}@0=0.0" for j in joints)
                )
            )
    return claims, players


def realtime_misses(
    world: str, seconds: float, log_dir: Path, warmup_s: float = 1.0
) -> dict[str, float]:
    """Realtime mode at 1 kHz with only the simulator and one effort player per robot part (no observer): ticks, real-time factor, deadline misses and their rate over owner-ticks, in a window that starts ``warmup_s`` after the resume."""
    claims, players = parts_of(world)
    sim_args = [*claims, "--mode", "realtime", "--start-paused", "--log-level", "WARNING"]
    with SimHarness(log_dir, world, sim_args, players) as h:
        h.call("resume", None, SimControlReply)
        time.sleep(warmup_s)
        s0 = h.call("stats", None, SimStats)
        time.sleep(seconds)
        s1 = h.call("stats", None, SimStats)
        h.call("pause", None, SimControlReply)
    ticks = s1.ticks - s0.ticks
    misses = s1.misses - s0.misses
    return {
        "ticks": float(ticks),
        "rtf": ticks / max(s1.wall_s - s0.wall_s, 1e-9) * 1e-3,
        "misses": float(misses),
        "miss_rate": misses / max(ticks * len(players), 1),
        "owners": float(len(players)),
    }


def remote_cycle(
    world: str, seconds: float, log_dir: Path, copies: int = 1, probe: bool = True
) -> tuple[float, SimStats, list[float]]:
    """Lockstep ticks per second with one remote effort player per robot part (of each of ``copies`` copies of the world), the final stats and, with ``probe``, the tick-to-tick intervals [µs] of the first robot's JointState as this process receives them (one full control cycle each: publish → controller → command → step)."""
    claims, players = parts_of(world, copies)
    sim_args = [*claims, "--copies", str(copies), "--start-paused", "--log-level", "WARNING"]
    with SimHarness(log_dir, world, sim_args, players) as h:
        assert h.bus is not None
        states = (
            h.bus.subscriber(h.keys.joint_states(PARTS[world][0][0]), JointState, mode="queue")
            if probe
            else None
        )
        h.call("resume", None, SimControlReply)
        time.sleep(0.5)  # warm-up
        if states is not None:
            states.drain()
        s0 = h.call("stats", None, SimStats)
        received: list[tuple[int, int]] = []  # (tick, arrival [ns]) stamped as each one is taken
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if states is None:
                time.sleep(min(0.1, max(0.0, end - time.monotonic())))
                continue
            got = states.recv(0.5)
            if got is not None:
                received.append((got.message.tick, time.perf_counter_ns()))
        s1 = h.call("stats", None, SimStats)
        h.call("pause", None, SimControlReply)
    intervals = [(b[1] - a[1]) / 1e3 for a, b in zip(received, received[1:]) if b[0] == a[0] + 1]
    return (s1.ticks - s0.ticks) / (s1.wall_s - s0.wall_s), s1, intervals


def measure(world: str, seconds: float = 3.0, log_dir: Path | None = None) -> dict[str, float]:
    """Bare PyBullet and remote-lockstep rates of ``world``; cycle p50/p99 [µs] from received ticks.

    The rate comes from a run with no other subscriber (an observer of the JointStates would be
    one more process woken every tick, on two cores a cost the simulator pays); the cycle
    intervals from a second run with this process observing the first robot's JointState.
    """
    with tempfile.TemporaryDirectory() as tmp:
        bare = bare_ticks_per_s(world)
        rate, stats, _ = remote_cycle(world, seconds, Path(log_dir or tmp) / world, probe=False)
        observed_rate, _, intervals = remote_cycle(
            world, seconds, Path(log_dir or tmp) / f"{world}_observed"
        )
        ceiling = raw_ceiling_ticks_per_s(world, seconds)
    intervals.sort()

    def p(q: float) -> float:
        return (
            intervals[min(len(intervals) - 1, int(q * len(intervals)))]
            if intervals
            else float("nan")
        )

    return {
        "ticks_per_s": rate,
        "real_time_factor": rate * 0.001,
        "bare_ticks_per_s": bare,
        "bare_step_us": 1e6 / bare,
        "bus_overhead_per_tick_us": (1 / rate - 1 / bare) * 1e6,
        "cycle_p50_us": p(0.5),
        "cycle_p99_us": p(0.99),
        "controllers": float(len(PARTS[world])),
        "misses": float(stats.misses),
        "late": float(stats.late_commands),
        "observed_real_time_factor": observed_rate * 0.001,
        "raw_ceiling_ticks_per_s": ceiling,
        "raw_ceiling_real_time_factor": ceiling * 0.001,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--worlds", default="twil,wam,twil_wam")
    parser.add_argument("--raw-echo", nargs=2, metavar=("ENDPOINT", "PART"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.raw_echo:
        raw_echo(*args.raw_echo)
        return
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
            f"observed_real_time_factor={r['observed_real_time_factor']:.2f} "
            f"raw_zenoh_ceiling_real_time_factor={r['raw_ceiling_real_time_factor']:.2f} "
            f"misses={r['misses']:.0f} late={r['late']:.0f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
