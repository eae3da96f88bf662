"""The supervisor: the controller manager of the stack (ros2_control's controller_manager over Zenoh).

It keeps a registry (:mod:`services.supervisor.registry`) of the controller hosts (liveliness
``<prefix>/alive/host/<host>``, ``list`` queries), their controllers and the simulator's claim
table and interfaces (``get_claims``, ``list_interfaces``), and answers queries under
``Keys.supervisor(verb)`` (see ``services/supervisor/README.md`` for the table).

A **switch** is a transaction with a tick boundary:

1. validate (:func:`~services.supervisor.registry.plan_switch`): names, states, conflicts per
   command interface (a conflict is refused whatever the strictness, naming interface and holder);
2. prepare: the incoming controllers are activated on their hosts (in parallel): they compute and
   publish, but the simulator rejects their commands (they own nothing yet);
3. commit: one ``set_claims`` to the simulator, which installs the whole new table at one tick
   boundary and replies with that tick (``effective_tick``);
4. the outgoing controllers are deactivated on their hosts.

If anything fails before the commit, STRICT deactivates what step 2 activated and nothing else has
changed (the outgoing controllers were never touched); BEST_EFFORT commits the valid subset and
reports what it dropped and why. The switch's limits are ``timeout_s`` (wall clock; 0 = 60 s) and
``timeout_ticks`` (simulator ticks counted from the request; 0 = none): a paused simulator does
not advance ticks, and a paused simulator installs a table at once, so a switch never waits for a
resume. A commit that times out re-queues the previous table behind the new one (the simulator
installs due tables in order at the same boundary, the last one wins), so a late table can never
take effect after a failure was reported.

**Fallbacks**: when an owning controller reports an update error (host ``controller_error``
event) or its host's liveliness token disappears (its controllers are marked ``dead`` at once),
the supervisor switches, through the same commit, from it to its ``fallback_controllers``
(BEST_EFFORT; if even that is refused, it releases the failed controller's interfaces so they get
the safe command and the lockstep simulator stops waiting for them).

**Restart**: on start it rebuilds the registry from the hosts' ``list`` replies and the simulator's
``get_claims``; it changes nothing that runs. The start-up list (``spawn``) then loads, configures
and activates the listed controllers whose interfaces nobody holds, like ros2_control's spawner.

**Activity**: an :class:`ActivityEvent` (with every controller's state) on
``<prefix>/activity/supervisor`` on every change; the last one is answered by the queryable
``<prefix>/supervisor/activity_latest`` for late joiners (ros2's latched topic).
"""

from __future__ import annotations

import collections
import logging
import queue
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from concurrent.futures import wait as wait_futures
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import msgspec

from mobman.bus import Bus, Keys
from mobman.control.config import DEFAULT_PATH, ControllersConfig, load_controllers_config
from mobman.errors import ConfigError, MobmanError, QueryTimeout
from mobman.msgs import (
    ActivateRequest,
    ActivityEvent,
    CleanupRequest,
    ClaimsReply,
    Clock,
    ConfigureRequest,
    ControllerState,
    ControllerTypeInfo,
    DeactivateRequest,
    DroppedController,
    Empty,
    Error,
    HostListReply,
    LifecycleReply,
    ListControllersReply,
    ListControllerTypesReply,
    ListHardwareInterfacesReply,
    LoadRequest,
    Message,
    NameRequest,
    SetClaimsRequest,
    SetParametersRequest,
    SwitchReply,
    SwitchRequest,
    UnloadRequest,
)
from services.supervisor.registry import HostInfo, Registry, SwitchRejected, plan_switch

log = logging.getLogger("mobman.supervisor")

#: Supervisor verbs and their request types.
VERBS: dict[str, type[Message]] = {
    "list_controllers": Empty,
    "list_controller_types": Empty,
    "list_hardware_interfaces": Empty,
    "load": LoadRequest,
    "configure": ConfigureRequest,
    "cleanup": CleanupRequest,
    "unload": UnloadRequest,
    "switch": SwitchRequest,
    "set_parameters": SetParametersRequest,
    "activity_latest": Empty,
}

#: Wall-clock limit of a switch whose ``timeout_s`` is 0 [s].
MAX_SWITCH_S = 60.0
SOURCE = "supervisor"


