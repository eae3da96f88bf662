"""The supervisor: the controller manager of the stack (ros2_control's controller_manager over Zenoh).

It keeps a registry (:mod:`services.supervisor.registry`) of the controller hosts (liveliness
``<prefix>/alive/host/<host>``, ``list`` queries), their controllers and the simulator's claim
table and interfaces (``get_claims``, ``list_interfaces``), and answers queries under
``Keys.supervisor(verb)`` (see ``services/supervisor/README.md`` for the table). It is a
component (:mod:`mobman.runtime.component`) made of:

* :mod:`~services.supervisor.queries` — the query handlers (reads on the dispatch's worker,
  changes on its pool);
* :mod:`~services.supervisor.switch` — the switch transaction (validate → prepare → commit at one
  tick boundary → deactivate);
* :mod:`~services.supervisor.fallbacks` — fallbacks, liveliness and host events, registry rebuild;
* :mod:`~services.supervisor.context` — the shared state, host calls and activity events;
* this module — the component: its loop (clock, liveliness and activity events, the start-up
  list), the job thread running the background changes one at a time, and the CLI.

**Restart**: on start it rebuilds the registry from the hosts' ``list`` replies and the simulator's
``get_claims``; it changes nothing that runs. The start-up list (``spawn``) then loads, configures
and activates the listed controllers whose interfaces nobody holds, like ros2_control's spawner.

**Activity**: an :class:`ActivityEvent` (with every controller's state) on
``<prefix>/activity/supervisor`` on every change; the last one is answered by the queryable
``<prefix>/supervisor/activity_latest`` for late joiners (ros2's latched topic).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mobman.bus import Bus
from mobman.control.config import DEFAULT_PATH, ControllersConfig, load_controllers_config
from mobman.errors import ConfigError
from mobman.msgs import ActivityEvent, SwitchReply, SwitchRequest
from mobman.runtime.component import ComponentBase, Query, run_component
from mobman.runtime.service import BusOptions, with_bus_options
from services.supervisor import fallbacks, queries
from services.supervisor.config import (
    MAX_SWITCH_S,
    SOURCE,
    SupervisorConfig,
    load_supervisor_config,
)
from services.supervisor.context import SupervisorContext
from services.supervisor.queries import VERBS
from services.supervisor.registry import HostInfo
from services.supervisor.switch import deactivate_on_host, switch

log = logging.getLogger("mobman.supervisor")

#: Longest wait of the loop for a liveliness change before it looks at the other inputs [s].
LOOP_S = 0.01
#: Attempts of the start-up switch, 1 s apart.
SPAWN_ATTEMPTS = 3


class SupervisorService(ComponentBase):
    """The controller manager (a component: queries, loop, close).

    Args:
        config: Supervisor settings.
        bus: An open bus (not closed by the service).
        controllers: The controllers configuration (fallbacks, hosts of unloaded controllers, spawn list).
    """

    name = SOURCE

    def __init__(self, config: SupervisorConfig, bus: Bus, controllers: ControllersConfig) -> None:
        self.config = config
        self.bus = bus
        self.ctx = ctx = SupervisorContext(config, bus, controllers)
        self.keys = ctx.keys
        self.spawned = threading.Event()
        self._spawn_names = self.spawn_list()
        self._spawn_deadline = time.monotonic() + config.spawn_wait_s
        self._spawn_queued = False
        if not self._spawn_names:
            self.spawned.set()
        self._activity = bus.subscriber(ctx.keys.activity("*"), ActivityEvent, mode="queue")
        self._watch = bus.liveliness_watcher(ctx.keys.alive("**"))
        self.open_queries(bus, ctx.keys.supervisor)
        self._jobs_thread = threading.Thread(
            target=self._jobs_loop, name="supervisor-jobs", daemon=True
        )
        self._jobs_thread.start()
        self._token = bus.liveliness_token(ctx.keys.alive(SOURCE))

    def queries(self) -> Sequence[Query[Any]]:
        """The supervisor's verbs (:mod:`services.supervisor.queries`)."""
        return queries.queries(self.ctx)

    def sim_tick(self) -> int:
        """The simulator's current tick (asked of it), -1 if unknown."""
        return self.ctx.sim_tick()

    def spawn_list(self) -> tuple[str, ...]:
        """The start-up list."""
        if self.config.spawn is not None:
            return self.config.spawn
        return self.ctx.controllers_config.initially_active()

    # ------------------------------------------------------------------ the loop
    def run(self, stop: threading.Event) -> None:
        """Handle the liveliness and host events and the start-up list until ``stop`` is set."""
        ctx = self.ctx
        log.info(
            "supervisor on prefix %s (spawn: %s)",
            self.bus.prefix,
            ", ".join(self._spawn_names) or "none",
        )
        while not stop.is_set() and not ctx.stop.is_set():
            ev = self._watch.next_event(LOOP_S)  # wakes at once on a liveliness change
            while ev is not None:
                self._guarded(fallbacks.on_liveliness, ev[0], ev[1])
                ev = self._watch.next_event(0)
            while (got := self._activity.poll()) is not None:
                if got.message.tick >= 0:
                    ctx.tick = (
                        got.message.tick
                    )  # the newest tick known between two sim_tick() questions
                self._guarded(fallbacks.on_activity, got.message)
            if not self._spawn_queued and self._spawn_names:
                self._check_spawn()

    def _guarded(self, handler: Callable[..., None], *args: Any) -> None:
        try:
            handler(self.ctx, *args)
        except Exception:
            log.exception("%s failed", handler.__name__)

    def _check_spawn(self) -> None:
        """Queue the start-up switch once the simulator and the listed controllers' hosts are known (or ``spawn_wait_s`` has passed)."""
        ctx = self.ctx
        configured = ctx.controllers_config.controllers
        hosts = {configured[n].host for n in self._spawn_names if n in configured}
        with ctx.lock:
            ready = (
                ctx.sim_known
                and all(ctx.reg.hosts.get(h, HostInfo(h)).alive for h in hosts)
                and not ctx.pending_refresh
            )
        if ready or time.monotonic() > self._spawn_deadline:
            self._spawn_queued = True
            ctx.jobs.put(("spawn", 0))

    # ------------------------------------------------------------------ background changes (one at a time)
    def _jobs_loop(self) -> None:
        ctx = self.ctx
        while not ctx.stop.is_set():
            try:
                kind, arg = ctx.jobs.get(timeout=0.1)
            except queue.Empty:
                continue
            if not ctx.acquire(120.0):
                ctx.jobs.put((kind, arg))
                continue
            try:
                self._job(kind, arg)
            except Exception:
                log.exception("job %s failed", kind)
            finally:
                ctx.txn.release()

    def _job(self, kind: str, arg: Any) -> None:
        """Run one background change (the caller holds the transaction lock)."""
        ctx = self.ctx
        if kind == "refresh_host":
            with ctx.lock:
                ctx.pending_refresh.discard(arg)
            if fallbacks.refresh_host(ctx, arg):
                ctx.event("host_joined", f"host {arg}: registry rebuilt from its list", host=arg)
        elif kind == "refresh_sim":
            if fallbacks.refresh_sim(ctx):
                ctx.event("sim_joined", "claim table and interfaces read from the simulator")
        elif kind == "fallback":
            names, why = arg
            fallbacks.fallback(ctx, names, why)
        elif kind == "orphan":
            with ctx.lock:
                state = ctx.reg.controllers.get(arg)
                orphan = (
                    arg in ctx.abandoned
                    and state is not None
                    and state.state == "active"
                    and not ctx.reg.claimed_by(arg)
                )
                ctx.abandoned.discard(arg)
            if orphan:
                ok, why = deactivate_on_host(ctx, arg, ctx.config.host_timeout_s)
                ctx.event(
                    "rollback",
                    f"deactivated '{arg}', activated after its switch had failed"
                    if ok
                    else f"could not deactivate '{arg}': {why}",
                    controller=arg,
                )
        elif kind == "spawn":
            try:
                reply = self._spawn(self._spawn_names)
            except BaseException:
                self.spawned.set()
                raise
            if (
                reply is not None
                and not reply.ok
                and arg + 1 < SPAWN_ATTEMPTS
                and not ctx.stop.is_set()
            ):
                timer = threading.Timer(1.0, lambda: ctx.jobs.put(("spawn", arg + 1)))
                timer.daemon = True
                timer.start()
            else:
                self.spawned.set()

    def _spawn(self, names: tuple[str, ...]) -> SwitchReply | None:
        ctx = self.ctx
        for name in names:
            problem = fallbacks.ready(ctx, name, ctx.config.host_timeout_s)
            if problem:
                log.error("spawn %s: %s", name, problem)
        with ctx.lock:
            todo = []
            for name in names:
                c = ctx.reg.controllers.get(name)
                if c is None or ctx.reg.owns_all(name):
                    continue
                holders = {
                    ctx.reg.claims[i] for i in c.required_command_interfaces if i in ctx.reg.claims
                } - {name}
                if holders:
                    log.info(
                        "spawn: leaving %s: its interfaces are held by %s",
                        name,
                        ", ".join(sorted(holders)),
                    )
                    continue
                todo.append(name)
        if not todo:
            ctx.event(
                "spawn", "start-up list: nothing to activate (already active, or interfaces held)"
            )
            return None
        reply = switch(
            ctx,
            SwitchRequest(
                activate=tuple(todo), strictness="STRICT", timeout_s=ctx.config.spawn_timeout_s
            ),
            reason="spawn",
        )
        ctx.event("spawn", f"start-up list {', '.join(todo)}: {reply.message}", ok=str(reply.ok))
        return reply

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Stop the loop, the queries and the job thread."""
        self.ctx.stop.set()
        super().close()
        self._jobs_thread.join(timeout=2.0)
        self.ctx.close()
        self.spawned.set()


# ---------------------------------------------------------------------- CLI


def _make_cli() -> Any:
    import typer

    from mobman.runtime.host import import_plugin

    @with_bus_options
    def main(
        config: Path = typer.Option(
            DEFAULT_PATH,
            "--config",
            help="controllers.yaml (fallbacks, hosts, active: true = start-up list).",
        ),
        stack: Path | None = typer.Option(
            None,
            "--stack",
            help="Stack file whose 'supervisor' section sets the start-up list and timeouts.",
        ),
        spawn: list[str] | None = typer.Option(
            None,
            "--spawn",
            help="Controller to activate at start (repeatable; overrides the config).",
        ),
        no_spawn: bool = typer.Option(
            False, "--no-spawn", help="Activate nothing at start (pure registry rebuild)."
        ),
        plugin: list[str] | None = typer.Option(
            None, "--plugin", help="Module or .py file registering controller types (repeatable)."
        ),
        *,
        bus_options: BusOptions,
        log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
    ) -> None:
        """Run the supervisor (controller manager): registry, switch transactions, fallbacks."""

        def prepare() -> tuple[Any, Callable[[Bus], SupervisorService]]:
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
                        raise ConfigError(
                            "supervisor.spawn",
                            "configured controllers: " + ", ".join(sorted(controllers.controllers)),
                            name,
                        )
            return bus_options.config(), lambda bus: SupervisorService(cfg, bus, controllers)

        run_component(SOURCE, prepare, log_level=log_level)

    app = typer.Typer(add_completion=False, help="The supervisor: controller manager of the stack.")
    app.command()(main)
    return app


cli_app = _make_cli()

__all__ = [
    "SupervisorService",
    "SupervisorConfig",
    "load_supervisor_config",
    "VERBS",
    "cli_app",
    "MAX_SWITCH_S",
]
