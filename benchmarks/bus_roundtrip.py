"""Ping-pong round trips through mobman.bus typed pub/sub vs raw zenoh-python, same payload.

Three processes on loopback (peer mode, multicast off): this one and a pong for each path;
round trips alternate between the paths so machine noise hits both alike. Both paths publish with
the same QoS (express, congestion control BLOCK) and receive with a blocking receive on a Zenoh FIFO
channel. The typed path encodes a JointState with msgspec, decodes and validates it on receipt and
receives with a timeout (``Subscriber.recv(5.0)``), as services do; the raw path echoes the bytes.
The messages are built before the clock starts: building one is the caller's work, not the bus's.

    python benchmarks/bus_roundtrip.py [--count 5000]

Prints p50/p99 of both and the ratio typed/raw (target p50 ≤ 1.3×).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import zenoh

from mobman import msgs
from mobman.bus import Bus, BusConfig
from mobman.bus.tools import ping_message
from mobman.runtime.launch import free_port


def raw_config(listen: str | None, connect: str | None) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        conf.insert_json5("listen/endpoints", f'["{listen}"]')
    if connect:
        conf.insert_json5("connect/endpoints", f'["{connect}"]')
    return conf


def pong_raw(connect: str, n: int) -> None:
    with zenoh.open(raw_config(None, connect)) as session:
        sub = session.declare_subscriber("bench/raw/ping")
        pub = session.declare_publisher(
            "bench/raw/pong", express=True, congestion_control=zenoh.CongestionControl.BLOCK
        )
        session.liveliness().declare_token("bench/alive/raw")
        for _ in range(n):
            sample = sub.recv()
            pub.put(sample.payload)


def pong_typed(connect: str, n: int) -> None:
    with Bus(BusConfig(connect=(connect,), prefix="bench")) as bus:
        sub = bus.subscriber("bench/typed/ping", msgs.JointState, mode="queue")
        pub = bus.publisher("bench/typed/pong", msgs.JointState)
        bus.liveliness_token("bench/alive/typed")
        done = 0
        while done < n:
            got = sub.recv(5.0)
            if got is None:
                return
            pub.put(got.message)
            done += 1


def percentile(sorted_values: list[float], q: float) -> float:
    return sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))]


def measure(count: int = 5000, warmup: int = 500) -> dict[str, float]:
    """Raw and typed round trips, alternating; returns p50/p99 [µs] of both, the ratios and the payload size."""
    n = count + warmup
    messages = [ping_message(i) for i in range(n)]
    payload = msgs.encode(messages[n // 2])  # a tick with as many digits as most of the typed ones
    raw_endpoint = f"tcp/127.0.0.1:{free_port()}"
    typed_endpoint = f"tcp/127.0.0.1:{free_port()}"
    # Both pongs run at once and the round trips alternate raw, typed, raw, typed …, so that
    # whatever else the machine does at a given moment weighs on both paths alike.
    with (
        zenoh.open(raw_config(raw_endpoint, None)) as session,
        Bus(BusConfig(listen=(typed_endpoint,), prefix="bench")) as bus,
    ):
        raw_alive = session.liveliness().declare_subscriber("bench/alive/raw", history=True)
        typed_alive = bus.liveliness_watcher("bench/alive/typed")
        children = [
            subprocess.Popen(
                [
                    sys.executable,
                    str(Path(__file__).resolve()),
                    "--role",
                    "pong-raw",
                    "--connect",
                    raw_endpoint,
                    "--n",
                    str(n),
                ]
            ),
            subprocess.Popen(
                [
                    sys.executable,
                    str(Path(__file__).resolve()),
                    "--role",
                    "pong-typed",
                    "--connect",
                    typed_endpoint,
                    "--n",
                    str(n),
                ]
            ),
        ]
        raw_alive.recv()
        if not typed_alive.wait_for("bench/alive/typed", True, 20.0):
            raise RuntimeError("typed pong did not start")
        time.sleep(0.3)
        raw_sub = session.declare_subscriber("bench/raw/pong")
        raw_pub = session.declare_publisher(
            "bench/raw/ping", express=True, congestion_control=zenoh.CongestionControl.BLOCK
        )
        typed_sub = bus.subscriber("bench/typed/pong", msgs.JointState, mode="queue")
        typed_pub = bus.publisher("bench/typed/ping", msgs.JointState)
        time.sleep(0.3)
        raw_times: list[float] = []
        typed_times: list[float] = []
        for i in range(n):
            t0 = time.perf_counter_ns()
            raw_pub.put(payload)
            raw_sub.recv()
            t1 = time.perf_counter_ns()
            typed_pub.put(messages[i])
            got = typed_sub.recv(5.0)
            t2 = time.perf_counter_ns()
            if got is None or got.message.tick != i:
                raise RuntimeError(f"typed round trip {i} lost")
            if i >= warmup:
                raw_times.append((t1 - t0) / 1000.0)
                typed_times.append((t2 - t1) / 1000.0)
        for child in children:
            child.wait(timeout=30)
    raw_times.sort()
    typed_times.sort()
    out = {
        "payload_bytes": float(len(payload)),
        "n": float(len(raw_times)),
        "raw_p50_us": statistics.median(raw_times),
        "raw_p99_us": percentile(raw_times, 0.99),
        "typed_p50_us": statistics.median(typed_times),
        "typed_p99_us": percentile(typed_times, 0.99),
    }
    out["ratio_p50"] = out["typed_p50_us"] / out["raw_p50_us"]
    out["ratio_p99"] = out["typed_p99_us"] / out["raw_p99_us"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--count", type=int, default=5000)
    parser.add_argument("--warmup", type=int, default=500)
    parser.add_argument("--role", choices=["main", "pong-raw", "pong-typed"], default="main")
    parser.add_argument("--connect", default="")
    parser.add_argument("--n", type=int, default=0)
    args = parser.parse_args()
    if args.role == "pong-raw":
        pong_raw(args.connect, args.n)
        return
    if args.role == "pong-typed":
        pong_typed(args.connect, args.n)
        return

    r = measure(args.count, args.warmup)
    print(
        f"bus round trip, {r['payload_bytes']:.0f}-byte JointState payload, two processes, peer mode on loopback"
    )
    print(f"{'path':<22}{'n':>7}{'p50 [us]':>12}{'p99 [us]':>12}")
    print(f"{'raw zenoh-python':<22}{r['n']:>7.0f}{r['raw_p50_us']:>12.1f}{r['raw_p99_us']:>12.1f}")
    print(
        f"{'mobman.bus typed':<22}{r['n']:>7.0f}{r['typed_p50_us']:>12.1f}{r['typed_p99_us']:>12.1f}"
    )
    print(
        f"ratio typed/raw: p50 {r['ratio_p50']:.2f}x, p99 {r['ratio_p99']:.2f}x (target p50 <= 1.3x)"
    )


if __name__ == "__main__":
    main()