@dataclass(frozen=True)
class SupervisorConfig:
    """How the supervisor runs (section ``supervisor`` of a stack file).

    Attributes:
        spawn: Controllers to load, configure and activate at start (None = those with
            ``active: true`` in controllers.yaml; empty = none).
        spawn_wait_s: How long the start-up waits for the simulator and the hosts [s].
        spawn_timeout_s: Wall-clock limit of the start-up switch [s].
        host_timeout_s: Limit of a lifecycle query to a host outside a switch [s].
        fallback_timeout_s: Wall-clock limit of a fallback switch [s].
        deactivate_timeout_s: Limit of the post-commit deactivations [s].
    """

    spawn: Optional[tuple[str, ...]] = None
    spawn_wait_s: float = 30.0
    spawn_timeout_s: float = 10.0
    host_timeout_s: float = 5.0
    fallback_timeout_s: float = 2.0
    deactivate_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("spawn_wait_s", "spawn_timeout_s", "host_timeout_s", "fallback_timeout_s", "deactivate_timeout_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"supervisor.{name}", "a number of seconds > 0", getattr(self, name))


def load_supervisor_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> SupervisorConfig:
    """Defaults → ``supervisor`` section of ``path`` → ``MOBMAN_SUPERVISOR_*`` → overrides."""
    from mobman.runtime.config import load_config

    return load_config(SupervisorConfig, path, section="supervisor", env_prefix="MOBMAN_SUPERVISOR_", overrides=overrides)


class SupervisorService:
    """The controller manager.

    Args:
        config: Supervisor settings.
        bus: An open bus (not closed by the service).
        controllers: The controllers configuration (fallbacks, hosts of unloaded controllers, spawn list).
    """

    def __init__(self, config: SupervisorConfig, bus: Bus, controllers: ControllersConfig) -> None:
        self.config = config
        self.bus = bus
        self.keys = Keys(bus.prefix)
        self.controllers_config = controllers
        self.reg = Registry()
        self._lock = threading.RLock()  # registry data
        self._txn = threading.Lock()  # one change (switch, lifecycle, refresh, fallback) at a time
        self._pool = ThreadPoolExecutor(max_workers=8, thread_name_prefix="supervisor-call")
        self._jobs: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self._pending_refresh: set[str] = set()
        self._expected: collections.Counter[tuple[str, str]] = collections.Counter()
        self._abandoned: set[str] = set()
        self._sim_alive = False
        self._sim_known = False
        self._tick = -1
        self._paused = False
        self._seq = 0
        self._last_event: ActivityEvent | None = None
        self._stop = threading.Event()
        self.spawned = threading.Event()
        self._clock = bus.subscriber(self.keys.clock(), Clock, mode="latest")
        self._events = bus.publisher(self.keys.activity(SOURCE), ActivityEvent, express=False)
        self._activity = bus.subscriber(self.keys.activity("*"), ActivityEvent, mode="queue")
        self._queryables = []
        for verb, request_type in VERBS.items():
            q = bus.queryable(self.keys.supervisor(verb), request_type)
            q.serve(self._guarded(getattr(self, f"_q_{verb}")), name=f"supervisor:{verb}")
            self._queryables.append(q)
        self._watch = bus.liveliness_watcher(self.keys.alive("**"))
        self._threads = [
            threading.Thread(target=self._liveliness_loop, name="supervisor-liveliness", daemon=True),
            threading.Thread(target=self._activity_loop, name="supervisor-activity", daemon=True),
            threading.Thread(target=self._worker_loop, name="supervisor-worker", daemon=True),
            threading.Thread(target=self._spawn_loop, name="supervisor-spawn", daemon=True),
        ]
        for t in self._threads:
            t.start()
        self._token = bus.liveliness_token(self.keys.alive(SOURCE))

    # ------------------------------------------------------------------ helpers
    def sim_tick(self) -> int:
        """The simulator's newest tick (from its clock), -1 if unknown."""
        got = self._clock.poll()
        if got is not None:
            self._tick = got.message.tick
            self._paused = got.message.paused
        return self._tick

    def _guarded(self, handler: Callable[[Any], Message]) -> Callable[[Any], Message]:
        def run(request: Any) -> Message:
            return handler(request)

        return run

    def _event(self, kind: str, message: str, **details: str) -> ActivityEvent:
        with self._lock:
            event = ActivityEvent(
                seq=self._seq, source=SOURCE, kind=kind, message=message[:4000], tick=max(self._tick, -1),
                controllers=self.reg.views(), details={k: str(v)[:4000] for k, v in details.items()},
            )
            self._seq += 1
            self._last_event = event
        self._events.put(event)
        log.info("%s: %s", kind, message)
        return event

    def _host_call(self, host: str, verb: str, request: Message, reply_type: type, timeout_s: float) -> Message:
        name = getattr(request, "name", "")
        if verb in ("load", "configure", "activate", "deactivate", "cleanup", "unload", "set_parameters"):
            with self._lock:
                self._expected[(name, verb)] += 1
        try:
            reply = self.bus.query(self.keys.host(host, verb), request, reply_type, timeout_s=max(timeout_s, 0.01))
        except QueryTimeout:
            with self._lock:  # it may still happen: its event must then trigger a refresh
                if self._expected[(name, verb)] > 0:
                    self._expected[(name, verb)] -= 1
                if verb == "activate":
                    self._abandoned.add(name)
            return Error(code="timeout", message=f"host {host} did not answer {verb} '{name}' within {timeout_s:.3g} s",
                         hint="is the host alive and its loop running? (the switch changed nothing)")
        if isinstance(reply, Error):
            with self._lock:
                if self._expected[(name, verb)] > 0:
                    self._expected[(name, verb)] -= 1
        elif isinstance(reply, LifecycleReply) and reply.controller is not None:
            with self._lock:
                self.reg.update(reply.controller)
        return reply

    def _unknown(self, name: str) -> Error:
        with self._lock:
            loaded = self.reg.known_names()
        configured = ", ".join(sorted(n for n in self.controllers_config.controllers if n not in self.reg.controllers)) or "none"
        return Error(
            code="unknown_controller",
            message=f"unknown controller '{name}' (loaded: {loaded}; configured, not loaded: {configured})",
            hint="use one of the loaded names, or load a configured one first",
        )

    def _host_of(self, name: str) -> tuple[ControllerState | None, Error | None]:
        with self._lock:
            state = self.reg.controllers.get(name)
            alive = state is not None and self.reg.hosts.get(state.host, HostInfo(state.host)).alive
        if state is None:
            return None, self._unknown(name)
        if state.state == "dead" or not alive:
            return None, Error(code="dead", message=f"controller '{name}' is dead: host {state.host} is gone",
                               hint=f"restart host {state.host}")
        return state, None

    def _acquire(self, timeout_s: float = 60.0) -> bool:
        return self._txn.acquire(timeout=timeout_s)

    # ------------------------------------------------------------------ queries
    def _q_list_controllers(self, _: Empty) -> Message:
        with self._lock:
            return ListControllersReply(controllers=self.reg.views())

    def _q_list_controller_types(self, _: Empty) -> Message:
        with self._lock:
            infos = [ControllerTypeInfo(type=t, host=h.name) for h in self.reg.hosts.values() if h.alive for t in h.types]
        return ListControllerTypesReply(types=tuple(sorted(infos, key=lambda i: (i.type, i.host))))

    def _q_list_hardware_interfaces(self, _: Empty) -> Message:
        with self._lock:
            if not self._sim_known:
                return Error(code="no_simulator", message="the simulator's interfaces are not known yet",
                             hint="start the simulator on the same prefix")
            commands, states = self.reg.hardware_interfaces()
        return ListHardwareInterfacesReply(command_interfaces=commands, state_interfaces=states)

    def _q_activity_latest(self, _: Empty) -> Message:
        with self._lock:
            if self._last_event is None:
                return Error(code="no_event", message="the supervisor has published no activity yet")
            return self._last_event

    def _q_load(self, request: LoadRequest) -> Message:
        if not self._acquire():
            return Error(code="busy", message="the supervisor is busy with another change")
        try:
            with self._lock:
                existing = self.reg.controllers.get(request.name)
                alive_hosts = sorted(h.name for h in self.reg.hosts.values() if h.alive)
            if existing is not None and existing.state != "dead":
                return Error(code="exists", message=f"controller '{request.name}' is already loaded on host {existing.host} ({existing.state})",
                             hint="unload it first or pick another name")
            entry = self.controllers_config.controllers.get(request.name)
            host = request.host or (entry.host if entry is not None else "")
            if not host:
                if len(alive_hosts) == 1:
                    host = alive_hosts[0]
                else:
                    return Error(code="no_host", message=f"'{request.name}' is not configured: say which host loads it (hosts: {', '.join(alive_hosts) or 'none'})",
                                 hint="give a host (mobman control load NAME --host HOST --type TYPE)")
            if host not in alive_hosts:
                return Error(code="dead", message=f"host {host} is not alive (alive: {', '.join(alive_hosts) or 'none'})",
                             hint=f"start host {host} on the same prefix")
            forwarded = msgspec.structs.replace(request, host=host)
            reply = self._host_call(host, "load", forwarded, LifecycleReply, self.config.host_timeout_s)
            if isinstance(reply, LifecycleReply):
                self._event("controller_state", f"loaded '{request.name}' on {host}", controller=request.name, transition="load")
            return reply
        finally:
            self._txn.release()

    def _forward(self, verb: str, request: NameRequest | SetParametersRequest, check: Callable[[ControllerState], Error | None] | None = None) -> Message:
        if not self._acquire():
            return Error(code="busy", message="the supervisor is busy with another change")
        try:
            state, err = self._host_of(request.name)
            if err is not None:
                return err
            assert state is not None
            if check is not None and (refused := check(state)) is not None:
                return refused
            reply = self._host_call(state.host, verb, request, LifecycleReply, self.config.host_timeout_s)
            if isinstance(reply, LifecycleReply):
                self._event("controller_state", f"{verb} '{request.name}': {reply.message}", controller=request.name, transition=verb)
            return reply
        finally:
            self._txn.release()

    def _q_configure(self, request: ConfigureRequest) -> Message:
        return self._forward("configure", request)

    def _q_cleanup(self, request: CleanupRequest) -> Message:
        return self._forward("cleanup", request)

    def _q_set_parameters(self, request: SetParametersRequest) -> Message:
        return self._forward("set_parameters", request)

    def _q_unload(self, request: UnloadRequest) -> Message:
        with self._lock:
            state = self.reg.controllers.get(request.name)
            owns = bool(self.reg.claimed_by(request.name))
        if state is not None and state.state == "dead":
            with self._lock:
                if owns:
                    return Error(code="invalid_state", message=f"'{request.name}' is dead but still owns interfaces",
                                 hint=f"switch them away first: mobman control switch --deactivate {request.name}")
                self.reg.controllers.pop(request.name, None)
            self._event("controller_state", f"forgot dead '{request.name}'", controller=request.name, transition="unload")
            return LifecycleReply(ok=True, message=f"forgot dead controller '{request.name}'",
                                  controller=msgspec.structs.replace(state, state="finalized"))

        def not_active(s: ControllerState) -> Error | None:
            if s.state == "active" or owns:
                return Error(code="invalid_state", message=f"cannot unload '{s.name}' while it is active",
                             hint=f"deactivate it first: mobman control switch --deactivate {s.name}")
            return None

        return self._forward("unload", request, not_active)

    def _q_switch(self, request: SwitchRequest) -> Message:
        if not self._acquire(request.timeout_s or MAX_SWITCH_S):
            return SwitchReply(ok=False, message="timeout: the supervisor was busy with another change for the whole switch timeout")
        try:
            return self.switch(request)
        finally:
            self._txn.release()

    # ------------------------------------------------------------------ the transaction (under _txn)
    def switch(self, request: SwitchRequest, *, reason: str = "request") -> SwitchReply:
        """Run one switch transaction (the caller holds the transaction lock)."""
        t0 = time.monotonic()
        tick0 = self.sim_tick()
        wall_s = request.timeout_s if request.timeout_s > 0 else MAX_SWITCH_S
        deadline = t0 + wall_s
        tick_deadline = tick0 + request.timeout_ticks if request.timeout_ticks > 0 and tick0 >= 0 else None
        strict = request.strictness == "STRICT"

        def fail(message: str, dropped: tuple[DroppedController, ...] = ()) -> SwitchReply:
            self._event("switch_failed", message, reason=reason)
            return SwitchReply(ok=False, message=message, dropped=dropped)

        if not self._sim_alive:
            return fail("the simulator is not alive: no claim table can be committed (start it on the same prefix)")
        with self._lock:
            try:
                plan = plan_switch(self.reg, request)
            except SwitchRejected as exc:
                return fail(exc.message, exc.dropped)
            old_claims = dict(self.reg.claims)
        dropped = list(plan.dropped)
        if plan.empty:
            if dropped:
                return fail("nothing to switch: " + "; ".join(d.reason for d in dropped), tuple(dropped))
            return SwitchReply(ok=True, message="nothing to switch", effective_tick=-1)

        # prepare: activate the incoming controllers on their hosts (computing, not owning)
        def expired() -> str:
            if time.monotonic() >= deadline:
                return f"timeout: the switch did not complete within {wall_s:g} s (wall clock)"
            if tick_deadline is not None and self.sim_tick() > tick_deadline:
                return f"timeout: the switch did not complete within {request.timeout_ticks} ticks (from tick {tick0} to {self._tick})"
            return ""

        futures: dict[Future[tuple[bool, str]], str] = {
            self._pool.submit(self._activate_on_host, name, deadline): name for name in plan.activate
        }
        activated: list[str] = []
        failures: dict[str, str] = {}
        timed_out = ""
        pending = set(futures)
        while pending:
            done, pending = wait_futures(pending, timeout=0.002)
            for f in done:
                ok, why = f.result()
                (activated.append(futures[f]) if ok else failures.__setitem__(futures[f], why))
            if pending and (timed_out := expired()):
                break
        for f in pending:  # abandoned: whatever they did is rolled back when they finish
            name = futures[f]
            failures[name] = "activation did not finish in time"
            with self._lock:
                self._abandoned.add(name)
            f.add_done_callback(lambda fut, n=name: self._jobs.put(("orphan", n)) if fut.result()[0] else None)
        if not timed_out:
            timed_out = expired()
        if timed_out or (failures and strict):
            self._rollback(activated)
            why = timed_out or "; ".join(failures.values())
            detail = "; ".join(f"{n}: {w}" for n, w in failures.items())
            return fail(
                f"{why}{' (' + detail + ')' if detail and timed_out else ''}; nothing changed (STRICT)" if strict or timed_out else why,
                tuple(dropped) + tuple(DroppedController(name=n, reason=w) for n, w in failures.items()),
            )
        claims = plan.claims
        if failures:  # BEST_EFFORT: the valid subset
            dropped += [DroppedController(name=n, reason=w) for n, w in failures.items()]
            claims = {i: o for i, o in claims.items() if o not in failures}
        incoming = [n for n in plan.incoming if n not in failures]

        # commit: one claim table at one tick boundary
        remaining = deadline - time.monotonic()
        try:
            committed = self.bus.query(self.keys.sim("set_claims"), SetClaimsRequest(claims=claims), ClaimsReply, timeout_s=max(remaining, 0.01))
        except QueryTimeout:
            # re-queue the old table behind ours: the simulator installs both at the same boundary, the old one wins
            self._pool.submit(self._requeue, old_claims)
            self._rollback(activated)
            return fail(f"timeout: the simulator did not reach a tick boundary within {wall_s:g} s; the previous claim table stays in force and nothing changed")
        if isinstance(committed, Error) or committed.effective_tick < 0:
            self._rollback(activated)
            message = committed.message if isinstance(committed, Error) else "the simulator stopped"
            return fail(f"the simulator refused the claim table: {message}; nothing changed")
        with self._lock:
            self.reg.claims = dict(committed.claims)
            self.reg.claims_tick = committed.effective_tick
            for name in incoming:
                self._abandoned.discard(name)

        # deactivate the outgoing controllers (they own nothing any more)
        notes = []
        outs = [self._pool.submit(self._deactivate_on_host, n, self.config.deactivate_timeout_s) for n in plan.deactivate]
        for name, f in zip(plan.deactivate, outs):
            ok, why = f.result()
            if not ok:
                notes.append(f"{name} lost its claims but did not deactivate: {why}")
        message = (
            f"switched at tick {committed.effective_tick}: activated {', '.join(incoming) or 'none'}; "
            f"deactivated {', '.join(plan.outgoing) or 'none'}"
        )
        if dropped:
            message += "; dropped " + "; ".join(f"{d.name} ({d.reason})" for d in dropped)
        if notes:
            message += "; " + "; ".join(notes)
        self._event(
            "switch", message, reason=reason, effective_tick=str(committed.effective_tick),
            activated=",".join(incoming), deactivated=",".join(plan.outgoing),
        )
        return SwitchReply(
            ok=True, message=message, effective_tick=committed.effective_tick, activated=tuple(incoming),
            deactivated=tuple(plan.outgoing), dropped=tuple(dropped),
        )

    def _activate_on_host(self, name: str, deadline: float) -> tuple[bool, str]:
        with self._lock:
            state = self.reg.controllers[name]
        reply = self._host_call(state.host, "activate", ActivateRequest(name=name), LifecycleReply, deadline - time.monotonic())
        if isinstance(reply, LifecycleReply) and reply.ok:
            return True, ""
        if isinstance(reply, Error) and reply.code == "invalid_state":
            # activated meanwhile by its host (start-up activation): check
            check = self._host_call(state.host, "list_controllers", Empty(), ListControllersReply, max(0.5, deadline - time.monotonic()))
            if isinstance(check, ListControllersReply):
                for c in check.controllers:
                    if c.name == name and c.state == "active":
                        with self._lock:
                            self.reg.update(c)
                        return True, ""
        why = reply.message if isinstance(reply, (Error, LifecycleReply)) else str(reply)
        code = f"{reply.code}: " if isinstance(reply, Error) else ""
        return False, f"host {state.host} did not activate '{name}': {code}{why}"

    def _deactivate_on_host(self, name: str, timeout_s: float) -> tuple[bool, str]:
        with self._lock:
            state = self.reg.controllers.get(name)
        if state is None or state.state != "active":
            return True, ""
        reply = self._host_call(state.host, "deactivate", DeactivateRequest(name=name), LifecycleReply, timeout_s)
        if isinstance(reply, LifecycleReply) and reply.ok:
            return True, ""
        return False, reply.message if isinstance(reply, (Error, LifecycleReply)) else str(reply)

    def _rollback(self, activated: list[str]) -> None:
        futures = [self._pool.submit(self._deactivate_on_host, n, self.config.deactivate_timeout_s) for n in activated]
        for name, f in zip(activated, futures):
            ok, why = f.result()
            if not ok:
                log.error("rollback: could not deactivate %s: %s", name, why)

    def _requeue(self, claims: dict[str, str]) -> None:
        try:
            reply = self.bus.query(self.keys.sim("set_claims"), SetClaimsRequest(claims=claims), ClaimsReply, timeout_s=MAX_SWITCH_S)
            if isinstance(reply, ClaimsReply):
                with self._lock:
                    self.reg.claims, self.reg.claims_tick = dict(reply.claims), reply.effective_tick
        except QueryTimeout:
            log.error("the simulator never installed the re-queued claim table")

    # ------------------------------------------------------------------ registry refresh (under _txn)
    def refresh_host(self, host: str) -> bool:
        """Rebuild the entries of ``host`` from its ``list`` reply."""
        try:
            reply = self.bus.query(self.keys.host(host, "list"), Empty(), HostListReply, timeout_s=self.config.host_timeout_s)
        except QueryTimeout:
            log.warning("host %s did not answer list", host)
            return False
        if not isinstance(reply, HostListReply):
            return False
        with self._lock:
            self.reg.hosts[host] = HostInfo(host, reply.robot, True, tuple(t.type for t in reply.types))
            self.reg.set_host_controllers(host, (r.controller for r in reply.controllers))
            failing = [r.controller.name for r in reply.controllers if r.controller.last_error and self.reg.claimed_by(r.controller.name)]
            orphans = [n for n in self._abandoned if n in self.reg.controllers and self.reg.controllers[n].state == "active" and not self.reg.claimed_by(n)]
        for name in orphans:
            self._jobs.put(("orphan", name))
        if failing:
            self._jobs.put(("fallback", (tuple(failing), "update error")))
        return True

    def refresh_sim(self) -> bool:
        """Rebuild the claim table and the interfaces from the simulator."""
        try:
            claims = self.bus.query(self.keys.sim("get_claims"), Empty(), ClaimsReply, timeout_s=self.config.host_timeout_s)
            interfaces = self.bus.query(self.keys.sim("list_interfaces"), Empty(), ListHardwareInterfacesReply, timeout_s=self.config.host_timeout_s)
        except QueryTimeout:
            log.warning("the simulator did not answer get_claims/list_interfaces")
            return False
        if not isinstance(claims, ClaimsReply) or not isinstance(interfaces, ListHardwareInterfacesReply):
            return False
        with self._lock:
            self.reg.claims, self.reg.claims_tick = dict(claims.claims), claims.effective_tick
            self.reg.command_interfaces = interfaces.command_interfaces
            self.reg.state_interfaces = interfaces.state_interfaces
            self._sim_known = True
        return True

    # ------------------------------------------------------------------ fallbacks (under _txn)
    def _fallbacks_of(self, name: str) -> tuple[str, ...]:
        with self._lock:
            state = self.reg.controllers.get(name)
        if state is not None and state.fallback_controllers:
            return state.fallback_controllers
        entry = self.controllers_config.controllers.get(name)
        return entry.fallback_controllers if entry is not None else ()

    def _ready(self, name: str, timeout_s: float) -> str:
        """Load and configure ``name`` if needed (fallbacks, spawn); '' when it is inactive or active."""
        with self._lock:
            state = self.reg.controllers.get(name)
        if state is None:
            entry = self.controllers_config.controllers.get(name)
            if entry is None:
                return f"'{name}' is neither loaded nor configured"
            with self._lock:
                alive = self.reg.hosts.get(entry.host, HostInfo(entry.host)).alive
            if not alive:
                return f"host {entry.host} of '{name}' is not alive"
            reply = self._host_call(entry.host, "load", LoadRequest(name=name, host=entry.host), LifecycleReply, timeout_s)
            if not isinstance(reply, LifecycleReply):
                return f"load failed: {getattr(reply, 'message', reply)}"
            state = reply.controller
        if state is not None and state.state == "unconfigured":
            reply = self._host_call(state.host, "configure", ConfigureRequest(name=name), LifecycleReply, timeout_s)
            if not isinstance(reply, LifecycleReply):
                return f"configure failed: {getattr(reply, 'message', reply)}"
        return ""

    def fallback(self, failed: tuple[str, ...], why: str) -> SwitchReply | None:
        """Switch from the ``failed`` controllers that still own interfaces to their fallbacks."""
        with self._lock:
            failed = tuple(n for n in failed if self.reg.claimed_by(n))
        if not failed:
            return None
        fallbacks: list[str] = []
        for name in failed:
            for fb in self._fallbacks_of(name):
                if fb not in fallbacks and fb not in failed:
                    fallbacks.append(fb)
        for fb in list(fallbacks):
            problem = self._ready(fb, self.config.fallback_timeout_s)
            if problem:
                log.warning("fallback %s unavailable: %s", fb, problem)
        with self._lock:
            fallbacks = [fb for fb in fallbacks if not self.reg.owns_all(fb)]
        request = SwitchRequest(activate=tuple(fallbacks), deactivate=failed, strictness="BEST_EFFORT", timeout_s=self.config.fallback_timeout_s)
        reply = self.switch(request, reason=f"fallback ({why})")
        if not reply.ok:
            log.error("fallback switch refused (%s): releasing %s", reply.message, ", ".join(failed))
            reply = self.switch(SwitchRequest(deactivate=failed, strictness="BEST_EFFORT", timeout_s=self.config.fallback_timeout_s), reason=f"release ({why})")
        if not reply.ok and not self._stop.is_set():  # retry while the failed controllers own interfaces
            timer = threading.Timer(1.0, lambda: self._jobs.put(("fallback", (failed, why))))
            timer.daemon = True
            timer.start()
        self._event(
            "fallback", f"{', '.join(failed)} failed ({why}): {reply.message}", failed=",".join(failed),
            activated=",".join(reply.activated), ok=str(reply.ok), effective_tick=str(reply.effective_tick),
        )
        return reply

    # ------------------------------------------------------------------ background threads
    def _liveliness_loop(self) -> None:
        while not self._stop.is_set():
            try:
                self._liveliness_events()
            except Exception:  # noqa: BLE001 - the watcher must live on
                log.exception("liveliness handling failed")

    def _liveliness_events(self) -> None:
        host_prefix = self.keys.alive("host") + "/"
        sim_key = self.keys.alive("sim")
        while not self._stop.is_set():
            ev = self._watch.next_event(0.1)
            if ev is None:
                continue
            key, alive, _ = ev
            if key == sim_key:
                self._sim_alive = alive
                if alive:
                    self._jobs.put(("refresh_sim", None))
                else:
                    self._event("sim_lost", "the simulator's liveliness token is gone")
                continue
            if not key.startswith(host_prefix):
                continue
            host = key[len(host_prefix):]
            if alive:
                self._queue_refresh(host)
                continue
            with self._lock:
                dead = self.reg.mark_host_dead(host)
                owning = tuple(n for n in dead if self.reg.claimed_by(n))
            self._event("host_lost", f"host {host} is gone: {', '.join(dead) or 'no controllers'} marked dead", host=host, dead=",".join(dead))
            if owning:
                self._jobs.put(("fallback", (owning, f"host {host} lost")))

    def _queue_refresh(self, host: str) -> None:
        with self._lock:
            if host in self._pending_refresh:
                return
            self._pending_refresh.add(host)
        self._jobs.put(("refresh_host", host))

    def _activity_loop(self) -> None:
        while not self._stop.is_set():
            got = self._activity.recv(0.1)
            if got is None:
                continue
            ev = got.message
            if ev.source in (SOURCE, "sim"):
                continue
            with self._lock:
                is_host = ev.source in self.reg.hosts
            if not is_host:
                continue
            if ev.kind == "controller_error":
                name = ev.details.get("controller", "")
                with self._lock:
                    if name in self.reg.controllers:
                        self.reg.controllers[name] = msgspec.structs.replace(self.reg.controllers[name], last_error=ev.details.get("error", ev.message)[:4000])
                    owns = bool(self.reg.claimed_by(name))
                if owns:
                    self._jobs.put(("fallback", ((name,), f"update error: {ev.details.get('error', '')}")))
            elif ev.kind == "controller_state":
                name, transition = ev.details.get("controller", ""), ev.details.get("transition", "")
                with self._lock:
                    expected = self._expected[(name, transition)] > 0
                    if expected:
                        self._expected[(name, transition)] -= 1
                if not expected:
                    self._queue_refresh(ev.source)

    def _worker_loop(self) -> None:
        while not self._stop.is_set():
            try:
                kind, arg = self._jobs.get(timeout=0.1)
            except queue.Empty:
                continue
            if not self._acquire(120.0):
                self._jobs.put((kind, arg))
                continue
            try:
                if kind == "refresh_host":
                    with self._lock:
                        self._pending_refresh.discard(arg)
                    if self.refresh_host(arg):
                        self._event("host_joined", f"host {arg}: registry rebuilt from its list", host=arg)
                elif kind == "refresh_sim":
                    if self.refresh_sim():
                        self._event("sim_joined", "claim table and interfaces read from the simulator")
                elif kind == "fallback":
                    names, why = arg
                    self.fallback(names, why)
                elif kind == "orphan":
                    with self._lock:
                        state = self.reg.controllers.get(arg)
                        orphan = arg in self._abandoned and state is not None and state.state == "active" and not self.reg.claimed_by(arg)
                        self._abandoned.discard(arg)
                    if orphan:
                        ok, why = self._deactivate_on_host(arg, self.config.host_timeout_s)
                        self._event("rollback", f"deactivated '{arg}', activated after its switch had failed" if ok else f"could not deactivate '{arg}': {why}", controller=arg)
            except Exception:  # noqa: BLE001 - the worker must live on
                log.exception("job %s failed", kind)
            finally:
                self._txn.release()

    def spawn_list(self) -> tuple[str, ...]:
        """The start-up list."""
        if self.config.spawn is not None:
            return self.config.spawn
        return self.controllers_config.initially_active()

    def _spawn_loop(self) -> None:
        names = self.spawn_list()
        deadline = time.monotonic() + self.config.spawn_wait_s
        try:
            if not names:
                return
            hosts = {self.controllers_config.controllers[n].host for n in names if n in self.controllers_config.controllers}
            while not self._stop.is_set():
                with self._lock:
                    ready = self._sim_known and all(self.reg.hosts.get(h, HostInfo(h)).alive for h in hosts) and not self._pending_refresh
                if ready or time.monotonic() > deadline:
                    break
                time.sleep(0.05)
            for attempt in range(3):
                if self._stop.is_set() or not self._acquire(120.0):
                    return
                try:
                    reply = self._spawn(names)
                finally:
                    self._txn.release()
                if reply is None or reply.ok:
                    return
                time.sleep(1.0)
        finally:
            self.spawned.set()

    def _spawn(self, names: tuple[str, ...]) -> SwitchReply | None:
        for name in names:
            problem = self._ready(name, self.config.host_timeout_s)
            if problem:
                log.error("spawn %s: %s", name, problem)
        with self._lock:
            todo = []
            for name in names:
                c = self.reg.controllers.get(name)
                if c is None or self.reg.owns_all(name):
                    continue
                holders = {self.reg.claims[i] for i in c.required_command_interfaces if i in self.reg.claims} - {name}
                if holders:
                    log.info("spawn: leaving %s: its interfaces are held by %s", name, ", ".join(sorted(holders)))
                    continue
                todo.append(name)
        if not todo:
            self._event("spawn", "start-up list: nothing to activate (already active, or interfaces held)")
            return None
        reply = self.switch(SwitchRequest(activate=tuple(todo), strictness="STRICT", timeout_s=self.config.spawn_timeout_s), reason="spawn")
        self._event("spawn", f"start-up list {', '.join(todo)}: {reply.message}", ok=str(reply.ok))
        return reply

    # ------------------------------------------------------------------ lifecycle
    def run(self, stop: threading.Event) -> None:
        """Serve until ``stop`` is set."""
        log.info("supervisor on prefix %s (spawn: %s)", self.bus.prefix, ", ".join(self.spawn_list()) or "none")
        while not stop.wait(0.2):
            self.sim_tick()

    def close(self) -> None:
        """Stop the threads and queryables."""
        self._stop.set()
        for q in self._queryables:
            q.close()
        for t in self._threads:
            t.join(timeout=2.0)
        self._pool.shutdown(wait=False, cancel_futures=True)


# ---------------------------------------------------------------------- CLI


def _make_cli() -> Any:
    import typer

    from mobman.runtime.host import import_plugin
    from mobman.runtime.service import (
        BusOptions,
        setup_logging,
        stop_event_on_signals,
        with_bus_options,
    )

    @with_bus_options
    def main(
        config: Path = typer.Option(DEFAULT_PATH, "--config", help="controllers.yaml (fallbacks, hosts, active: true = start-up list)."),
        stack: Optional[Path] = typer.Option(None, "--stack", help="Stack file whose 'supervisor' section sets the start-up list and timeouts."),
        spawn: Optional[list[str]] = typer.Option(None, "--spawn", help="Controller to activate at start (repeatable; overrides the config)."),
        no_spawn: bool = typer.Option(False, "--no-spawn", help="Activate nothing at start (pure registry rebuild)."),
        plugin: Optional[list[str]] = typer.Option(None, "--plugin", help="Module or .py file registering controller types (repeatable)."),
        *, bus_options: BusOptions,
        log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
    ) -> None:
        """Run the supervisor (controller manager): registry, switch transactions, fallbacks."""
        setup_logging(SOURCE, log_level)
        try:
            for spec in plugin or ():
                import_plugin(spec)
            controllers = load_controllers_config(config)
            overrides: dict[str, Any] = {}
            if no_spawn:
                overrides["spawn"] = []
            elif spawn:
                overrides["spawn"] = list(spawn)
            cfg = load_supervisor_config(stack, overrides)
            if cfg.spawn is not None:
                cfg = SupervisorConfig(**{**cfg.__dict__, "spawn": tuple(cfg.spawn)})
                for name in cfg.spawn:
                    if name not in controllers.controllers:
                        raise ConfigError("supervisor.spawn", "configured controllers: " + ", ".join(sorted(controllers.controllers)), name)
            bus_cfg = bus_options.config()
        except MobmanError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        stop = stop_event_on_signals()
        with Bus(bus_cfg) as bus:
            service = SupervisorService(cfg, bus, controllers)
            try:
                service.run(stop)
            finally:
                service.close()

    app = typer.Typer(add_completion=False, help="The supervisor: controller manager of the stack.")
    app.command()(main)
    return app


cli_app = _make_cli()

__all__ = ["SupervisorService", "SupervisorConfig", "load_supervisor_config", "VERBS", "cli_app", "MAX_SWITCH_S"]
