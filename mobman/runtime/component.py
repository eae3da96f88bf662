"""Components: a service declares its typed queries and its loop; the runtime runs them.

A **component** (:class:`Component`) is what a service process runs: it declares its queries
(:class:`Query`: verb, request type, handler, where the handler runs), opens them under one key
function with :meth:`Component.open_queries` (a :class:`QueryDispatch`), and has a loop
(``run(stop)``) and ``close()``. :func:`run_component` is the shared CLI ``main``: logging,
configuration errors as ``error: …`` with exit code 2, SIGTERM/SIGINT → ``stop``, the bus, then
build, run and close the component.

Where a handler runs:

* ``"worker"`` — on the dispatch's one worker thread, which receives every worker query of the
  component (not one thread per verb). A handler declared ``blocks=True`` (it waits on other
  services: the supervisor's switch transaction) is handed to a small pool of threads, started on
  demand, so the worker keeps answering the other verbs meanwhile.
* ``"loop"`` — left waiting until the component's loop calls :meth:`QueryDispatch.poll` at its
  tick boundary; the handler then runs in the loop's thread and its reply goes out at once (no
  hand-off thread, no Future). A handler that can only answer later (a simulator ``step`` answered
  once the ticks have run) returns a :class:`Deferred` and settles it when it can.

Every reply is the handler's message, or an ``Error``: a :class:`mobman.errors.MobmanError` becomes
an Error with :func:`code_of` the exception (a :class:`Refused` carries its own code) and its
message and hint; any other exception ``internal`` (logged; the component lives on); a request
that does not decode ``malformed`` (answered by :class:`mobman.bus.Queryable`). Every code on the
wire is an :class:`ErrorCode`; ``mobman.msgs.Error.code`` stays a string, the enum's values are the
strings used on the wire.

The dispatch uses only the bus's public API. Zenoh queryables hand queries to one queue each;
every queryable of a dispatch also reports to one :class:`mobman.bus.Arrivals` (a counter and an
event), so the worker (and :meth:`QueryDispatch.wait`) block on that event until a query of any
verb arrives, and :meth:`QueryDispatch.poll` at a tick boundary costs one counter compare while
nothing arrived. Dispatches served by one loop (a simulator and its colocated hosts) share one.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Literal, Protocol, TypeVar

from mobman.bus import Arrivals, Bus, BusConfig, IncomingQuery, Queryable
from mobman.errors import ErrorCode, MobmanError, error_code
from mobman.msgs import Error, Message

log = logging.getLogger("mobman.runtime.component")

M = TypeVar("M", bound=Message)

#: Shortest sleep of the worker's (and :meth:`QueryDispatch.wait`'s) backoff [s].
MIN_IDLE_S = 0.0005


class Refused(MobmanError):
    """A request a handler refuses: the Error reply carries ``code``.

    Raises:
        ValueError: ``code`` is not an :class:`ErrorCode`.
    """

    def __init__(self, code: ErrorCode | str, message: str, hint: str = "") -> None:
        code = ErrorCode(code)
        super().__init__(message, hint=hint, code=code)
        self.code = code


def code_of(exc: MobmanError) -> ErrorCode:
    """The wire code of a MobmanError (:func:`mobman.errors.error_code`).

    A :class:`Refused`'s own code, else the code of the nearest class (``ControllerError`` →
    ``controller_error``, ``QueryTimeout`` → ``timeout``).
    """
    return error_code(exc)


def error(code: ErrorCode | str, message: str, hint: str = "") -> Error:
    """An Error reply whose code is an :class:`ErrorCode` (raises ValueError otherwise)."""
    return Error(code=ErrorCode(code).value, message=message[:4000], hint=hint)


#: monotonic time of the last reply sent by any dispatch of this process (error, deferred or
#: direct): :meth:`QueryDispatch.close` lingers after it, so the reply leaves before the session closes
_last_reply_s = [-1e18]


def _send(incoming: IncomingQuery[Any], result: Message) -> None:
    """Reply with ``result`` (an Error goes out as an error reply)."""
    _last_reply_s[0] = time.monotonic()
    try:
        if isinstance(result, Error):
            incoming.error(result.code, result.message, result.hint, **result.details)
        else:
            incoming.reply(result)
    except Exception:
        log.exception("reply on %s failed", incoming.key_expr)
        incoming.finish()


class Deferred:
    """A reply a handler gives later.

    Return it from the handler, keep it, and call :meth:`reply` or :meth:`fail` once (from any
    thread).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._incoming: IncomingQuery[Any] | None = None
        self._result: Message | None = None

    @property
    def done(self) -> bool:
        """Whether it was settled."""
        return self._result is not None

    def reply(self, message: Message) -> bool:
        """Answer with ``message`` (an Error goes out as an error reply); False if settled already."""
        with self._lock:
            if self._result is not None:
                return False
            self._result = message
            incoming = self._incoming
        if incoming is not None:
            _send(incoming, message)
        return True

    def fail(self, code: ErrorCode | str, message: str, hint: str = "") -> bool:
        """Answer with an Error; False if settled already."""
        return self.reply(error(code, message, hint))

    def _bind(self, incoming: IncomingQuery[Any]) -> None:
        with self._lock:
            self._incoming = incoming
            result = self._result
        if result is not None:
            _send(incoming, result)

    def _drop(self) -> None:
        """Release an unsettled query without a reply (the querier sees the end of replies)."""
        with self._lock:
            incoming = None if self._result is not None else self._incoming
            self._incoming = None
        if incoming is not None:
            incoming.finish()


