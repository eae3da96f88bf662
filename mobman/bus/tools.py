"""Small bus tools behind ``mobman echo`` and ``mobman ping``: an echo responder and a pinger."""

from __future__ import annotations

import statistics
import threading
import time
from dataclasses import dataclass

from mobman.bus.config import BusConfig
from mobman.bus.session import Bus
from mobman.msgs import JointState


def ping_message(tick: int, joints: int = 9) -> JointState:
    """A JointState of ``joints`` joints used as the ping payload (a real per-tick message)."""
    names = tuple(f"joint_{i}" for i in range(joints))
    zeros = tuple(0.1 * i for i in range(joints))
    return JointState(
        robot="ping",
        tick=tick,
        stamp_ns=tick * 1_000_000,
        names=names,
        position=zeros,
        velocity=zeros,
        effort=zeros,
    )


def run_pong(
    config: BusConfig, stop: threading.Event, ping_key: str = "", pong_key: str = ""
) -> int:
    """Echo every JointState from ``<prefix>/ping`` to ``<prefix>/pong`` until ``stop``; returns count."""
    with Bus(config) as bus:
        sub = bus.subscriber(ping_key or bus.key("ping"), JointState, mode="queue")
        pub = bus.publisher(pong_key or bus.key("pong"), JointState)
        bus.liveliness_token(bus.key("alive", "pong"))
        n = 0
        while not stop.is_set():
            got = sub.recv(0.1)
            if got is not None:
                pub.put(got.message)
                n += 1
        return n


@dataclass(frozen=True)
class PingStats:
    """Round-trip statistics [µs]."""

    count: int
    lost: int
    p50_us: float
    p99_us: float
    max_us: float


def run_ping(bus: Bus, count: int, warmup: int = 200, timeout_s: float = 1.0) -> PingStats:
    """Send ``count`` pings (after ``warmup``) and time each round trip through the pong."""
    sub = bus.subscriber(bus.key("pong"), JointState, mode="queue")
    pub = bus.publisher(bus.key("ping"), JointState)
    times: list[float] = []
    lost = 0
    for i in range(warmup + count):
        message = ping_message(i)
        t0 = time.perf_counter_ns()
        pub.put(message)
        while True:
            got = sub.recv(timeout_s)
            if got is None:
                lost += 1
                break
            if got.message.tick == i:
                if i >= warmup:
                    times.append((time.perf_counter_ns() - t0) / 1000.0)
                break
    times.sort()
    if not times:
        return PingStats(0, lost, float("nan"), float("nan"), float("nan"))
    return PingStats(
        len(times),
        lost,
        statistics.median(times),
        times[min(len(times) - 1, int(0.99 * len(times)))],
        times[-1],
    )
