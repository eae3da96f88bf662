"""The supervisor's switch planner and transaction, start-up list, fallbacks and rebuild in one process.

The supervisor and a controller host run on an in-memory bus (:mod:`mobman.bus.memory`) with a
scripted simulator: it publishes joint states every millisecond from a thread, installs a claim
table at once (at the next tick) or, frozen, never answers. No Zenoh session, no child process.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from mobman.bus import Keys
from mobman.bus.memory import MemoryBus, MemoryNetwork
from mobman.control.config import load_controllers_config
from mobman.errors import ControllerError, SwitchRejected
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import (
    ActivityEvent,
    ClaimsReply,
    ControllerState,
    Empty,
    Error,
    HardwareInterface,
    JointState,
    ListControllersReply,
    ListHardwareInterfacesReply,
    SetClaimsRequest,
    SimStats,
    SwitchReply,
    SwitchRequest,
)
from mobman.runtime.host import ControllerHost, HostConfig
from services.supervisor.config import SupervisorConfig
from services.supervisor.registry import HostInfo, Registry, plan_switch
from services.supervisor.service import SupervisorService

P = "sip"
WHEELS = WHEEL_JOINTS
WHEEL_IFACES = tuple(f"{j}/effort" for j in WHEELS)
CONFIG = """
controller_manager:
  update_rate: 1000
effort:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  fallback_controllers: [hold]
  active: true
other:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  fallback_controllers: [hold]
hold:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
right:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint]
left:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_left_joint]
"""


class ScriptedSim:
    """The simulator's side of the supervisor's protocol: states, claim table, interfaces, stats."""

    def __init__(self, network: MemoryNetwork) -> None:
        self.bus = MemoryBus(P, network)
        self.keys = Keys(P)
        self.tick = 0
        self.claims: dict[str, str] = {}
        self.effective_tick = -1
        self.installed: list[tuple[int, dict[str, str]]] = []
        self.frozen = threading.Event()
        self._held: list[Any] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._states = self.bus.publisher(self.keys.joint_states("twil"), JointState)
        self.bus.queryable(self.keys.sim("get_claims"), Empty).serve(
            lambda _: ClaimsReply(claims=dict(self.claims), effective_tick=self.effective_tick)
        )
        self.bus.queryable(self.keys.sim("list_interfaces"), Empty).serve(
            lambda _: ListHardwareInterfacesReply(
                command_interfaces=tuple(
                    HardwareInterface(name=i, robot="twil", kind="command", limit=20.0)
                    for i in WHEEL_IFACES
                ),
                state_interfaces=(),
            )
        )
        self.bus.queryable(self.keys.sim("stats"), Empty).serve(
            lambda _: SimStats(world="twil", mode="lockstep", tick=self.tick)
        )
        self._set_claims = self.bus.queryable(self.keys.sim("set_claims"), SetClaimsRequest)
        self._threads = [
            threading.Thread(target=self._claims_loop, daemon=True),
            threading.Thread(target=self._ticks, daemon=True),
        ]
        for t in self._threads:
            t.start()
        self.bus.liveliness_token(self.keys.alive("sim"))

    def _install(self, incoming: Any) -> None:
        with self._lock:
            self.claims = dict(incoming.request.claims)
            self.effective_tick = self.tick + 1
            self.installed.append((self.effective_tick, dict(self.claims)))
        incoming.reply(ClaimsReply(claims=dict(self.claims), effective_tick=self.effective_tick))

    def _claims_loop(self) -> None:
        while not self._stop.is_set():
            incoming = self._set_claims.recv(0.01)
            if incoming is not None:
                self._held.append(incoming)
            if not self.frozen.is_set():
                for held in self._held:  # in order, as the simulator installs due tables
                    self._install(held)
                self._held.clear()

    def _ticks(self) -> None:
        z = (0.0, 0.0)
        while not self._stop.is_set():
            self.tick += 1
            self._states.put(
                JointState(
                    robot="twil",
                    tick=self.tick,
                    stamp_ns=self.tick * 1_000_000,
                    names=WHEELS,
                    position=z,
                    velocity=z,
                    effort=z,
                )
            )
            time.sleep(0.001)

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(1.0)
        self.bus.close()


class Stack:
    """A scripted simulator, one host running its loop, and (once started) the supervisor."""

    def __init__(self, tmp_path: Path, **supervisor: Any) -> None:
        (tmp_path / "controllers.yaml").write_text(CONFIG)
        self.config_path = tmp_path / "controllers.yaml"
        self.network = MemoryNetwork()
        self.keys = Keys(P)
        self.client = MemoryBus(P, self.network)
        self.events = self.client.subscriber(self.keys.activity("supervisor"), ActivityEvent)
        self.sim = ScriptedSim(self.network)
        self.host_bus = MemoryBus(P, self.network)
        self.host = ControllerHost(
            HostConfig(
                host_name="twil_ctrl", robot="twil", controllers_file=self.config_path, activate=()
            ),
            self.host_bus,  # type: ignore[arg-type]
        )
        self._host_stop = threading.Event()
        self._host_thread = threading.Thread(
            target=self.host.run, args=(self._host_stop,), daemon=True
        )
        self._host_thread.start()
        self.supervisor: SupervisorService | None = None
        self._sup_stop = threading.Event()
        self._sup_thread: threading.Thread | None = None
        self.supervisor_options = {"spawn_wait_s": 5.0, "host_timeout_s": 1.0, **supervisor}

    def start_supervisor(self, **options: Any) -> SupervisorService:
        self.sup_bus = MemoryBus(P, self.network)
        config = SupervisorConfig(**{**self.supervisor_options, **options})
        self.supervisor = SupervisorService(
            config,
            self.sup_bus,  # type: ignore[arg-type]
            load_controllers_config(self.config_path),
        )
        if self.supervisor.dispatch is not None:
            self.supervisor.dispatch.linger_s = 0.0
        self._sup_thread = threading.Thread(
            target=self.supervisor.run, args=(self._sup_stop,), daemon=True
        )
        self._sup_thread.start()
        assert self.supervisor.spawned.wait(5.0), "start-up list not done"
        return self.supervisor

    def call(self, verb: str, request: Any, reply_type: type, timeout_s: float = 5.0) -> Any:
        return self.client.query(
            self.keys.supervisor(verb), request, reply_type, timeout_s=timeout_s
        )

    def switch(self, **request: Any) -> SwitchReply:
        reply = self.call("switch", SwitchRequest(**request), SwitchReply)
        assert isinstance(reply, SwitchReply), reply
        return reply

    def controllers(self) -> dict[str, ControllerState]:
        reply = self.call("list_controllers", Empty(), ListControllersReply)
        return {c.name: c for c in reply.controllers}

    def host_states(self) -> dict[str, str]:
        return {n: s.controller.state.value for n, s in self.host.slots.items()}

    def wait(self, condition: Callable[[], bool], timeout_s: float = 5.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            time.sleep(0.005)
        return condition()

    def close(self) -> None:
        self._sup_stop.set()
        if self.supervisor is not None:
            assert self._sup_thread is not None
            self._sup_thread.join(2.0)
            self.supervisor.close()
            self.sup_bus.close()
        self._host_stop.set()
        self._host_thread.join(2.0)
        if self.host.dispatch is not None:
            self.host.dispatch.linger_s = 0.0
        self.host.close()
        self.host_bus.close()
        self.sim.close()
        self.client.close()


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[Stack]:
    s = Stack(tmp_path)
    try:
        s.start_supervisor()
        yield s
    finally:
        s.close()


def owners(stack: Stack) -> set[str]:
    return set(stack.sim.claims.values())


# ---------------------------------------------------------------------- the planner (pure)
def registry(**states: str) -> Registry:
    reg = Registry()
    reg.hosts["h"] = HostInfo("h", "twil", True)
    for name, state in states.items():
        ifaces = WHEEL_IFACES[:1] if name == "right" else WHEEL_IFACES
        reg.controllers[name] = ControllerState(
            name=name,
            type="effort_forward",
            host="h",
            state=state,
            required_command_interfaces=ifaces,
        )
    reg.command_interfaces = tuple(
        HardwareInterface(name=i, robot="twil", kind="command") for i in WHEEL_IFACES
    )
    return reg


def test_plan_swaps_the_owner_of_every_interface() -> None:
    """Activating b while deactivating the owner a plans prepare b, commit b's claims, deactivate a."""
    reg = registry(a="active", b="inactive")
    reg.claims = {i: "a" for i in WHEEL_IFACES}
    plan = plan_switch(reg, SwitchRequest(activate=("b",), deactivate=("a",)))
    assert (plan.activate, plan.deactivate, plan.claims) == (
        ["b"],
        ["a"],
        {i: "b" for i in WHEEL_IFACES},
    )