Handler = Callable[[Any], "Message | Deferred"]


@dataclass(frozen=True)
class Query(Generic[M]):
    """One query verb of a component.

    Attributes:
        verb: Last chunk of the key expression (the dispatch's ``key_of(verb)``).
        request_type: The request's message type (anything else gets ``malformed``).
        handler: ``handler(request) -> reply | Deferred``; may raise MobmanError (an Error reply).
        runs_in: ``"worker"`` (the dispatch's worker thread) or ``"loop"`` (the component's loop,
            at :meth:`QueryDispatch.poll`).
        blocks: Worker queries only: the handler waits on other services, so it runs on a pool
            thread and the worker keeps answering the other verbs.
    """

    verb: str
    request_type: type[M]
    handler: Handler
    runs_in: Literal["worker", "loop"] = "worker"
    blocks: bool = False

    def __post_init__(self) -> None:
        if self.runs_in not in ("worker", "loop"):
            raise ValueError(
                f"query {self.verb}: runs_in must be 'worker' or 'loop', got {self.runs_in!r}"
            )
        if self.blocks and self.runs_in != "worker":
            raise ValueError(
                f"query {self.verb}: only worker queries may block (the loop must not)"
            )


class _Declared:
    """A declared query: its queryable and how many valid queries were taken from it."""

    __slots__ = ("query", "queryable", "taken")

    def __init__(self, query: Query[Any], queryable: Queryable[Any]) -> None:
        self.query = query
        self.queryable = queryable
        self.taken = 0

    def waiting(self) -> bool:
        q = self.queryable
        return q.received > q.rejected + self.taken

    def take(self) -> IncomingQuery[Any] | None:
        if not self.waiting():
            return None
        incoming = self.queryable.recv(0.0)  # answers malformed ones itself
        if incoming is not None:
            self.taken += 1
        return incoming


