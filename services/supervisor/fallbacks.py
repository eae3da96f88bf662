"""Fallbacks, liveliness and host events, and the registry rebuild.

**Fallbacks**: when an owning controller reports an update error (host ``controller_error``
event) or its host's liveliness token disappears (its controllers are marked ``dead`` at once),
the supervisor switches, through the same commit, from it to its ``fallback_controllers``
(BEST_EFFORT; if even that is refused, it releases the failed controller's interfaces so they get
the safe command and the lockstep simulator stops waiting for them), retried every second while
the failed controllers still own interfaces.

**Rebuild**: a host joining (again) is re-read from its ``list`` reply, the simulator from its
``get_claims`` and ``list_interfaces``; nothing that runs is changed.

The event handlers (:func:`on_liveliness`, :func:`on_activity`) run in the supervisor's loop and
never block: they update the registry, publish events and queue jobs; the rebuilds and the
fallbacks run as jobs under the transaction lock.
"""

from __future__ import annotations

import logging
import threading

import msgspec

from mobman.errors import QueryTimeout
from mobman.msgs import (
    ActivityEvent,
    ClaimsReply,
    ConfigureRequest,
    Empty,
    HostListReply,
    LifecycleReply,
    ListHardwareInterfacesReply,
    LoadRequest,
    SwitchReply,
    SwitchRequest,
)
from services.supervisor.config import SOURCE
from services.supervisor.context import SupervisorContext
from services.supervisor.registry import HostInfo
from services.supervisor.switch import switch

log = logging.getLogger("mobman.supervisor")


# ---------------------------------------------------------------------- registry rebuild (under txn)
def refresh_host(ctx: SupervisorContext, host: str) -> bool:
    """Rebuild the entries of ``host`` from its ``list`` reply."""
    try:
        reply = ctx.bus.query(
            ctx.keys.host(host, "list"), Empty(), HostListReply, timeout_s=ctx.config.host_timeout_s
        )
    except QueryTimeout:
        log.warning("host %s did not answer list", host)
        return False
    if not isinstance(reply, HostListReply):
        return False
    with ctx.lock:
        ctx.reg.hosts[host] = HostInfo(host, reply.robot, True, tuple(t.type for t in reply.types))
        ctx.reg.set_host_controllers(host, (r.controller for r in reply.controllers))
        failing = [
            r.controller.name
            for r in reply.controllers
            if r.controller.last_error and ctx.reg.claimed_by(r.controller.name)
        ]
        orphans = [
            n
            for n in ctx.abandoned
            if n in ctx.reg.controllers
            and ctx.reg.controllers[n].state == "active"
            and not ctx.reg.claimed_by(n)
        ]
    for name in orphans:
        ctx.jobs.put(("orphan", name))
    if failing:
        ctx.jobs.put(("fallback", (tuple(failing), "update error")))
    return True


def refresh_sim(ctx: SupervisorContext) -> bool:
    """Rebuild the claim table and the interfaces from the simulator."""
    try:
        claims = ctx.bus.query(
            ctx.keys.sim("get_claims"), Empty(), ClaimsReply, timeout_s=ctx.config.host_timeout_s
        )
        interfaces = ctx.bus.query(
            ctx.keys.sim("list_interfaces"),
            Empty(),
            ListHardwareInterfacesReply,
            timeout_s=ctx.config.host_timeout_s,
        )
    except QueryTimeout:
        log.warning("the simulator did not answer get_claims/list_interfaces")
        return False
    if not isinstance(claims, ClaimsReply) or not isinstance(
        interfaces, ListHardwareInterfacesReply
    ):
        return False
    with ctx.lock:
        ctx.reg.claims, ctx.reg.claims_tick = dict(claims.claims), claims.effective_tick
        ctx.reg.command_interfaces = interfaces.command_interfaces
        ctx.reg.state_interfaces = interfaces.state_interfaces
        ctx.sim_known = True
    return True


# ---------------------------------------------------------------------- fallbacks (under txn)
def fallbacks_of(ctx: SupervisorContext, name: str) -> tuple[str, ...]:
    """The controllers to fall back to when ``name`` fails: its registered ones, else the config's."""
    with ctx.lock:
        state = ctx.reg.controllers.get(name)
    if state is not None and state.fallback_controllers:
        return state.fallback_controllers
    entry = ctx.controllers_config.controllers.get(name)
    return entry.fallback_controllers if entry is not None else ()


def ready(ctx: SupervisorContext, name: str, timeout_s: float) -> str:
    """Load and configure ``name`` if needed (fallbacks, spawn); '' when it is inactive or active."""
    with ctx.lock:
        state = ctx.reg.controllers.get(name)
    if state is None:
        entry = ctx.controllers_config.controllers.get(name)
        if entry is None:
            return f"'{name}' is neither loaded nor configured"
        with ctx.lock:
            alive = ctx.reg.hosts.get(entry.host, HostInfo(entry.host)).alive
        if not alive:
            return f"host {entry.host} of '{name}' is not alive"
        reply = ctx.host_call(
            entry.host, "load", LoadRequest(name=name, host=entry.host), LifecycleReply, timeout_s
        )
        if not isinstance(reply, LifecycleReply):
            return f"load failed: {getattr(reply, 'message', reply)}"
        state = reply.controller
    if state is not None and state.state == "unconfigured":
        reply = ctx.host_call(
            state.host, "configure", ConfigureRequest(name=name), LifecycleReply, timeout_s
        )
        if not isinstance(reply, LifecycleReply):
            return f"configure failed: {getattr(reply, 'message', reply)}"
    return ""


