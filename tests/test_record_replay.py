"""Replay: byte-exact payloads in recorded order and timing, rate scaling, and Zenoh controls."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mobman.bus import Bus, BusConfig
from mobman.msgs import (
    BurstRequest,
    Clock,
    Empty,
    PlayerStatus,
    SeekRequest,
    SetRateRequest,
    encode,
)
from mobman.record.writer import McapRecordWriter
from mobman.runtime.launch import ProcessGroup, bus_args, free_port

N = 2000  # 2 s at 1 kHz


def make_recording(
    path: Path,
    prefix: str,
    n: int = N,
    period_ns: int = 1_000_000,
    pause_every: int = 0,
    pause_ns: int = 0,
) -> list[bytes]:
    """A 1 kHz Clock recording with slightly irregular log times (seeded jitter), and optionally a pause of ``pause_ns`` after every ``pause_every`` messages; its payloads."""
    rng = np.random.default_rng(1234)
    payloads = []
    t0 = time.time_ns()
    steps = period_ns + rng.integers(-200_000, 200_000, n)
    if pause_every:
        steps[pause_every::pause_every] += pause_ns
    log = t0 + np.cumsum(steps)
    with McapRecordWriter(path, metadata={"prefix": prefix}) as writer:
        for k in range(n):
            payload = encode(Clock(tick=k, stamp_ns=k * period_ns))
            payloads.append(payload)
            writer.write(f"{prefix}/sim/clock", "mobman.Clock", payload, int(log[k]), k * period_ns)
    return payloads


def start_player(group: ProcessGroup, path: Path, port: int, prefix: str, *extra: str):  # type: ignore[no-untyped-def]
    config = BusConfig(
        listen=(f"tcp/127.0.0.1:{free_port()}",), connect=(f"tcp/127.0.0.1:{port}",), prefix=prefix
    )
    return group.start(
        "player",
        [
            sys.executable,
            "-m",
            "mobman.cli",
            "bag",
            "play",
            str(path),
            "--no-progress",
            "--delay",
            "0.5",
            *extra,
            *bus_args(config),
        ],
    )


@pytest.fixture()
def net(tmp_path: Path):  # type: ignore[no-untyped-def]
    port = free_port()
    prefix = f"replay{port}"
    with (
        Bus(BusConfig(listen=(f"tcp/127.0.0.1:{port}",), prefix=prefix)) as bus,
        ProcessGroup(tmp_path / "logs") as group,
    ):
        yield bus, group, port, prefix, tmp_path


def collect(sub, n: int, timeout_s: float) -> list:  # type: ignore[no-untyped-def]
    out = []
    deadline = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < deadline:
        got = sub.recv(0.1)
        if got is not None:
            out.append(got)
    return out


def test_rate_1_keeps_order_bytes_and_timing(net) -> None:  # type: ignore[no-untyped-def]
    """At rate 1 every payload arrives byte for byte, in order, and on the recorded timing: in every tenth of the replay the median arrival is within 3 ms of the recorded clock."""
    bus, group, port, prefix, tmp = net
    path = tmp / "clock.mcap"
    # 1 kHz with a 25 ms pause after every 100 messages: a player that ignores the log times (a
    # fixed rate), bursts, or runs at another rate is off by tens of milliseconds within a window
    payloads = make_recording(path, prefix, pause_every=100, pause_ns=25_000_000)
    from mobman.record.reader import read_messages

    log_ns = np.array([m.log_time_ns for m in read_messages(path)])
    raw: list[tuple[bytes, int]] = []
    sub = bus.raw_subscriber(
        f"{prefix}/sim/clock", lambda s: raw.append((s.payload, time.monotonic_ns()))
    )
    proc = start_player(group, path, port, prefix)
    deadline = time.monotonic() + 20
    while len(raw) < N and time.monotonic() < deadline:
        time.sleep(0.05)
    sub.close()
    assert [p for p, _ in raw] == payloads, proc.log_tail()
    recv = np.array([t for _, t in raw], dtype=np.int64)
    err = (recv - recv[0]) - (log_ns - log_ns[0])
    err = err - np.median(err)
    window_ms = [float(np.median(chunk)) / 1e6 for chunk in np.array_split(err, 10)]
    print(
        f"replay timing error p50 {np.median(np.abs(err)) / 1e6:.3f} ms p99 {np.percentile(np.abs(err), 99) / 1e6:.3f} ms;"
        f" median per tenth {', '.join(f'{w:+.2f}' for w in window_ms)} ms"
    )
    # The bound is on the median of each window, not on single messages: how late one message
    # arrives is this machine's scheduling (p99 0.1-0.3 ms on an idle 2-core VM, 1.5-5 ms on a busy
    # one, 64 ms once on a CI machine, when p50 was 2.5 ms), and a stall of a few tens of
    # milliseconds moves a window's median by nothing. A wrong player moves it by ≥ 25 ms.
    assert max(abs(w) for w in window_ms) < 3.0, window_ms


def test_rate_10_is_ten_times_faster(net) -> None:  # type: ignore[no-untyped-def]
    """At rate 10 the recording's span replays in about a tenth of the time."""
    # 2 s at 200 Hz, replayed at 2 kHz: the rate scaling, not the player's throughput (a 1 kHz
    # recording at rate 10 is 10,000 msg/s into a Python subscriber; on two shared cores it
    # measured 7.4x once, throughput-bound: benchmarks/recorder.py measures throughput)
    bus, group, port, prefix, tmp = net
    path = tmp / "clock.mcap"
    n, period_ns = 400, 5_000_000
    make_recording(path, prefix, n=n, period_ns=period_ns)
    sub = bus.subscriber(f"{prefix}/sim/clock", Clock, mode="queue")
    start_player(group, path, port, prefix, "--rate", "10")
    got = collect(sub, n, 20)
    assert len(got) == n
    span_s = (got[-1].receive_ns - got[0].receive_ns) * 1e-9
    ratio = (n - 1) * period_ns * 1e-9 / span_s
    print(f"rate 10: replay span {span_s:.3f} s, speed-up {ratio:.2f}")
    assert 8.0 < ratio < 12.0