class QueryDispatch:
    """The queries of one component.

    One queryable per verb under ``key_of(verb)``, one worker thread for every worker verb (started
    only if there is one), a pool for blocking handlers, and :meth:`poll` for the loop's verbs.

    Args:
        bus: Open bus (its queryables close with it too).
        key_of: Key expression of a verb, e.g. ``Keys(bus.prefix).supervisor``.
        queries: The verbs (unique).
        name: Names the threads and the log lines.
        idle_s: Longest sleep of the worker while no query waits [s] (its latency when idle).
        max_blocking: Threads of the pool for ``blocks=True`` handlers.
        linger_s: :meth:`close` within this long of the last answer waits out the rest, so the
            reply is on its way before the session closes (a ``stop`` query that ends the process).
        arrivals: Counter and event the loop verbs' queryables report to (default: the
            dispatch's own). Components whose loop serves several dispatches (a simulator with
            colocated hosts) share one, so one event wakes the loop for any of them.
    """

    def __init__(
        self,
        bus: Bus,
        key_of: Callable[[str], str],
        queries: Sequence[Query[Any]],
        *,
        name: str = "component",
        idle_s: float = 0.01,
        max_blocking: int = 8,
        linger_s: float = 0.1,
        arrivals: Arrivals | None = None,
    ) -> None:
        verbs = [q.verb for q in queries]
        if len(set(verbs)) != len(verbs):
            raise ValueError(f"{name}: duplicate query verbs in {verbs}")
        self.name = name
        self.idle_s = max(idle_s, MIN_IDLE_S)
        self.max_blocking = max_blocking
        self.linger_s = linger_s
        self._answered_at = -1e18
        self._worker: list[_Declared] = []
        self._loop: list[_Declared] = []
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._deferred: list[Deferred] = []
        self._jobs: queue.SimpleQueue[tuple[_Declared, IncomingQuery[Any]] | None] = (
            queue.SimpleQueue()
        )
        self._pool: list[threading.Thread] = []
        self._busy = 0
        self._closed = False
        self.key_exprs: dict[str, str] = {}
        #: The loop verbs' arrivals (shareable, see ``arrivals``) and the worker verbs'.
        self.loop_arrivals = arrivals if arrivals is not None else Arrivals()
        self._worker_arrivals = Arrivals()
        self._quiet_at = (
            -1
        )  # loop_arrivals.count when the loop verbs were last seen with nothing waiting
        for query in queries:
            key = key_of(query.verb)
            self.key_exprs[query.verb] = key
            loop = query.runs_in == "loop"
            declared = _Declared(
                query,
                bus.queryable(
                    key,
                    query.request_type,
                    arrivals=self.loop_arrivals if loop else self._worker_arrivals,
                ),
            )
            (self._loop if loop else self._worker).append(declared)
        self._thread: threading.Thread | None = None
        if self._worker:
            self._thread = threading.Thread(target=self._serve, name=f"{name}:queries", daemon=True)
            self._thread.start()

    # ------------------------------------------------------------------ answering
    def _answer(self, declared: _Declared, incoming: IncomingQuery[Any]) -> None:
        query = declared.query
        try:
            result = query.handler(incoming.request)
        except MobmanError as exc:
            _send(incoming, error(code_of(exc), exc.message, exc.hint))
            return
        except Exception as exc:
            log.exception("%s: query %s failed", self.name, query.verb)
            _send(incoming, error(ErrorCode.INTERNAL, f"{type(exc).__name__}: {exc}"))
            return
        if isinstance(result, Deferred):
            with self._lock:
                self._deferred = [d for d in self._deferred if not d.done]
                self._deferred.append(result)
            result._bind(incoming)
        else:
            _send(incoming, result)
        self._answered_at = time.monotonic()

    @staticmethod
    def _take(declared: list[_Declared]) -> tuple[_Declared, IncomingQuery[Any]] | None:
        for d in declared:
            incoming = d.take()
            if incoming is not None:
                return d, incoming
        return None

    # ------------------------------------------------------------------ worker thread and pool
    def _serve(self) -> None:
        event = self._worker_arrivals.event
        while not self._stop.is_set():
            event.clear()  # before looking: a query arriving from now on sets it again
            got = self._take(self._worker)
            if got is None:
                event.wait(1.0)  # woken by the next arrival; the timeout only re-checks ``stop``
                continue
            declared, incoming = got
            if declared.query.blocks:
                self._submit(declared, incoming)
            else:
                self._answer(declared, incoming)

    def _submit(self, declared: _Declared, incoming: IncomingQuery[Any]) -> None:
        with self._lock:
            self._busy += 1
            if self._busy > len(self._pool) and len(self._pool) < self.max_blocking:
                thread = threading.Thread(
                    target=self._pool_run,
                    name=f"{self.name}:blocking-{len(self._pool)}",
                    daemon=True,
                )
                self._pool.append(thread)
                thread.start()
        self._jobs.put((declared, incoming))

    def _pool_run(self) -> None:
        while (item := self._jobs.get()) is not None:
            try:
                self._answer(*item)
            finally:
                with self._lock:
                    self._busy -= 1

    # ------------------------------------------------------------------ the loop's side
    def waiting(self) -> bool:
        """Whether a loop query waits (cheap: one counter compare while nothing arrived)."""
        count = self.loop_arrivals.count
        if count == self._quiet_at:
            return False
        if any(d.waiting() for d in self._loop):
            return True
        self._quiet_at = count  # every arrival counted so far is handled (or another dispatch's)
        return False

    def wait(self, timeout_s: float, others: Sequence[QueryDispatch] = ()) -> bool:
        """Block until a loop query of this dispatch (or of ``others``) waits, at most ``timeout_s``; True if one does.

        ``others`` sharing this dispatch's arrivals wake it at once; others are looked at every
        ``idle_s``.
        """
        deadline = time.monotonic() + timeout_s
        event = self.loop_arrivals.event
        shared = all(o.loop_arrivals is self.loop_arrivals for o in others)
        while True:
            event.clear()  # before looking: a query arriving from now on sets it again
            if self.waiting() or any(o.waiting() for o in others):
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self._stop.is_set():
                return False
            event.wait(remaining if shared else min(remaining, self.idle_s))

    def poll(self, timeout_s: float = 0.0) -> int:
        """Answer every loop query waiting, in the caller's thread (the loop, at a tick boundary).

        With ``timeout_s`` > 0, first wait that long for one. Returns the queries handled.
        """
        if not self.waiting() and (timeout_s <= 0 or not self.wait(timeout_s)):
            return 0
        handled = 0
        while (got := self._take(self._loop)) is not None:
            self._answer(*got)
            handled += 1
        return handled

    # ------------------------------------------------------------------ lifecycle
    @property
    def threads(self) -> list[threading.Thread]:
        """The dispatch's threads (worker and pool) alive now."""
        with self._lock:
            pool = list(self._pool)
        return [t for t in ([self._thread] if self._thread else []) + pool if t.is_alive()]

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the worker and the pool and undeclare the queryables (idempotent).

        A blocked handler is waited for up to ``timeout_s``; unsettled deferred queries are
        released.
        """
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._worker_arrivals.event.set()  # wake the worker (and a loop waiting) now
        self.loop_arrivals.event.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
        with self._lock:
            pool = list(self._pool)
        for _ in pool:
            self._jobs.put(None)
        for thread in pool:
            thread.join(timeout=timeout_s)
        linger = self.linger_s - (time.monotonic() - max(self._answered_at, _last_reply_s[0]))
        if linger > 0:
            time.sleep(linger)
        with self._lock:
            deferred, self._deferred = self._deferred, []
        for d in deferred:
            d._drop()
        for d in self._worker + self._loop:
            d.queryable.close()


class Component(Protocol):
    """What :func:`run_component` runs: a service with queries and a loop."""

    name: str

    def queries(self) -> Sequence[Query[Any]]:
        """The component's query verbs."""
        ...

    def run(self, stop: threading.Event) -> Any:
        """The loop: until ``stop`` is set (or the component is done)."""
        ...

    def close(self) -> None:
        """Stop the threads and undeclare what the component declared."""
        ...