def test_plan_refuses_a_conflict_whatever_the_strictness() -> None:
    """An interface held by a controller not deactivated in the same switch refuses STRICT and BEST_EFFORT alike."""
    reg = registry(a="active", right="inactive")
    reg.claims = {i: "a" for i in WHEEL_IFACES}
    for strictness in ("STRICT", "BEST_EFFORT"):
        with pytest.raises(SwitchRejected) as info:
            plan_switch(reg, SwitchRequest(activate=("right",), strictness=strictness))
        assert info.value.code == "conflict" and "held by 'a'" in info.value.message


def test_plan_refuses_two_incoming_controllers_on_one_interface() -> None:
    """Two incoming controllers wanting the same interface are a conflict."""
    reg = registry(b="inactive", right="inactive")
    with pytest.raises(SwitchRejected, match="requested by both"):
        plan_switch(reg, SwitchRequest(activate=("b", "right")))


def test_plan_strict_refuses_and_best_effort_drops_an_invalid_entry() -> None:
    """An unconfigured incoming controller refuses STRICT (invalid_state) and is dropped by BEST_EFFORT."""
    reg = registry(b="unconfigured", right="inactive")
    with pytest.raises(SwitchRejected) as info:
        plan_switch(reg, SwitchRequest(activate=("b", "right")))
    assert info.value.code == "invalid_state"
    plan = plan_switch(reg, SwitchRequest(activate=("b", "right"), strictness="BEST_EFFORT"))
    assert plan.activate == ["right"] and [d.name for d in plan.dropped] == ["b"]


def test_plan_gives_claims_only_to_an_active_controller_that_owns_nothing() -> None:
    """A controller active on its host without claims only needs the claims (claim_only), not an activation."""
    plan = plan_switch(registry(a="active"), SwitchRequest(activate=("a",)))
    assert (plan.activate, plan.claim_only) == ([], ["a"])


def test_plan_releases_a_dead_owner_without_deactivating_it() -> None:
    """A dead controller that owns interfaces only loses its claims (release_only)."""
    reg = registry(a="dead", b="inactive")
    reg.claims = {i: "a" for i in WHEEL_IFACES}
    plan = plan_switch(reg, SwitchRequest(activate=("b",), deactivate=("a",)))
    assert (plan.deactivate, plan.release_only) == ([], ["a"])


def test_plan_refuses_a_name_both_to_activate_and_to_deactivate() -> None:
    """A controller named on both sides is invalid, and STRICT refuses the switch."""
    with pytest.raises(SwitchRejected, match="both to activate and to deactivate"):
        plan_switch(registry(a="active"), SwitchRequest(activate=("a",), deactivate=("a",)))


# ---------------------------------------------------------------------- the transaction
def test_the_start_up_list_is_activated_by_the_supervisor(stack: Stack) -> None:
    """At start the supervisor activates the active: true controller on its host and commits its claims."""
    assert stack.host_states()["effort"] == "active"
    assert stack.sim.claims == {i: "effort" for i in WHEEL_IFACES}
    assert stack.host_states()["other"] == "inactive"


def test_a_switch_commits_one_table_and_deactivates_the_outgoing(stack: Stack) -> None:
    """Effort → other: other active and owning from the effective tick, effort deactivated after."""
    reply = stack.switch(activate=("other",), deactivate=("effort",))
    assert reply.ok and reply.activated == ("other",) and reply.deactivated == ("effort",), reply
    assert stack.sim.installed[-1] == (reply.effective_tick, {i: "other" for i in WHEEL_IFACES})
    assert stack.host_states() == {
        "effort": "inactive",
        "other": "active",
        "hold": "inactive",
        "right": "inactive",
        "left": "inactive",
    }
    listed = stack.controllers()
    assert (
        listed["other"].claimed_interfaces == tuple(sorted(WHEEL_IFACES))
        and listed["effort"].claimed_interfaces == ()
    )


def test_a_conflicting_switch_is_refused_and_changes_nothing(stack: Stack) -> None:
    """Activating right while effort holds its wheel is refused naming interface and holder; nothing moves."""
    before = len(stack.sim.installed)
    reply = stack.switch(activate=("right",))
    assert not reply.ok and "conflict" in reply.message and "held by 'effort'" in reply.message
    assert len(stack.sim.installed) == before and stack.host_states()["right"] == "inactive"


def test_strict_with_a_failing_activation_rolls_back_and_keeps_the_owner(stack: Stack) -> None:
    """STRICT: one incoming activation fails → the other incoming is deactivated again, the owner keeps its claims."""

    def refuse(state: Any) -> None:
        raise ControllerError("cannot start from this state")

    stack.host.slots["left"].controller.on_activate = refuse  # type: ignore[method-assign]
    before = len(stack.sim.installed)
    reply = stack.switch(activate=("right", "left"), deactivate=("effort",), strictness="STRICT")
    assert not reply.ok and "cannot start from this state" in reply.message, reply
    assert len(stack.sim.installed) == before and owners(stack) == {"effort"}
    states = stack.host_states()
    assert (states["right"], states["left"], states["effort"]) == ("inactive", "inactive", "active")