def fallback(ctx: SupervisorContext, failed: tuple[str, ...], why: str) -> SwitchReply | None:
    """Switch from the ``failed`` controllers that still own interfaces to their fallbacks."""
    with ctx.lock:
        failed = tuple(n for n in failed if ctx.reg.claimed_by(n))
    if not failed:
        return None
    fallbacks: list[str] = []
    for name in failed:
        for fb in fallbacks_of(ctx, name):
            if fb not in fallbacks and fb not in failed:
                fallbacks.append(fb)
    for fb in list(fallbacks):
        problem = ready(ctx, fb, ctx.config.fallback_timeout_s)
        if problem:
            log.warning("fallback %s unavailable: %s", fb, problem)
    with ctx.lock:
        fallbacks = [fb for fb in fallbacks if not ctx.reg.owns_all(fb)]
    request = SwitchRequest(
        activate=tuple(fallbacks),
        deactivate=failed,
        strictness="BEST_EFFORT",
        timeout_s=ctx.config.fallback_timeout_s,
    )
    reply = switch(ctx, request, reason=f"fallback ({why})")
    if not reply.ok:
        log.error("fallback switch refused (%s): releasing %s", reply.message, ", ".join(failed))
        reply = switch(
            ctx,
            SwitchRequest(
                deactivate=failed, strictness="BEST_EFFORT", timeout_s=ctx.config.fallback_timeout_s
            ),
            reason=f"release ({why})",
        )
    if not reply.ok and not ctx.stop.is_set():  # retry while the failed controllers own interfaces
        timer = threading.Timer(1.0, lambda: ctx.jobs.put(("fallback", (failed, why))))
        timer.daemon = True
        timer.start()
    ctx.event(
        "fallback",
        f"{', '.join(failed)} failed ({why}): {reply.message}",
        failed=",".join(failed),
        activated=",".join(reply.activated),
        ok=str(reply.ok),
        effective_tick=str(reply.effective_tick),
    )
    return reply


# ---------------------------------------------------------------------- events (the loop; never block)
def on_liveliness(ctx: SupervisorContext, key: str, alive: bool) -> None:
    """A liveliness token came or went.

    The simulator (rebuild its claims, or report it lost) or a host (rebuild its entries, or mark
    its controllers dead and fall back from those owning).
    """
    if key == ctx.keys.alive("sim"):
        ctx.sim_alive = alive
        if alive:
            ctx.jobs.put(("refresh_sim", None))
        else:
            ctx.event("sim_lost", "the simulator's liveliness token is gone")
        return
    host_prefix = ctx.keys.alive("host") + "/"
    if not key.startswith(host_prefix):
        return
    host = key[len(host_prefix) :]
    if alive:
        ctx.queue_refresh(host)
        return
    with ctx.lock:
        dead = ctx.reg.mark_host_dead(host)
        owning = tuple(n for n in dead if ctx.reg.claimed_by(n))
    ctx.event(
        "host_lost",
        f"host {host} is gone: {', '.join(dead) or 'no controllers'} marked dead",
        host=host,
        dead=",".join(dead),
    )
    if owning:
        ctx.jobs.put(("fallback", (owning, f"host {host} lost")))


def on_activity(ctx: SupervisorContext, ev: ActivityEvent) -> None:
    """A host's event: an update error of an owning controller → its fallback.

    A lifecycle change the supervisor did not ask for → rebuild that host's entries.
    """
    if ev.source in (SOURCE, "sim"):
        return
    with ctx.lock:
        is_host = ev.source in ctx.reg.hosts
    if not is_host:
        return
    if ev.kind == "controller_error":
        name = ev.details.get("controller", "")
        with ctx.lock:
            if name in ctx.reg.controllers:
                ctx.reg.controllers[name] = msgspec.structs.replace(
                    ctx.reg.controllers[name], last_error=ev.details.get("error", ev.message)[:4000]
                )
            owns = bool(ctx.reg.claimed_by(name))
        if owns:
            ctx.jobs.put(("fallback", ((name,), f"update error: {ev.details.get('error', '')}")))
    elif ev.kind == "controller_state":
        name, transition = ev.details.get("controller", ""), ev.details.get("transition", "")
        with ctx.lock:
            expected = ctx.expected[(name, transition)] > 0
            if expected:
                ctx.expected[(name, transition)] -= 1
        if not expected:
            ctx.queue_refresh(ev.source)


__all__ = [
    "refresh_host",
    "refresh_sim",
    "fallbacks_of",
    "ready",
    "fallback",
    "on_liveliness",
    "on_activity",
]
