"""Bus faults on one stack.

SIGSTOP/SIGCONT of a controller host (1 s lease), a flood of malformed messages on every key
expression (hypothesis, derandomized, >= 10,000), payloads over MAX_PAYLOAD_BYTES, duplicated and
out-of-order ticks to the hosts and to the sim.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mobman.bus import MAX_PAYLOAD_BYTES
from mobman.msgs import ActivityEvent, JointEffortCommand, JointState
from tests.faults.fault_stack import FaultStack, audit, unguarded, wait_ticks
from tests.supervisor_stack import owning

pytestmark = [pytest.mark.faults, pytest.mark.slow]

LEASE_MS = 1000
FLOOD_EXAMPLES = 250
FLOOD_PER_EXAMPLE = 48  # 12,000 messages in all
ARM = tuple(f"wam_joint_{i}" for i in range(1, 8))


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FaultStack]:
    with FaultStack(tmp_path_factory.mktemp("faults_bus"), lease_ms=LEASE_MS) as s:
        s.wait_controllers(lambda st: owning(st, "twil_effort", "wam_gravity_hold"), timeout_s=60.0)
        s.events = s.collect(s.keys.activity("*"), ActivityEvent)  # type: ignore[attr-defined]
        s.resume()
        yield s


def flood_keys(s: FaultStack) -> list[str]:
    """Every key expression of the stack (data plane, queries' keys as puts, activity)."""
    k = s.keys
    keys = [
        k.joint_states("twil"),
        k.joint_states("wam"),
        k.effort_command("twil", "twil_effort"),
        k.effort_command("wam", "wam_gravity_hold"),
        k.reference("twil", "twil_effort"),
        k.reference("wam", "wam_gravity_hold"),
        k.status("twil", "twil_effort"),
        k.ground_truth("twil"),
        k.odometry("twil"),
        k.clock(),
        k.estimate("twil"),
        k.activity("sim"),
        k.activity("supervisor"),
    ]
    keys += [k.sim(v) for v in ("stats", "set_claims", "step", "set_initial_state")]
    keys += [
        k.host(h, v)
        for h in ("twil_ctrl", "wam_ctrl")
        for v in ("load", "switch", "set_parameters", "list")
    ]
    keys += [k.supervisor(v) for v in ("switch", "load", "list_controllers")] + [
        k.ident(v) for v in ("stats", "reset")
    ]
    return keys


def test_sigstop_of_a_host_is_seen_by_the_lease_and_sigcont_recovers(stack: FaultStack) -> None:
    """SIGSTOP of wam_ctrl.

    The sim's watchdog gives its actuators the safe command within the window and the supervisor
    sees the host lost within ~the 1 s lease; after SIGCONT it lives on.
    """
    stack.events.clear()  # type: ignore[attr-defined]
    t0 = wait_ticks(stack, 100).tick
    proc = stack.processes["wam_ctrl"]
    t_stop = time.monotonic()
    proc.signal(signal.SIGSTOP)
    lost_s = None
    try:
        deadline = time.monotonic() + 10.0
        while lost_s is None and time.monotonic() < deadline:
            for e in stack.events.messages():  # type: ignore[attr-defined]
                if e.kind == "host_lost" and e.details.get("host") == "wam_ctrl":
                    lost_s = time.monotonic() - t_stop
            time.sleep(0.02)
        wait_ticks(stack, 200)
    finally:
        proc.signal(signal.SIGCONT)
    time.sleep(2.0)
    a = audit(stack, t0)
    trips: dict[str, list[int]] = {}
    for e in stack.events.messages():  # type: ignore[attr-defined]
        if e.kind == "watchdog" and e.details.get("state") == "tripped":
            trips.setdefault(e.details["controller"], []).append(e.tick)
    bad = unguarded(a, trips)
    print(
        f"SIGSTOP wam_ctrl: host_lost after {lost_s} s (lease {LEASE_MS} ms); runs {[(o, n) for _, o, _, n in a.runs][:3]}; "
        f"trips {trips}; unguarded {bad}"
    )
    assert lost_s is not None and lost_s < 3 * LEASE_MS / 1000
    assert a.contiguous and a.consistent and bad == []
    assert proc.alive() and stack.probe()["wam_ctrl"]
    # back in service: the supervisor's fallback path or a switch gives the arm to gravity_hold again
    deadline = time.monotonic() + 30.0
    while not owning(stack.controllers(), "wam_gravity_hold") and time.monotonic() < deadline:
        stack.switch(["wam_gravity_hold"], [], strict=False, timeout_s=5.0)
        time.sleep(0.5)
    assert owning(stack.controllers(), "wam_gravity_hold")


garbage = st.one_of(
    st.binary(max_size=256),
    st.text(max_size=128).map(str.encode),
    st.dictionaries(
        st.sampled_from(
            ["robot", "tick", "names", "effort", "position", "controller", "claims", "x"]
        ),
        st.one_of(
            st.integers(),
            st.floats(allow_nan=True),
            st.text(max_size=8),
            st.lists(st.floats(), max_size=9),
            st.none(),
        ),
        max_size=6,
    ).map(lambda d: __import__("json").dumps(d, allow_nan=True).encode()),
)
ENCODINGS = (
    None,
    "application/json;mobman.JointState",
    "application/json;mobman.JointEffortCommand",
    "application/json;mobman.Empty",
    "application/json;mobman.SwitchRequest",
    "text/plain",
)


def test_a_flood_of_malformed_messages_crashes_nothing(stack: FaultStack) -> None:
    """>= 10,000 malformed payloads (hypothesis, derandomized) put on every key expression and sent as queries: every process stays alive and answers its query, no actuator is left uncommanded."""
    keys = flood_keys(stack)
    publishers = {key: stack.bus.raw_publisher(key) for key in keys}
    sent = [0]
    t0 = stack.sim_stats().tick

    @settings(
        derandomize=True,
        max_examples=FLOOD_EXAMPLES,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(
        payloads=st.lists(
            st.tuples(garbage, st.sampled_from(ENCODINGS)),
            min_size=FLOOD_PER_EXAMPLE,
            max_size=FLOOD_PER_EXAMPLE,
        ),
        start=st.integers(0, 1000),
    )
    def flood(payloads: list[tuple[bytes, str | None]], start: int) -> None:
        for i, (payload, encoding) in enumerate(payloads):
            key = keys[(start + i) % len(keys)]
            queried = ("/sim/", "/host/", "/supervisor/", "/ident/")
            # queries are slower: every 8th one as a query, the rest as puts on the key
            if any(part in key for part in queried) and i % 8 == 0:
                stack.bus.query_raw(key, payload, encoding, timeout_s=0.2)
                sent[0] += 1
                continue
            publishers[key].put(payload, encoding)
            sent[0] += 1

    flood()
    time.sleep(1.0)
    probe = stack.probe()
    a = audit(stack, t0)
    rejects = stack.sim_stats().malformed
    for publisher in publishers.values():  # undeclared here, not with the stack's bus
        publisher.close()
    print(
        f"flood: {sent[0]} malformed messages on {len(keys)} key expressions; sim counted {rejects} malformed commands; "
        f"probe {probe}; longest uncommanded {a.longest_uncommanded}"
    )
    assert sent[0] >= 10_000
    assert all(p.alive() for p in stack.processes.values() if p is not None and p.name in probe)
    assert probe and all(probe.values()), probe
    assert a.contiguous and a.consistent and a.beyond_watchdog() == {}


def test_oversized_payloads_are_refused_and_crash_nothing(stack: FaultStack) -> None:
    """Payloads over MAX_PAYLOAD_BYTES on the command, state and query keys: counted, never decoded."""
    big = b'{"robot": "twil", "names": [' + b'"x",' * (MAX_PAYLOAD_BYTES // 4) + b'"x"]}'
    assert len(big) > MAX_PAYLOAD_BYTES
    before = stack.sim_stats().malformed
    t0 = stack.sim_stats().tick
    for key in (
        stack.keys.effort_command("twil", "twil_effort"),
        stack.keys.joint_states("twil"),
        stack.keys.reference("twil", "twil_effort"),
    ):
        # through a bus publisher (congestion control BLOCK): a raw put may be dropped under load
        stack.bus.publisher(key, JointEffortCommand).put_raw(
            big, "application/json;mobman.JointEffortCommand"
        )
    for key in (stack.keys.sim("set_claims"), stack.keys.supervisor("switch")):
        stack.bus.query_raw(key, big, None, timeout_s=2.0)
    wait_ticks(stack, 300)
    after = stack.sim_stats().malformed
    probe = stack.probe()
    a = audit(stack, t0)
    print(
        f"oversized ({len(big)} bytes): sim malformed +{after - before}; probe {probe}; longest uncommanded {a.longest_uncommanded}"
    )
    assert after > before
    assert all(probe.values()), probe
    assert a.contiguous and a.consistent and a.beyond_watchdog() == {}


def test_duplicated_and_out_of_order_ticks_are_never_applied(stack: FaultStack) -> None:
    """Old, duplicated and future ticks.

    JointStates to the hosts and commands on the owners' keys to the sim are late (counted) and
    never applied; nothing crashes, no actuator uncommanded.
    """
    states = stack.bus.subscriber(stack.keys.joint_states("wam"), JointState, mode="latest")
    fake_state = stack.bus.publisher(stack.keys.joint_states("wam"), JointState)
    fake_cmd = stack.bus.publisher(
        stack.keys.effort_command("wam", "wam_gravity_hold"), JointEffortCommand
    )
    s0 = stack.sim_stats()
    t0 = s0.tick
    for i in range(300):
        got = states.recv(2.0)
        assert got is not None
        m = got.message
        for tick in (
            m.tick - 5,
            m.tick - 1,
            m.tick - 1,
            m.tick + 1000 + i,
            max(0, m.tick - 100),
        ):  # out of order, duplicated, future
            fake_state.put(
                JointState(
                    robot="wam",
                    tick=tick,
                    stamp_ns=tick * 1_000_000,
                    names=m.names,
                    position=m.position,
                    velocity=m.velocity,
                    effort=m.effort,
                )
            )
            fake_cmd.put(
                JointEffortCommand(
                    controller="wam_gravity_hold", tick=tick, names=ARM, effort=(99.0,) * 7
                )
            )
    wait_ticks(stack, 300)
    s1 = stack.sim_stats()
    a = audit(stack, t0)
    # the 99 N·m of the fake commands never reach a joint (applied they would sit at the clamp)
    last = states.recv(2.0).message
    from mobman.models.wam import EFFORT_LIMITS_NM

    probe = stack.probe()
    print(
        f"duplicated/out-of-order ticks: sim late +{s1.late_commands - s0.late_commands}, misses +{s1.misses - s0.misses}; "
        f"probe {probe}; longest uncommanded {a.longest_uncommanded}; last arm efforts {[round(e, 2) for e in last.effort]}"
    )
    assert s1.late_commands - s0.late_commands >= 300 * 4
    assert all(abs(e) < lim for e, lim in zip(last.effort, EFFORT_LIMITS_NM))
    assert all(probe.values()), probe
    assert a.contiguous and a.consistent and a.beyond_watchdog() == {}