def test_best_effort_commits_the_subset_that_activated(stack: Stack) -> None:
    """BEST_EFFORT: the failing activation is dropped with its reason, the rest is committed."""

    def refuse(state: Any) -> None:
        raise ControllerError("cannot start from this state")

    stack.host.slots["right"].controller.on_activate = refuse  # type: ignore[method-assign]
    reply = stack.switch(activate=("right",), deactivate=("effort",), strictness="BEST_EFFORT")
    assert (
        reply.ok
        and [d.name for d in reply.dropped] == ["right"]
        and reply.deactivated == ("effort",)
    )
    assert "activation_failed" in reply.dropped[0].reason
    assert stack.sim.claims == {} and stack.host_states()["effort"] == "inactive"


def test_a_commit_the_simulator_does_not_answer_times_out_and_changes_nothing(
    tmp_path: Path,
) -> None:
    """A frozen simulator: the switch fails with timeout, the incoming is rolled back, the old table is re-queued behind."""
    s = Stack(tmp_path)
    try:
        s.start_supervisor()
        s.sim.frozen.set()
        reply = s.switch(activate=("other",), deactivate=("effort",), timeout_s=0.3)
        assert not reply.ok and reply.message.startswith("timeout"), reply
        assert s.host_states()["other"] == "inactive" and s.host_states()["effort"] == "active"
        s.sim.frozen.clear()
        assert s.wait(lambda: len(s.sim.installed) >= 3)
        assert s.sim.installed[-2][1] == {i: "other" for i in WHEEL_IFACES}
        assert s.sim.claims == {
            i: "effort" for i in WHEEL_IFACES
        }  # the old table, installed last, wins
    finally:
        s.close()


def test_an_update_error_of_the_owner_switches_to_its_fallback(stack: Stack) -> None:
    """The owner raising in update → the supervisor switches its interfaces to its fallback_controllers."""

    def fail(*args: Any, **kwargs: Any) -> Any:
        raise ZeroDivisionError("a bug in the controller")

    stack.host.slots["effort"].controller.update = fail  # type: ignore[method-assign]
    assert stack.wait(lambda: stack.sim.claims == {i: "hold" for i in WHEEL_IFACES})
    assert stack.wait(lambda: stack.host_states()["effort"] == "inactive")
    kinds: list[str] = []
    assert stack.wait(
        lambda: (
            bool(kinds.extend(e.message.kind for e in stack.events.drain())) or "fallback" in kinds
        )
    )


def test_a_host_whose_liveliness_goes_is_marked_dead(stack: Stack) -> None:
    """When the host's session ends its controllers are dead and a switch to them is refused."""
    stack._host_stop.set()
    stack._host_thread.join(2.0)
    stack.host.dispatch.linger_s = 0.0  # type: ignore[union-attr]
    stack.host.close()
    stack.host_bus.close()
    assert stack.wait(lambda: stack.controllers()["effort"].state == "dead")
    reply = stack.switch(activate=("other",))
    assert not reply.ok and "dead" in reply.message
    assert stack.wait(lambda: stack.sim.claims == {})  # the dead owner's interfaces released


def test_a_restarted_supervisor_rebuilds_the_registry_and_changes_nothing(stack: Stack) -> None:
    """A second supervisor reads the hosts and the claim table; its start-up list activates nothing more."""
    before = list(stack.sim.installed)
    stack._sup_stop.set()
    assert stack._sup_thread is not None
    stack._sup_thread.join(2.0)
    assert stack.supervisor is not None
    stack.supervisor.close()
    stack.sup_bus.close()
    stack._sup_stop = threading.Event()
    stack.start_supervisor()
    listed = stack.controllers()
    assert listed["effort"].state == "active" and listed["effort"].claimed_interfaces == tuple(
        sorted(WHEEL_IFACES)
    )
    assert stack.sim.installed == before


def test_supervisor_refusals_carry_snake_case_codes(stack: Stack) -> None:
    """Unknown controllers and loads of loaded ones are Error replies with their codes."""
    from mobman.msgs import ConfigureRequest, LoadRequest

    unknown = stack.call("configure", ConfigureRequest(name="nope"), Error)
    exists = stack.call("load", LoadRequest(name="effort"), Error)
    assert (unknown.code, exists.code) == ("unknown_controller", "exists")
