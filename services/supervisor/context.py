"""What every part of the supervisor shares.

The registry and its locks, the simulator's tick, the activity events, the calls to the hosts, and
the job queue of the changes made in the background (registry rebuilds, fallbacks, rollbacks, the
start-up list).

Locks: ``lock`` guards the registry data (held briefly, never across a query); ``txn`` lets one
change (a switch, a lifecycle request, a rebuild, a fallback) run at a time.
"""

from __future__ import annotations

import collections
import logging
import queue
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from mobman.bus import Bus, Keys
from mobman.control.config import ControllersConfig
from mobman.errors import MobmanError, QueryTimeout
from mobman.msgs import (
    ActivityEvent,
    ControllerState,
    Empty,
    Error,
    LifecycleReply,
    Message,
    SimStats,
)
from mobman.runtime.component import ErrorCode, error
from services.supervisor.config import SOURCE, SupervisorConfig
from services.supervisor.registry import HostInfo, Registry

log = logging.getLogger("mobman.supervisor")

#: Host verbs that change a controller (each is answered by a ``controller_state`` event).
CHANGING_VERBS = (
    "load",
    "configure",
    "activate",
    "deactivate",
    "cleanup",
    "unload",
    "set_parameters",
)


class SupervisorContext:
    """The supervisor's shared state.

    Args:
        config: Supervisor settings.
        bus: An open bus (not closed here).
        controllers: The controllers configuration (fallbacks, hosts of unloaded controllers, spawn list).
    """

    def __init__(self, config: SupervisorConfig, bus: Bus, controllers: ControllersConfig) -> None:
        self.config = config
        self.bus = bus
        self.keys = Keys(bus.prefix)
        self.controllers_config = controllers
        self.reg = Registry()
        self.lock = threading.RLock()  # registry data
        self.txn = threading.Lock()  # one change (switch, lifecycle, refresh, fallback) at a time
        self.pool = ThreadPoolExecutor(max_workers=8, thread_name_prefix="supervisor-call")
        #: (kind, argument) of the changes the job thread runs under ``txn``.
        self.jobs: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self.pending_refresh: set[str] = set()
        #: (controller, transition) the supervisor asked for: their events need no rebuild.
        self.expected: collections.Counter[tuple[str, str]] = collections.Counter()
        #: Controllers whose activation a failed switch gave up on (rolled back when they finish).
        self.abandoned: set[str] = set()
        self.sim_alive = False
        self.sim_known = False
        self.tick = -1
        self.paused = False
        self.seq = 0
        self.last_event: ActivityEvent | None = None
        self.stop = threading.Event()
        self._events = bus.publisher(self.keys.activity(SOURCE), ActivityEvent, express=False)

    def sim_tick(self) -> int:
        """The simulator's current tick, asked of it (``sim/stats``).

        The last one known (-1 at first) if it does not answer within 0.5 s.

        Asked when needed (a switch's start and its ``timeout_ticks``) rather than followed on
        the 1 kHz clock topic: that subscription woke the supervisor's Zenoh receive threads every
        tick (measured 40–75 µs of CPU per simulated tick). Between two questions ``tick`` follows
        the stamps of the activity events the supervisor receives.
        """
        asked = self.ask_tick()
        return self.tick if asked is None else asked

    def ask_tick(self) -> int | None:
        """The simulator's current tick if it answers ``sim/stats`` within 0.5 s, else None."""
        if not self.sim_alive:
            return None
        try:
            stats = self.bus.call(self.keys.sim("stats"), Empty(), SimStats, timeout_s=0.5)
        except MobmanError:
            return None
        self.tick, self.paused = stats.tick, stats.paused
        return self.tick

    def acquire(self, timeout_s: float = 60.0) -> bool:
        """Take the transaction lock (False after ``timeout_s``)."""
        return self.txn.acquire(timeout=timeout_s)

    def event(self, kind: str, message: str, **details: str) -> ActivityEvent:
        """Publish an ActivityEvent carrying every controller's state, and keep it as the latest.

        Stamped with the newest tick known (never a query: an event must not wait for a simulator
        that is itself waiting, e.g. in lockstep for a dead owner).
        """
        with self.lock:
            event = ActivityEvent(
                seq=self.seq,
                source=SOURCE,
                kind=kind,
                message=message[:4000],
                tick=max(self.tick, -1),
                controllers=self.reg.views(),
                details={k: str(v)[:4000] for k, v in details.items()},
            )
            self.seq += 1
            self.last_event = event
        self._events.put(event)
        log.info("%s: %s", kind, message)
        return event

    def host_call(
        self, host: str, verb: str, request: Message, reply_type: type, timeout_s: float
    ) -> Message:
        """Query ``<prefix>/host/<host>/<verb>``; a timeout is an Error ``timeout``.

        A lifecycle reply updates the registry; a change asked for here is expected (its event needs
        no rebuild).
        """
        name = getattr(request, "name", "")
        if verb in CHANGING_VERBS:
            with self.lock:
                self.expected[(name, verb)] += 1
        try:
            reply = self.bus.query(
                self.keys.host(host, verb), request, reply_type, timeout_s=max(timeout_s, 0.01)
            )
        except QueryTimeout:
            with self.lock:  # it may still happen: its event must then trigger a refresh
                if self.expected[(name, verb)] > 0:
                    self.expected[(name, verb)] -= 1
                if verb == "activate":
                    self.abandoned.add(name)
            return error(
                ErrorCode.TIMEOUT,
                f"host {host} did not answer {verb} '{name}' within {timeout_s:.3g} s",
                "is the host alive and its loop running? (the switch changed nothing)",
            )
        if isinstance(reply, Error):
            with self.lock:
                if self.expected[(name, verb)] > 0:
                    self.expected[(name, verb)] -= 1
        elif isinstance(reply, LifecycleReply) and reply.controller is not None:
            with self.lock:
                self.reg.update(reply.controller)
        return reply

    def unknown(self, name: str) -> Error:
        """The Error for a controller name the registry does not know."""
        with self.lock:
            loaded = self.reg.known_names()
        configured = (
            ", ".join(
                sorted(
                    n for n in self.controllers_config.controllers if n not in self.reg.controllers
                )
            )
            or "none"
        )
        return error(
            ErrorCode.UNKNOWN_CONTROLLER,
            f"unknown controller '{name}' (loaded: {loaded}; configured, not loaded: {configured})",
            "use one of the loaded names, or load a configured one first",
        )

    def host_of(self, name: str) -> tuple[ControllerState | None, Error | None]:
        """A controller's state if its host is alive, else the Error saying why not."""
        with self.lock:
            state = self.reg.controllers.get(name)
            alive = state is not None and self.reg.hosts.get(state.host, HostInfo(state.host)).alive
        if state is None:
            return None, self.unknown(name)
        if state.state == "dead" or not alive:
            return None, error(
                ErrorCode.DEAD,
                f"controller '{name}' is dead: host {state.host} is gone",
                f"restart host {state.host}",
            )
        return state, None

    def queue_refresh(self, host: str) -> None:
        """Queue one rebuild of ``host``'s entries (at most one waiting per host)."""
        with self.lock:
            if host in self.pending_refresh:
                return
            self.pending_refresh.add(host)
        self.jobs.put(("refresh_host", host))

    def close(self) -> None:
        """Stop the background work (queued host calls are cancelled)."""
        self.stop.set()
        self.pool.shutdown(wait=False, cancel_futures=True)


__all__ = ["SupervisorContext", "CHANGING_VERBS"]
