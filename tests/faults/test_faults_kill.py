"""SIGKILL of each service in turn while the stack moves (twil_effort driving the wheels, wam_gravity_hold holding the arm), on one stack: ident, recorder, supervisor, twil_ctrl, wam_ctrl, then the simulator itself (restarted on its port: hosts and supervisor resume without restart)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import ActivityEvent, ClaimsReply, EffortReference
from tests.faults.fault_stack import WATCHDOG_TICKS, FaultStack, audit, unguarded, wait_ticks
from tests.supervisor_stack import owning

pytestmark = [pytest.mark.faults, pytest.mark.slow]

WHEELS = WHEEL_JOINTS


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FaultStack]:
    with FaultStack(tmp_path_factory.mktemp("faults_kill")) as s:
        s.wait_controllers(lambda st: owning(st, "twil_effort", "wam_gravity_hold"), timeout_s=60.0)
        s.trips = s.collect(s.keys.activity("sim"), ActivityEvent)  # type: ignore[attr-defined]
        s.resume()
        yield s


def drive(s: FaultStack) -> None:
    """A wheel effort reference for twil_effort (the base moves)."""
    s.bus.publisher(s.keys.reference("twil", "twil_effort"), EffortReference).put(
        EffortReference(names=WHEELS, effort=(0.3, 0.3))
    )


def trips(s: FaultStack) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    for e in s.trips.messages():  # type: ignore[attr-defined]
        if e.kind == "watchdog" and e.details.get("state") == "tripped":
            out.setdefault(e.details["controller"], []).append(e.tick)
    return out


def kill_and_report(s: FaultStack, name: str) -> tuple[int, int]:
    drive(s)
    before = wait_ticks(s, 200)
    s.processes[name].kill()
    after = wait_ticks(s, 500)
    return before.tick, after.tick


@pytest.mark.parametrize("name", ["ident", "recorder"])
def test_killing_an_observer_disturbs_no_actuator(stack: FaultStack, name: str) -> None:
    """SIGKILL of ident / recorder: the sim goes on, no owner misses a command, the service restarts."""
    t0, t1 = kill_and_report(stack, name)
    a = audit(stack, t0)
    print(f"SIGKILL {name}: {a.ticks} ticks audited, longest uncommanded {a.longest_uncommanded}")
    assert t1 > t0 and a.contiguous and a.consistent
    assert a.beyond_watchdog() == {}
    stack.start_extra(name)
    assert all(stack.probe().values()), stack.probe()


def test_killing_the_supervisor_disturbs_no_actuator(stack: FaultStack) -> None:
    """SIGKILL of the supervisor: controllers keep owning and commanding; a restarted one rebuilds the registry."""
    name = next(n for n in reversed(list(stack.processes)) if n.startswith("supervisor"))
    t0, _ = kill_and_report(stack, name)
    stack.start_supervisor(["--no-spawn"])
    stack.wait_controllers(lambda st: owning(st, "twil_effort", "wam_gravity_hold"), timeout_s=30.0)
    a = audit(stack, t0)
    print(
        f"SIGKILL supervisor: {a.ticks} ticks audited, longest uncommanded {a.longest_uncommanded}"
    )
    assert a.contiguous and a.consistent and a.beyond_watchdog() == {}


@pytest.mark.parametrize("host", ["twil_ctrl", "wam_ctrl"])
def test_killing_a_host_leaves_no_actuator_uncommanded_beyond_the_watchdog(
    stack: FaultStack, host: str
) -> None:
    """SIGKILL of a controller host.

    Its actuators get the safe command, its watchdog trips within the window, the sim and the other
    host go on; a restarted host is re-spawned by a switch.
    """
    controller = {"twil_ctrl": "twil_effort", "wam_ctrl": "wam_gravity_hold"}[host]
    t0, t1 = kill_and_report(stack, host)
    a = audit(stack, t0)
    bad = unguarded(a, trips(stack))
    print(
        f"SIGKILL {host}: {a.ticks} ticks audited; uncommanded runs {[(i, o, n) for i, o, _, n in a.runs]}; "
        f"trips {trips(stack)}; unguarded beyond {WATCHDOG_TICKS} ticks: {bad}"
    )
    assert t1 > t0 and a.contiguous and a.consistent
    assert bad == []
    # back: restart the host; the supervisor loads and activates its controller again
    stack.start_host(next(h for h in stack.hosts if h.host_name == host))
    deadline = time.monotonic() + 30.0
    while not owning(stack.controllers(), controller) and time.monotonic() < deadline:
        stack.switch([controller], [], strict=False, timeout_s=5.0)
        time.sleep(0.5)
    assert owning(stack.controllers(), controller)


def test_sim_restart_hosts_and_supervisor_resume(stack: FaultStack) -> None:
    """SIGKILL of the simulator and a restart on its port.

    Hosts and supervisor, never restarted, answer again, and the restarted sim gets every owner's
    commands (its own apply log).
    """
    pids = {n: p.pid for n, p in stack.processes.items() if n != "sim" and p.alive()}
    drive(stack)
    wait_ticks(stack, 200)
    stack.processes["sim"].kill()
    time.sleep(0.5)
    stack.apply_log.unlink()
    stack.processes["sim"] = stack.group.start_module("sim", "services.sim", stack._sim_argv())  # type: ignore[attr-defined]
    watcher = stack.bus.liveliness_watcher(stack.keys.alive("sim"))
    stack._wait_alive(watcher, "sim", stack.keys.alive("sim"))
    watcher.close()
    # the supervisor re-installs its claim table on the new sim (or a switch does)
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        claims = stack.call_sim("get_claims", None, ClaimsReply)
        if claims.claims:
            break
        stack.switch(["twil_effort", "wam_gravity_hold"], [], strict=False, timeout_s=5.0)
        time.sleep(0.5)
    stack.resume()
    wait_ticks(stack, 500)
    a = audit(stack, 0)
    print(
        f"sim restart: claims {sorted(set(claims.claims.values()))}; {a.ticks} ticks audited; longest uncommanded {a.longest_uncommanded}"
    )
    assert claims.claims
    assert {
        n: p.pid for n, p in stack.processes.items() if n in pids
    } == pids  # nobody else restarted
    assert all(stack.probe().values()), stack.probe()
    assert a.contiguous and a.consistent and a.beyond_watchdog() == {}
