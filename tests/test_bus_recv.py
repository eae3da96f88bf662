"""Subscriber.recv timeouts in one session: the reused per-subscriber alarm and the decode fast path."""

from __future__ import annotations

import threading
import time

import pytest

from mobman import msgs
from mobman.bus import Bus, BusConfig, Received

JS = "application/json;mobman.JointState"


def joint_state(tick: int) -> msgs.JointState:
    return msgs.JointState(
        robot="wam",
        tick=tick,
        stamp_ns=tick,
        names=("j1", "j2"),
        position=(0.1, 0.2),
        velocity=(0.0, 0.0),
        effort=(1.0, -1.0),
    )


@pytest.fixture
def bus():
    with Bus(BusConfig(prefix="recvtest")) as b:
        yield b


def publish_later(pub, messages, delay_s: float, gap_s: float = 0.0) -> threading.Thread:
    """Publish ``messages`` from another thread after ``delay_s`` (``gap_s`` apart)."""

    def run() -> None:
        time.sleep(delay_s)
        for m in messages:
            pub.put(m)
            if gap_s:
                time.sleep(gap_s)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_recv_on_a_silent_key_returns_none_after_the_timeout(bus):
    """recv(0.1) with nothing published returns None no sooner than 0.1 s and well within 1 s."""
    sub = bus.subscriber(bus.key("silent"), msgs.JointState)
    t0 = time.monotonic()
    assert sub.recv(0.1) is None
    assert 0.1 <= time.monotonic() - t0 < 1.0


def test_a_shorter_timeout_after_a_longer_one_is_honoured(bus):
    """After a recv(5.0) answered by a sample, recv(0.05) still times out after ~0.05 s, not 5 s."""
    sub = bus.subscriber(bus.key("a"), msgs.JointState)
    pub = bus.publisher(bus.key("a"), msgs.JointState)
    publish_later(pub, [joint_state(1)], 0.05)
    assert sub.recv(5.0).message.tick == 1
    t0 = time.monotonic()
    assert sub.recv(0.05) is None
    assert time.monotonic() - t0 < 1.0


def test_receives_faster_than_the_timeout_register_one_alarm(bus):
    """Twenty blocking recv(5.0) calls each answered within milliseconds register the alarm once."""
    sub = bus.subscriber(bus.key("b"), msgs.JointState)
    pub = bus.publisher(bus.key("b"), msgs.JointState)
    publish_later(pub, [joint_state(k) for k in range(20)], 0.05, gap_s=0.002)
    ticks = [sub.recv(5.0).message.tick for _ in range(20)]
    assert ticks == list(range(20))
    assert bus.alarms.registrations == 1


def test_an_alarm_whose_consumer_stopped_waiting_puts_no_wakeup(bus):
    """A sample answering recv(0.1) before its deadline leaves no wake-up behind once the deadline passes."""
    sub = bus.subscriber(bus.key("c"), msgs.JointState)
    pub = bus.publisher(bus.key("c"), msgs.JointState)
    publish_later(pub, [joint_state(1)], 0.02)
    assert sub.recv(0.1) is not None
    time.sleep(0.3)
    assert bus.alarms.wakeups == 0
    assert sub._subscriber.try_recv() is None


def test_timeouts_wake_the_consumer_but_never_reach_it(bus):
    """After several timed-out receives, the next sample is returned and only it is counted."""
    sub = bus.subscriber(bus.key("d"), msgs.JointState)
    pub = bus.publisher(bus.key("d"), msgs.JointState)
    for _ in range(3):
        assert sub.recv(0.02) is None
    assert bus.alarms.wakeups >= 1
    pub.put(joint_state(7))
    got = sub.recv(1.0)
    assert got is not None and got.message.tick == 7
    assert sub.drain() == []
    assert (sub.received, sub.accepted) == (1, 1)


def test_latest_mode_recv_times_out_too(bus):
    """A latest-mode subscriber's recv(0.05) on a silent key returns None within 1 s."""
    sub = bus.subscriber(bus.key("e"), msgs.JointState, mode="latest")
    t0 = time.monotonic()
    assert sub.recv(0.05) is None
    assert time.monotonic() - t0 < 1.0


def test_close_wakes_a_consumer_blocked_without_timeout(bus):
    """close() from another thread makes a recv(None) blocked in the channel return None."""
    sub = bus.subscriber(bus.key("f"), msgs.JointState)
    result: list[object] = []
    consumer = threading.Thread(target=lambda: result.append(sub.recv(None)), daemon=True)
    consumer.start()
    time.sleep(0.1)
    sub.close()
    consumer.join(timeout=2.0)
    assert not consumer.is_alive() and result == [None]


def test_a_wildcard_subscriber_reports_each_samples_own_key(bus):
    """A subscriber on prefix/w/* gets the concrete key of each sample, not its own expression."""
    sub = bus.subscriber(bus.key("w", "*"), msgs.JointState)
    pub_x = bus.publisher(bus.key("w", "x"), msgs.JointState)
    pub_y = bus.publisher(bus.key("w", "y"), msgs.JointState)
    pub_x.put(joint_state(1))
    pub_y.put(joint_state(2))
    keys = [sub.recv(1.0).key_expr for _ in range(2)]
    assert keys == [bus.key("w", "x"), bus.key("w", "y")]


def test_an_invalid_payload_under_the_subscribers_own_encoding_is_rejected(bus):
    """Bad JSON carried with the JointState encoding is counted as rejected and not returned."""
    sub = bus.subscriber(bus.key("g"), msgs.JointState)
    pub = bus.publisher(bus.key("g"), msgs.JointState)
    pub.put_raw(b'{"robot": "wam", "tick": "x"}', JS)
    pub.put(joint_state(3))
    got = sub.recv(1.0)
    assert got is not None and got.message.tick == 3
    assert bus.rejects.snapshot() == {bus.key("g"): 1}


def test_received_is_immutable(bus):
    """Fields of a Received cannot be reassigned."""
    r = Received("k", joint_state(1), 1, 2)
    with pytest.raises((AttributeError, TypeError)):
        r.key_expr = "other"  # type: ignore[misc]
    assert (r.key_expr, r.message.tick, r.receive_ns, r.receive_wall_ns) == ("k", 1, 1, 2)


def test_mixed_timeouts_under_traffic_never_overstay(bus):
    """Random timeouts (0-5 ms, and 2 s) against random traffic: no recv outlives its deadline by 1 s."""
    import random

    rng = random.Random(7)
    sub = bus.subscriber(bus.key("h"), msgs.JointState)
    pub = bus.publisher(bus.key("h"), msgs.JointState)
    stop = threading.Event()

    def traffic() -> None:
        k = 0
        while not stop.is_set():
            pub.put(joint_state(k))
            k += 1
            time.sleep(rng.uniform(0.0, 0.006))

    thread = threading.Thread(target=traffic, daemon=True)
    thread.start()
    try:
        worst = 0.0
        for i in range(400):
            timeout = 2.0 if i % 5 == 0 else rng.uniform(0.0, 0.005)
            t0 = time.monotonic()
            got = sub.recv(timeout)
            waited = time.monotonic() - t0
            if got is None:
                worst = max(worst, waited - timeout)
        assert worst < 1.0
    finally:
        stop.set()
        thread.join(timeout=2.0)
