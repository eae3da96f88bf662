"""The supervisor's queries under ``Keys.supervisor(verb)`` (see ``services/supervisor/README.md``).

Each handler takes the shared :class:`~services.supervisor.context.SupervisorContext` and the
request; :func:`queries` binds them into the component's :class:`~mobman.runtime.component.Query`
list. The reads answer at once on the dispatch's worker; the changes (``load`` … ``switch``)
take the transaction lock and call the hosts and the simulator, so they are declared
``blocks=True`` and run on the dispatch's pool. Refusals are Error replies with an
:class:`~mobman.runtime.component.ErrorCode`; a refused switch is a ``SwitchReply`` with
``ok=false``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import msgspec

from mobman.msgs import (
    CleanupRequest,
    ConfigureRequest,
    ControllerState,
    ControllerTypeInfo,
    Empty,
    Error,
    LifecycleReply,
    ListControllersReply,
    ListControllerTypesReply,
    ListHardwareInterfacesReply,
    LoadRequest,
    Message,
    NameRequest,
    SetParametersRequest,
    SwitchReply,
    SwitchRequest,
    UnloadRequest,
)
from mobman.runtime.component import ErrorCode, Query, error
from services.supervisor import switch as transaction
from services.supervisor.config import MAX_SWITCH_S
from services.supervisor.context import SupervisorContext


def list_controllers(ctx: SupervisorContext, _: Empty) -> Message:
    """Every controller as its host last reported it (claims from the sim's table)."""
    with ctx.lock:
        return ListControllersReply(controllers=ctx.reg.views())


def list_controller_types(ctx: SupervisorContext, _: Empty) -> Message:
    """The controller types of the live hosts."""
    with ctx.lock:
        infos = [
            ControllerTypeInfo(type=t, host=h.name)
            for h in ctx.reg.hosts.values()
            if h.alive
            for t in h.types
        ]
    return ListControllerTypesReply(types=tuple(sorted(infos, key=lambda i: (i.type, i.host))))


def list_hardware_interfaces(ctx: SupervisorContext, _: Empty) -> Message:
    """The simulator's interfaces with their owners."""
    with ctx.lock:
        if not ctx.sim_known:
            return error(
                ErrorCode.NO_SIMULATOR,
                "the simulator's interfaces are not known yet",
                "start the simulator on the same prefix",
            )
        commands, states = ctx.reg.hardware_interfaces()
    return ListHardwareInterfacesReply(command_interfaces=commands, state_interfaces=states)


def activity_latest(ctx: SupervisorContext, _: Empty) -> Message:
    """The last ActivityEvent (late joiners)."""
    with ctx.lock:
        if ctx.last_event is None:
            return error(ErrorCode.NO_EVENT, "the supervisor has published no activity yet")
        return ctx.last_event


def load(ctx: SupervisorContext, request: LoadRequest) -> Message:
    """Load on the request's host, else the configured one, else the only live host."""
    if not ctx.acquire():
        return error(ErrorCode.BUSY, "the supervisor is busy with another change")
    try:
        with ctx.lock:
            existing = ctx.reg.controllers.get(request.name)
            alive_hosts = sorted(h.name for h in ctx.reg.hosts.values() if h.alive)
        if existing is not None and existing.state != "dead":
            return error(
                ErrorCode.EXISTS,
                f"controller '{request.name}' is already loaded on host {existing.host} ({existing.state})",
                "unload it first or pick another name",
            )
        entry = ctx.controllers_config.controllers.get(request.name)
        host = request.host or (entry.host if entry is not None else "")
        if not host:
            if len(alive_hosts) == 1:
                host = alive_hosts[0]
            else:
                return error(
                    ErrorCode.NO_HOST,
                    f"'{request.name}' is not configured: say which host loads it (hosts: {', '.join(alive_hosts) or 'none'})",
                    "give a host (mobman control load NAME --host HOST --type TYPE)",
                )
        if host not in alive_hosts:
            return error(
                ErrorCode.DEAD,
                f"host {host} is not alive (alive: {', '.join(alive_hosts) or 'none'})",
                f"start host {host} on the same prefix",
            )
        forwarded = msgspec.structs.replace(request, host=host)
        reply = ctx.host_call(host, "load", forwarded, LifecycleReply, ctx.config.host_timeout_s)
        if isinstance(reply, LifecycleReply):
            ctx.event(
                "controller_state",
                f"loaded '{request.name}' on {host}",
                controller=request.name,
                transition="load",
            )
        return reply
    finally:
        ctx.txn.release()


def _forward(
    ctx: SupervisorContext,
    verb: str,
    request: NameRequest | SetParametersRequest,
    check: Callable[[ControllerState], Error | None] | None = None,
) -> Message:
    if not ctx.acquire():
        return error(ErrorCode.BUSY, "the supervisor is busy with another change")
    try:
        state, err = ctx.host_of(request.name)
        if err is not None:
            return err
        assert state is not None
        if check is not None and (refused := check(state)) is not None:
            return refused
        reply = ctx.host_call(state.host, verb, request, LifecycleReply, ctx.config.host_timeout_s)
        if isinstance(reply, LifecycleReply):
            ctx.event(
                "controller_state",
                f"{verb} '{request.name}': {reply.message}",
                controller=request.name,
                transition=verb,
            )
        return reply
    finally:
        ctx.txn.release()


def configure(ctx: SupervisorContext, request: ConfigureRequest) -> Message:
    return _forward(ctx, "configure", request)


def cleanup(ctx: SupervisorContext, request: CleanupRequest) -> Message:
    return _forward(ctx, "cleanup", request)


def set_parameters(ctx: SupervisorContext, request: SetParametersRequest) -> Message:
    return _forward(ctx, "set_parameters", request)


def unload(ctx: SupervisorContext, request: UnloadRequest) -> Message:
    """Unload (refused while active); a dead controller is forgotten."""
    with ctx.lock:
        state = ctx.reg.controllers.get(request.name)
        owns = bool(ctx.reg.claimed_by(request.name))
    if state is not None and state.state == "dead":
        with ctx.lock:
            if owns:
                return error(
                    ErrorCode.INVALID_STATE,
                    f"'{request.name}' is dead but still owns interfaces",
                    f"switch them away first: mobman control switch --deactivate {request.name}",
                )
            ctx.reg.controllers.pop(request.name, None)
        ctx.event(
            "controller_state",
            f"forgot dead '{request.name}'",
            controller=request.name,
            transition="unload",
        )
        return LifecycleReply(
            ok=True,
            message=f"forgot dead controller '{request.name}'",
            controller=msgspec.structs.replace(state, state="finalized"),
        )

    def not_active(s: ControllerState) -> Error | None:
        if s.state == "active" or owns:
            return error(
                ErrorCode.INVALID_STATE,
                f"cannot unload '{s.name}' while it is active",
                f"deactivate it first: mobman control switch --deactivate {s.name}",
            )
        return None

    return _forward(ctx, "unload", request, not_active)


def switch(ctx: SupervisorContext, request: SwitchRequest) -> Message:
    """One switch transaction (:func:`services.supervisor.switch.switch`)."""
    if not ctx.acquire(request.timeout_s or MAX_SWITCH_S):
        return SwitchReply(
            ok=False,
            message="timeout: the supervisor was busy with another change for the whole switch timeout",
        )
    try:
        return transaction.switch(ctx, request)
    finally:
        ctx.txn.release()


#: (verb, request type, handler, blocks) of every supervisor query.
_TABLE: tuple[tuple[str, type[Message], Callable[[SupervisorContext, Any], Message], bool], ...] = (
    ("list_controllers", Empty, list_controllers, False),
    ("list_controller_types", Empty, list_controller_types, False),
    ("list_hardware_interfaces", Empty, list_hardware_interfaces, False),
    ("load", LoadRequest, load, True),
    ("configure", ConfigureRequest, configure, True),
    ("cleanup", CleanupRequest, cleanup, True),
    ("unload", UnloadRequest, unload, True),
    ("switch", SwitchRequest, switch, True),
    ("set_parameters", SetParametersRequest, set_parameters, True),
    ("activity_latest", Empty, activity_latest, False),
)

#: Supervisor verbs and their request types.
VERBS: dict[str, type[Message]] = {verb: request_type for verb, request_type, _, _ in _TABLE}


def queries(ctx: SupervisorContext) -> list[Query[Any]]:
    """The supervisor's queries, bound to ``ctx`` (all on the dispatch's worker; changes block)."""
    return [
        Query(verb, request_type, functools.partial(handler, ctx), blocks=blocks)
        for verb, request_type, handler, blocks in _TABLE
    ]


__all__ = ["queries", "VERBS"]
