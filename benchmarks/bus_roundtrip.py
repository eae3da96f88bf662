"""Ping-pong round trips through mobman.bus typed pub/sub vs raw zenoh-python, same payload.

Two processes on loopback (peer mode, multicast off). The typed path encodes a JointState with
msgspec, validates on receipt and hands samples from the Zenoh callback to the consumer thread;
the raw path publishes the same bytes and receives them with zenoh's own FIFO channel.

    python benchmarks/bus_roundtrip.py [--count 5000]

Prints p50/p99 of both and the ratio typed/raw (target p50 ≤ 1.2×).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import zenoh  # noqa: E402  (the baseline is raw zenoh by definition)

from mobman import msgs  # noqa: E402
from mobman.bus import Bus, BusConfig  # noqa: E402
from mobman.bus.tools import ping_message  # noqa: E402
from mobman.runtime.launch import free_port  # noqa: E402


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
        pub = session.declare_publisher("bench/raw/pong", express=True)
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


def run_raw(session: zenoh.Session, count: int, warmup: int, payload: bytes) -> list[float]:
    sub = session.declare_subscriber("bench/raw/pong")
    pub = session.declare_publisher("bench/raw/ping", express=True)
    times = []
    for i in range(warmup + count):
        t0 = time.perf_counter_ns()
        pub.put(payload)
        sub.recv()
        if i >= warmup:
            times.append((time.perf_counter_ns() - t0) / 1000.0)
    return times


def run_typed(bus: Bus, count: int, warmup: int) -> list[float]:
    sub = bus.subscriber("bench/typed/pong", msgs.JointState, mode="queue")
    pub = bus.publisher("bench/typed/ping", msgs.JointState)
    times = []
    for i in range(warmup + count):
        message = ping_message(i)
        t0 = time.perf_counter_ns()
        pub.put(message)
        got = sub.recv(5.0)
        if got is None or got.message.tick != i:
            raise RuntimeError(f"typed round trip {i} lost")
        if i >= warmup:
            times.append((time.perf_counter_ns() - t0) / 1000.0)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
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

    payload = msgs.encode(ping_message(0))
    total = args.count + args.warmup
    results: dict[str, list[float]] = {}
    # Interleave rounds (raw, typed, raw, typed) so background load hits both alike.
    rounds = 2
    per_round = args.count // rounds
    for kind in ["raw", "typed"] * rounds:
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        n = per_round + args.warmup
        if kind == "raw":
            with zenoh.open(raw_config(endpoint, None)) as session:
                watcher = session.liveliness().declare_subscriber("bench/alive/raw", history=True)
                child = subprocess.Popen([sys.executable, __file__, "--role", "pong-raw", "--connect", endpoint, "--n", str(n)])
                watcher.recv()  # pong is up
                time.sleep(0.2)
                results.setdefault(kind, []).extend(run_raw(session, per_round, args.warmup, payload))
                child.wait(timeout=30)
        else:
            with Bus(BusConfig(listen=(endpoint,), prefix="bench")) as bus:
                watcher = bus.liveliness_watcher("bench/alive/typed")
                child = subprocess.Popen([sys.executable, __file__, "--role", "pong-typed", "--connect", endpoint, "--n", str(n)])
                if not watcher.wait_for("bench/alive/typed", True, 20.0):
                    raise RuntimeError("typed pong did not start")
                time.sleep(0.2)
                results.setdefault(kind, []).extend(run_typed(bus, per_round, args.warmup))
                child.wait(timeout=30)
    del total
    print(f"bus round trip, {len(payload)}-byte JointState payload, two processes, peer mode on loopback")
    print(f"{'path':<22}{'n':>7}{'p50 [us]':>12}{'p99 [us]':>12}")
    summary = {}
    for kind in ("raw", "typed"):
        values = sorted(results[kind])
        p50, p99 = statistics.median(values), percentile(values, 0.99)
        summary[kind] = (p50, p99)
        label = "raw zenoh-python" if kind == "raw" else "mobman.bus typed"
        print(f"{label:<22}{len(values):>7}{p50:>12.1f}{p99:>12.1f}")
    ratio50 = summary["typed"][0] / summary["raw"][0]
    ratio99 = summary["typed"][1] / summary["raw"][1]
    print(f"ratio typed/raw: p50 {ratio50:.2f}x, p99 {ratio99:.2f}x (target p50 <= 1.2x)")


if __name__ == "__main__":
    main()