class ComponentBase:
    """A :class:`Component` with its :class:`QueryDispatch`.

    ``self.dispatch``, opened by :meth:`open_queries` once the handlers can run, closed by
    :meth:`close`.
    """

    name: str = "component"
    dispatch: QueryDispatch | None = None

    def queries(self) -> Sequence[Query[Any]]:
        """No queries (override)."""
        return ()

    def open_queries(self, bus: Bus, key_of: Callable[[str], str], **options: Any) -> QueryDispatch:
        """Declare :meth:`queries` under ``key_of(verb)`` and start answering them."""
        self.dispatch = QueryDispatch(bus, key_of, self.queries(), name=self.name, **options)
        return self.dispatch

    def run(self, stop: threading.Event) -> Any:
        """Answer loop queries until ``stop`` (override for a real loop)."""
        while not stop.is_set():
            if self.dispatch is not None:
                self.dispatch.poll(0.05)
            else:
                stop.wait(0.05)

    def close(self) -> None:
        """Close the dispatch."""
        if self.dispatch is not None:
            self.dispatch.close()


C = TypeVar("C")


def run_component(
    name: str,
    prepare: Callable[[], tuple[BusConfig, Callable[[Bus], C]]],
    *,
    log_level: str = "INFO",
) -> C:
    """The ``main`` of a service command.

    Log as ``name``; ``prepare()`` reads the configuration and returns the bus configuration and how
    to build the component on the open bus; a MobmanError from either prints ``error: …`` and exits
    with code 2; then SIGTERM/SIGINT set the loop's ``stop``, the component runs until then and is
    closed, and so is the bus. Returns the (closed) component.
    """
    import typer

    from mobman.runtime.service import setup_logging, stop_event_on_signals

    setup_logging(name, log_level)
    try:
        bus_config, build = prepare()
    except MobmanError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    stop = stop_event_on_signals()
    with Bus(bus_config) as bus:
        try:
            component = build(bus)
        except MobmanError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        try:
            component.run(stop)  # type: ignore[attr-defined]
        finally:
            component.close()  # type: ignore[attr-defined]
    return component


__all__ = [
    "ErrorCode",
    "Refused",
    "code_of",
    "error",
    "Deferred",
    "Query",
    "QueryDispatch",
    "Component",
    "ComponentBase",
    "run_component",
    "MIN_IDLE_S",
]
