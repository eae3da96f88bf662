"""The switch transaction (the caller holds the transaction lock ``ctx.txn``).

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
take effect after a failure was reported. An activation that finishes after its switch gave up is
rolled back by the job thread (job ``orphan``).
"""

from __future__ import annotations

import logging
import time
from concurrent.futures import Future
from concurrent.futures import wait as wait_futures

from mobman.errors import QueryTimeout
from mobman.msgs import (
    ActivateRequest,
    ClaimsReply,
    DeactivateRequest,
    DroppedController,
    Error,
    LifecycleReply,
    SetClaimsRequest,
    SwitchReply,
    SwitchRequest,
)
from services.supervisor.config import MAX_SWITCH_S
from services.supervisor.context import SupervisorContext
from services.supervisor.registry import SwitchRejected, plan_switch

log = logging.getLogger("mobman.supervisor")

#: While a switch with a tick limit prepares, the simulator's tick is asked at most this often [s].
TICK_ASK_S = 0.05


def switch(
    ctx: SupervisorContext, request: SwitchRequest, *, reason: str = "request"
) -> SwitchReply:
    """Run one switch transaction (the caller holds ``ctx.txn``)."""
    t0 = time.monotonic()
    # the tick is asked of the simulator only for a tick limit (a lockstep simulator waiting for a
    # dead owner answers at its next tick boundary, which must not delay a fallback), and at most
    # every TICK_ASK_S; the limit counts from its first answer
    tick_limit = request.timeout_ticks
    tick_from: list[int | None] = [ctx.ask_tick() if tick_limit > 0 else None]
    next_ask = [time.monotonic() + TICK_ASK_S]
    wall_s = request.timeout_s if request.timeout_s > 0 else MAX_SWITCH_S
    deadline = t0 + wall_s
    strict = request.strictness == "STRICT"

    def fail(message: str, dropped: tuple[DroppedController, ...] = ()) -> SwitchReply:
        ctx.event("switch_failed", message, reason=reason)
        return SwitchReply(ok=False, message=message, dropped=dropped)

    if not ctx.sim_alive:
        return fail(
            "the simulator is not alive: no claim table can be committed (start it on the same prefix)"
        )
    with ctx.lock:
        try:
            plan = plan_switch(ctx.reg, request)
        except SwitchRejected as exc:
            return fail(exc.message, exc.dropped)
        old_claims = dict(ctx.reg.claims)
    dropped = list(plan.dropped)
    if plan.empty:
        if dropped:
            return fail(
                "nothing to switch: " + "; ".join(d.reason for d in dropped), tuple(dropped)
            )
        return SwitchReply(ok=True, message="nothing to switch", effective_tick=-1)

    # prepare: activate the incoming controllers on their hosts (computing, not owning)
    def expired(force: bool = False) -> str:
        now = time.monotonic()
        if now >= deadline:
            return f"timeout: the switch did not complete within {wall_s:g} s (wall clock)"
        if tick_limit > 0 and (force or now >= next_ask[0]):
            next_ask[0] = now + TICK_ASK_S
            tick = ctx.ask_tick()
            if tick is not None:
                if tick_from[0] is None:
                    tick_from[0] = tick
                elif tick > tick_from[0] + tick_limit:
                    return f"timeout: the switch did not complete within {tick_limit} ticks (from tick {tick_from[0]} to {tick})"
        return ""

    futures: dict[Future[tuple[bool, str]], str] = {
        ctx.pool.submit(activate_on_host, ctx, name, deadline): name for name in plan.activate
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
        with ctx.lock:
            ctx.abandoned.add(name)
        f.add_done_callback(
            lambda fut, n=name: ctx.jobs.put(("orphan", n)) if fut.result()[0] else None
        )
    if not timed_out:
        timed_out = expired(force=True)
    if timed_out or (failures and strict):
        rollback(ctx, activated)
        why = timed_out or "; ".join(failures.values())
        detail = "; ".join(f"{n}: {w}" for n, w in failures.items())
        return fail(
            f"{why}{' (' + detail + ')' if detail and timed_out else ''}; nothing changed (STRICT)"
            if strict or timed_out
            else why,
            tuple(dropped)
            + tuple(DroppedController(name=n, reason=w) for n, w in failures.items()),
        )
    claims = plan.claims
    if failures:  # BEST_EFFORT: the valid subset
        dropped += [DroppedController(name=n, reason=w) for n, w in failures.items()]
        claims = {i: o for i, o in claims.items() if o not in failures}
    incoming = [n for n in plan.incoming if n not in failures]

    # commit: one claim table at one tick boundary
    remaining = deadline - time.monotonic()
    try:
        committed = ctx.bus.query(
            ctx.keys.sim("set_claims"),
            SetClaimsRequest(claims=claims),
            ClaimsReply,
            timeout_s=max(remaining, 0.01),
        )
    except QueryTimeout:
        # re-queue the old table behind ours: the simulator installs both at the same boundary, the old one wins
        ctx.pool.submit(requeue, ctx, old_claims)
        rollback(ctx, activated)
        return fail(
            f"timeout: the simulator did not reach a tick boundary within {wall_s:g} s; the previous claim table stays in force and nothing changed"
        )
    if isinstance(committed, Error) or committed.effective_tick < 0:
        rollback(ctx, activated)
        message = committed.message if isinstance(committed, Error) else "the simulator stopped"
        return fail(f"the simulator refused the claim table: {message}; nothing changed")
    with ctx.lock:
        ctx.reg.claims = dict(committed.claims)
        ctx.reg.claims_tick = committed.effective_tick
        for name in incoming:
            ctx.abandoned.discard(name)

    # deactivate the outgoing controllers (they own nothing any more)
    notes = []
    outs = [
        ctx.pool.submit(deactivate_on_host, ctx, n, ctx.config.deactivate_timeout_s)
        for n in plan.deactivate
    ]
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
    ctx.event(
        "switch",
        message,
        reason=reason,
        effective_tick=str(committed.effective_tick),
        activated=",".join(incoming),
        deactivated=",".join(plan.outgoing),
    )
    return SwitchReply(
        ok=True,
        message=message,
        effective_tick=committed.effective_tick,
        activated=tuple(incoming),
        deactivated=tuple(plan.outgoing),
        dropped=tuple(dropped),
    )


def activate_on_host(ctx: SupervisorContext, name: str, deadline: float) -> tuple[bool, str]:
    """Activate ``name`` on its host before ``deadline`` (monotonic [s]); (ok, why not)."""
    with ctx.lock:
        state = ctx.reg.controllers[name]
    reply = ctx.host_call(
        state.host,
        "activate",
        ActivateRequest(name=name),
        LifecycleReply,
        deadline - time.monotonic(),
    )
    if isinstance(reply, LifecycleReply) and reply.ok:
        return True, ""
    why = reply.message if isinstance(reply, (Error, LifecycleReply)) else str(reply)
    code = f"{reply.code}: " if isinstance(reply, Error) else ""
    return False, f"host {state.host} did not activate '{name}': {code}{why}"


def deactivate_on_host(ctx: SupervisorContext, name: str, timeout_s: float) -> tuple[bool, str]:
    """Deactivate ``name`` on its host if it is active; (ok, why not)."""
    with ctx.lock:
        state = ctx.reg.controllers.get(name)
    if state is None or state.state != "active":
        return True, ""
    reply = ctx.host_call(
        state.host, "deactivate", DeactivateRequest(name=name), LifecycleReply, timeout_s
    )
    if isinstance(reply, LifecycleReply) and reply.ok:
        return True, ""
    return False, reply.message if isinstance(reply, (Error, LifecycleReply)) else str(reply)


def rollback(ctx: SupervisorContext, activated: list[str]) -> None:
    """Deactivate again what a failed switch's prepare activated (failures are logged)."""
    futures = [
        ctx.pool.submit(deactivate_on_host, ctx, n, ctx.config.deactivate_timeout_s)
        for n in activated
    ]
    for name, f in zip(activated, futures):
        ok, why = f.result()
        if not ok:
            log.error("rollback: could not deactivate %s: %s", name, why)


def requeue(ctx: SupervisorContext, claims: dict[str, str]) -> None:
    """Send the previous claim table again behind a timed-out one (the last installed wins)."""
    try:
        reply = ctx.bus.query(
            ctx.keys.sim("set_claims"),
            SetClaimsRequest(claims=claims),
            ClaimsReply,
            timeout_s=MAX_SWITCH_S,
        )
        if isinstance(reply, ClaimsReply):
            with ctx.lock:
                ctx.reg.claims, ctx.reg.claims_tick = dict(reply.claims), reply.effective_tick
    except QueryTimeout:
        log.error("the simulator never installed the re-queued claim table")


__all__ = ["switch", "activate_on_host", "deactivate_on_host", "rollback", "requeue"]
