"""bus.Outbox: messages of publishers declared with an outbox leave only at its flush, in order."""

from __future__ import annotations

import time

from mobman import msgs
from mobman.bus import Bus, BusConfig, Outbox
from mobman.runtime.launch import free_port


def clock(tick: int) -> msgs.Clock:
    return msgs.Clock(tick=tick, stamp_ns=tick * 1_000_000)


def test_outbox_holds_messages_until_flush_then_sends_them_in_order() -> None:
    """Nothing reaches a peer before flush().

    After it, every message of both publishers arrives, each key in the order it was put, and the
    outbox is empty.
    """
    port = free_port()
    a = BusConfig(mode="peer", listen=(f"tcp/127.0.0.1:{port}",), multicast=False, prefix="outbox")
    b = BusConfig(
        mode="peer",
        connect=(f"tcp/127.0.0.1:{port}",),
        listen=(f"tcp/127.0.0.1:{free_port()}",),
        multicast=False,
        prefix="outbox",
    )
    with Bus(a) as sender, Bus(b) as receiver:
        outbox = Outbox()
        first = sender.publisher(sender.key("first"), msgs.Clock, express=False, outbox=outbox)
        second = sender.publisher(sender.key("second"), msgs.Clock, express=False, outbox=outbox)
        sub = receiver.subscriber(receiver.key("*"), msgs.Clock, mode="queue")
        time.sleep(0.5)  # let the subscription reach the sender
        for tick in range(5):
            first.put(clock(tick))
            second.put(clock(100 + tick))
        assert len(outbox) == 10
        assert sub.recv(0.3) is None
        assert outbox.flush() == 10 and len(outbox) == 0 and outbox.flush() == 0
        got = []
        while len(got) < 10 and (r := sub.recv(2.0)) is not None:
            got.append((r.key_expr.rsplit("/", 1)[-1], r.message.tick))
        assert [t for k, t in got if k == "first"] == [0, 1, 2, 3, 4]
        assert [t for k, t in got if k == "second"] == [100, 101, 102, 103, 104]


def test_publisher_without_outbox_sends_at_once() -> None:
    """A publisher declared without an outbox is unaffected by another's pending messages."""
    with Bus(BusConfig(prefix="outbox2")) as bus:
        outbox = Outbox()
        held = bus.publisher(bus.key("held"), msgs.Clock, outbox=outbox)
        direct = bus.publisher(bus.key("direct"), msgs.Clock)
        sub = bus.subscriber(bus.key("*"), msgs.Clock, mode="queue")
        time.sleep(0.1)
        held.put(clock(1))
        direct.put(clock(2))
        r = sub.recv(1.0)
        assert r is not None and r.message.tick == 2 and sub.recv(0.2) is None
        outbox.flush()
        r = sub.recv(1.0)
        assert r is not None and r.message.tick == 1
