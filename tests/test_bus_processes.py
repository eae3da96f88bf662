"""Two real Zenoh sessions in separate processes on loopback, through mobman.bus."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from mobman import msgs
from mobman.bus import Bus, BusConfig
from mobman.errors import QueryTimeout
from mobman.runtime.launch import ProcessGroup, free_port

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def peer(tmp_path):
    """Start `tests/procs/bus_peer.py ROLE` connected to a Bus listening on a free port."""
    opened: list[tuple[ProcessGroup, Bus]] = []

    def start(role: str, prefix: str = "mobman"):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        bus = Bus(BusConfig(listen=(endpoint,), prefix=prefix))
        group = ProcessGroup(tmp_path)
        watcher = bus.liveliness_watcher(bus.key("alive", "peer"))
        proc = group.start(
            role, [sys.executable, "-m", "tests.procs.bus_peer", role, endpoint, prefix]
        )
        opened.append((group, bus))
        assert watcher.wait_for(bus.key("alive", "peer"), True, 20.0), proc.log_tail()
        return bus, proc, watcher

    yield start
    for group, bus in opened:
        group.stop()
        bus.close()


def joint_state(tick: int) -> msgs.JointState:
    return msgs.JointState(
        robot="wam",
        tick=tick,
        stamp_ns=tick * 1_000_000,
        names=("j1", "j2"),
        position=(0.1 * tick, -0.5),
        velocity=(1.0, 2.0),
        effort=(3.0, -4.0),
    )


def test_typed_pubsub_round_trip(peer):
    """A JointState published here comes back from the other process equal field by field."""
    bus, _, _ = peer("echo")
    sub = bus.subscriber(bus.key("out"), msgs.JointState, mode="queue")
    pub = bus.publisher(bus.key("in"), msgs.JointState)
    time.sleep(0.3)
    sent = [joint_state(k) for k in range(50)]
    for message in sent:
        pub.put(message)
    received = []
    deadline = time.monotonic() + 10
    while len(received) < len(sent) and time.monotonic() < deadline:
        got = sub.recv(0.5)
        if got is not None:
            received.append(got.message)
    assert received == sent


def test_query_reply(peer):
    """A typed query to the other process gets its typed reply."""
    bus, _, _ = peer("serve")
    reply = bus.call(
        bus.key("svc"),
        msgs.NameRequest(name="wam_computed_torque"),
        msgs.LifecycleReply,
        timeout_s=5,
    )
    assert reply == msgs.LifecycleReply(ok=True, message="hello wam_computed_torque")


def test_query_of_wrong_type_gets_error_reply(peer):
    """A request of the wrong type is answered with a typed Error naming the expected schema."""
    bus, _, _ = peer("serve")
    result = bus.query(bus.key("svc"), msgs.Empty(), msgs.LifecycleReply, timeout_s=5)
    assert isinstance(result, msgs.Error) and result.code == "malformed"
    assert "mobman.NameRequest" in result.message


def test_query_timeout(peer):
    """A query the other process receives but never answers raises QueryTimeout after its timeout."""
    bus, _, _ = peer("serve")
    t0 = time.monotonic()
    with pytest.raises(QueryTimeout) as info:
        bus.query(bus.key("slow"), msgs.Empty(), msgs.LifecycleReply, timeout_s=0.5)
    elapsed = time.monotonic() - t0
    assert 0.45 <= elapsed < 3.0
    assert "mobman/slow" in str(info.value)


def test_query_without_queryable_fails_fast(peer):
    """A query to a key no process serves raises QueryTimeout without waiting the whole timeout."""
    bus, _, _ = peer("token")
    t0 = time.monotonic()
    with pytest.raises(QueryTimeout):
        bus.query(bus.key("nobody"), msgs.Empty(), msgs.LifecycleReply, timeout_s=5.0)
    assert time.monotonic() - t0 < 4.0


def test_liveliness_put_then_delete_within_1s_of_sigkill(peer):
    """The peer's token is seen alive, and gone within 1 s of SIGKILL of its holder."""
    bus, proc, watcher = peer("token")
    key = bus.key("alive", "peer")
    assert key in watcher.alive
    t0 = time.monotonic()
    proc.kill()
    assert watcher.wait_for(key, False, 1.0)
    assert time.monotonic() - t0 < 1.0
