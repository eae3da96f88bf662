"""Ring subscribers keep the newest samples and never block a publisher; the hosts' auxiliary states use one."""

from __future__ import annotations

import threading

import pytest

from mobman import msgs
from mobman.bus import Bus, BusConfig, Keys
from mobman.bus.memory import MemoryBus
from mobman.runtime.host.auxiliary import QUEUE_DEPTH, AuxiliaryStates

DEPTH = 50


def _state(tick: int, robot: str = "twil") -> msgs.JointState:
    return msgs.JointState(
        robot=robot,
        tick=tick,
        stamp_ns=tick,
        names=("j",),
        position=(float(tick),),
        velocity=(0.0,),
        effort=(0.0,),
    )


def _publish_all(pub, ticks: int, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
    """Put ``ticks`` states from another thread; whether every put returned within ``timeout_s``."""

    def publish() -> None:
        for tick in range(ticks):
            pub.put(_state(tick))

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    thread.join(timeout=timeout_s)
    return not thread.is_alive()


@pytest.fixture(params=["zenoh", "memory"])
def bus(request):  # type: ignore[no-untyped-def]
    if request.param == "zenoh":
        with Bus(BusConfig(prefix="ringtest")) as b:
            yield b
    else:
        with MemoryBus("ringtest") as b:
            yield b


def test_a_full_ring_keeps_the_newest_in_order_and_never_blocks_the_publisher(bus) -> None:  # type: ignore[no-untyped-def]
    """Twenty times its depth put on an undrained ring all return, and the newest ``depth`` wait, in order."""
    sub = bus.subscriber(bus.key("twil", "joint_states"), msgs.JointState, mode="ring", depth=DEPTH)
    pub = bus.publisher(bus.key("twil", "joint_states"), msgs.JointState)
    assert _publish_all(pub, 20 * DEPTH, timeout_s=10.0), "a put blocked on a full ring"
    got = [r.message.tick for r in sub.drain()]
    assert got == list(range(19 * DEPTH, 20 * DEPTH)), got[:5]


def test_auxiliary_states_that_nobody_advances_never_block_the_simulators_put() -> None:
    """A host that wants twil's states but never ticks (robotless, colocated) lets 2.5x its depth of them be put in the same session; advance then takes the newest before the tick (its FIFO blocked the simulator at tick 10,001)."""
    with Bus(BusConfig(prefix="auxtest")) as bus:
        keys = Keys(bus.prefix)
        aux = AuxiliaryStates(bus, keys, host_robot="wam")
        aux.want(["twil"])
        pub = bus.publisher(keys.joint_states("twil"), msgs.JointState)
        ticks = int(2.5 * QUEUE_DEPTH)
        assert _publish_all(pub, ticks, timeout_s=30.0), "the simulator's put blocked"
        aux.advance(ticks - 1)
        assert aux.latest["twil"].position[0] == float(ticks - 2)
        aux.close()
