"""A queue subscriber that is not drained drops its oldest samples; it never blocks a publisher."""

from __future__ import annotations

import threading

import pytest

from mobman import msgs
from mobman.bus import Bus, BusConfig
from mobman.bus.memory import MemoryBus

DEPTH = 50


def _state(tick: int) -> msgs.JointState:
    return msgs.JointState(
        robot="twil",
        tick=tick,
        stamp_ns=tick,
        names=("j",),
        position=(0.0,),
        velocity=(0.0,),
        effort=(0.0,),
    )


@pytest.fixture(params=["zenoh", "memory"])
def bus(request):  # type: ignore[no-untyped-def]
    if request.param == "zenoh":
        with Bus(BusConfig(prefix="queuetest")) as b:
            yield b
    else:
        with MemoryBus("queuetest") as b:
            yield b


def test_a_full_queue_never_blocks_a_publisher_of_the_same_session(bus) -> None:  # type: ignore[no-untyped-def]
    """Twenty times its depth put on an undrained queue subscriber all return within 10 s (a full Zenoh FIFO channel blocked the simulator's put forever)."""
    sub = bus.subscriber(bus.key("twil", "joint_states"), msgs.JointState, depth=DEPTH)
    pub = bus.publisher(bus.key("twil", "joint_states"), msgs.JointState)
    ticks = 20 * DEPTH

    def publish() -> None:
        for tick in range(ticks):
            pub.put(_state(tick))

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    thread.join(timeout=10.0)
    assert not thread.is_alive(), "the publisher blocked on a full subscriber queue"
    got = [r.message.tick for r in sub.drain()]
    assert got == list(range(ticks - DEPTH, ticks)), got[:5]