def test_pause_step_burst_seek_set_rate_over_zenoh(net) -> None:  # type: ignore[no-untyped-def]
    """Start paused: nothing flows.

    Step sends one message, burst(5) five; seek moves the position; set_rate/get_rate round-trip;
    resume plays the rest from the seek point; stop ends the player while it plays.
    """
    bus, group, port, prefix, tmp = net
    path = tmp / "clock.mcap"
    make_recording(path, prefix)
    sub = bus.subscriber(f"{prefix}/sim/clock", Clock, mode="queue")
    proc = start_player(group, path, port, prefix, "--start-paused")

    def call(verb: str, request=None) -> PlayerStatus:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + 20
        while True:
            try:
                return bus.call(
                    f"{prefix}/player/{verb}", request or Empty(), PlayerStatus, timeout_s=2.0
                )
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

    assert call("status").paused
    time.sleep(0.3)
    assert sub.drain() == []
    assert call("step").ok
    assert [r.message.tick for r in collect(sub, 1, 2)] == [0]
    assert call("burst", BurstRequest(n=5)).played == 6
    assert [r.message.tick for r in collect(sub, 5, 2)] == [1, 2, 3, 4, 5]
    status = call("seek", SeekRequest(time_s=1.5))
    assert abs(status.position_s - 1.5) < 0.01
    assert call("set_rate", SetRateRequest(rate=4.0)).rate == 4.0
    assert call("get_rate").rate == 4.0
    call("set_rate", SetRateRequest(rate=1.0))  # the rest lasts 0.5 s: stop arrives while it plays
    assert not call("resume").paused
    rest = collect(sub, 200, 5)
    first = rest[0].message.tick
    assert abs(first - 1500) < 10 and [r.message.tick for r in rest] == list(
        range(first, first + len(rest))
    )
    call("stop")
    proc.popen.wait(timeout=10)
    assert proc.popen.returncode == 0, proc.log_tail()
