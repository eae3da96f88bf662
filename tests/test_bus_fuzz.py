"""Property-based fuzzing of the bus boundary: malformed payloads never crash a peer."""

from __future__ import annotations

import json
import sys
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mobman import msgs
from mobman.bus import Bus, BusConfig
from mobman.runtime.launch import ProcessGroup, free_port

JS = "application/json;mobman.JointState"
NR = "application/json;mobman.NameRequest"
FUZZ_EXAMPLES = 2200


def valid_joint_state() -> dict:
    return {
        "robot": "wam",
        "tick": 3,
        "stamp_ns": 3_000_000,
        "names": ["a", "b"],
        "position": [0.0, 1.0],
        "velocity": [0.0, 0.5],
        "effort": [1.0, -1.0],
    }


def _dump(d: dict) -> bytes:
    return json.dumps(d).encode()


@st.composite
def malformed(draw) -> tuple[bytes, str | None]:
    """A (payload, encoding) pair that is invalid for a JointState subscriber by construction."""
    kind = draw(
        st.sampled_from(
            [
                "binary",
                "truncated",
                "missing",
                "wrong_type",
                "mismatch",
                "absurd",
                "overflow",
                "nan_token",
                "unknown_field",
                "wrong_schema",
                "no_schema",
                "not_object",
                "bad_tick",
            ]
        )
    )
    d = valid_joint_state()
    enc: str | None = JS
    if kind == "binary":
        payload = b"\xff" + draw(st.binary(max_size=200))
    elif kind == "truncated":
        full = _dump(d)
        payload = full[: draw(st.integers(1, len(full) - 1))]
    elif kind == "missing":
        del d[draw(st.sampled_from(sorted(d)))]
        payload = _dump(d)
    elif kind == "wrong_type":
        field = draw(st.sampled_from(["robot", "tick", "names", "position", "velocity", "effort"]))
        d[field] = (
            draw(st.sampled_from([{"x": 1}, "text", [None], [[1.0]], True]))
            if field != "robot"
            else 5
        )
        if field == "tick":
            d[field] = draw(st.sampled_from(["7", 1.5, None, [1]]))
        payload = _dump(d)
    elif kind == "mismatch":
        field = draw(st.sampled_from(["position", "velocity", "effort"]))
        d[field] = draw(st.lists(st.floats(-10, 10), min_size=3, max_size=20))
        payload = _dump(d)
    elif kind == "absurd":
        n = draw(st.integers(4097, 6000))
        d["names"] = [f"j{i}" for i in range(n)]
        d["position"] = d["velocity"] = d["effort"] = [0.0] * n
        payload = _dump(d)
    elif kind == "overflow":
        payload = _dump(d).replace(b'"position": [0.0', b'"position": [1e400')
    elif kind == "nan_token":
        token = draw(st.sampled_from([b"NaN", b"Infinity", b"-Infinity"]))
        payload = _dump(d).replace(b'"effort": [1.0', b'"effort": [' + token)
    elif kind == "unknown_field":
        d[draw(st.text(alphabet="xyz_", min_size=1, max_size=8)).join(["extra_", ""])] = 1
        payload = _dump(d)
    elif kind == "wrong_schema":
        payload = _dump(d)
        enc = draw(
            st.sampled_from(
                ["application/json;mobman.Clock", "application/json;mobman.Nope", "text/plain"]
            )
        )
    elif kind == "no_schema":
        payload = _dump(d)
        enc = None
    elif kind == "not_object":
        payload = draw(st.sampled_from([b"[]", b"null", b"42", b'"s"', b"true"]))
    else:  # bad_tick
        d["tick"] = draw(st.sampled_from([-5, 2**63, -(2**40)]))
        payload = _dump(d)
    return payload, enc


@pytest.fixture(scope="module")
def fuzz_peer(tmp_path_factory):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    bus = Bus(BusConfig(listen=(endpoint,)))
    group = ProcessGroup(tmp_path_factory.mktemp("fuzz"))
    watcher = bus.liveliness_watcher(bus.key("alive", "peer"))
    proc = group.start("fuzz", [sys.executable, "-m", "tests.procs.bus_peer", "fuzz", endpoint])
    assert watcher.wait_for(bus.key("alive", "peer"), True, 20.0), proc.log_tail()
    time.sleep(0.3)
    yield bus, proc
    group.stop()
    bus.close()


def stats(bus: Bus) -> dict[str, int]:
    return bus.call(bus.key("fuzz", "stats"), msgs.Empty(), msgs.Counters, timeout_s=5).as_dict()


def test_fuzz_subscriber_and_queryable_reject_everything_and_survive(fuzz_peer):
    """≥2,000 malformed payloads: each rejected and counted by the peer, every query gets an Error, no crash."""
    bus, proc = fuzz_peer
    pub = bus.publisher(bus.key("fuzz", "sub"), msgs.JointState)
    before = stats(bus)
    sent: list[int] = [0]
    error_replies: list[int] = [0]

    @settings(
        max_examples=FUZZ_EXAMPLES,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(malformed())
    def send(case: tuple[bytes, str | None]) -> None:
        payload, enc = case
        pub.put_raw(payload, enc)
        sent[0] += 1
        query_enc = None if enc is None else enc.replace("mobman.JointState", "mobman.NameRequest")
        replies = bus.query_raw(bus.key("fuzz", "q"), payload, query_enc, timeout_s=5)
        assert len(replies) == 1, replies
        ok, raw, reply_enc = replies[0]
        assert not ok and reply_enc == "application/json;mobman.Error"
        err = msgs.decode(raw, msgs.Error)
        assert err.code == "malformed"
        error_replies[0] += 1

    send()
    assert sent[0] >= 2000
    deadline = time.monotonic() + 10
    after = stats(bus)
    while after["sub_received"] - before["sub_received"] < sent[0] and time.monotonic() < deadline:
        time.sleep(0.1)
        after = stats(bus)
    assert proc.alive()
    assert after["sub_received"] - before["sub_received"] == sent[0]
    assert after["sub_rejected"] - before["sub_rejected"] == sent[0]
    assert after["sub_valid"] == before["sub_valid"]
    assert after["q_rejected"] - before["q_rejected"] == sent[0] == error_replies[0]
    # and the peer still serves valid traffic afterwards
    reply = bus.call(
        bus.key("fuzz", "q"), msgs.NameRequest(name="still-alive"), msgs.LifecycleReply, timeout_s=5
    )
    assert reply.message == "still-alive"
