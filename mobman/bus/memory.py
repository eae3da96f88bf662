"""An in-memory transport with the public API of :class:`mobman.bus.Bus`, for in-process tests.

A :class:`MemoryNetwork` stands for the Zenoh network (a router); each :class:`MemoryBus` on it
stands for one session. Publishers, subscribers (latest-value or queue), queryables, queries,
liveliness tokens and watchers behave as the Zenoh ones do for the services' logic:

* key expressions match with Zenoh's wildcards (``*`` one chunk, ``**`` any number of chunks);
* a publisher's ``remote_only`` messages reach the other sessions only; an ``outbox`` publisher
  appends to a :class:`mobman.bus.Outbox` and is delivered at its flush;
* a query reaches every matching queryable of every session; the first reply wins; a request of
  the wrong type is answered ``malformed``; with no matching queryable, or none replying within
  ``timeout_s``, it raises :class:`mobman.errors.QueryTimeout` (at once when nothing matches);
* closing a bus undeclares its tokens, so watchers see the session's liveliness go, as when a
  process dies.

Messages are handed over as objects (they are immutable msgspec Structs): no encoding, no
threads of its own, no sockets, so a test of a host, a supervisor or a simulator runs in one
process in milliseconds. It never imports zenoh.
"""

from __future__ import annotations

import collections
import itertools
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, Generic, Literal, TypeVar

from mobman.bus.session import Arrivals, Outbox, Received, RejectCounter
from mobman.errors import BusError, ErrorCode, MobmanError, QueryTimeout, RemoteError, error_code
from mobman.msgs import Error, Message

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)

__all__ = [
    "MemoryNetwork",
    "MemoryBus",
    "MemoryPublisher",
    "MemorySubscriber",
    "MemoryQueryable",
    "MemoryIncomingQuery",
    "MemoryLivelinessWatcher",
    "MemoryToken",
    "key_matches",
    "keys_intersect",
]


def _chunks_match(pattern: list[str], key: list[str]) -> bool:
    if not pattern:
        return not key
    head = pattern[0]
    if head == "**":
        return any(_chunks_match(pattern[1:], key[i:]) for i in range(len(key) + 1))
    if not key:
        return False
    return (head == "*" or head == key[0]) and _chunks_match(pattern[1:], key[1:])


def key_matches(pattern: str, key: str) -> bool:
    """Whether the concrete ``key`` is in the key expression ``pattern`` (``*``, ``**``)."""
    return _chunks_match(pattern.split("/"), key.split("/"))


def keys_intersect(a: str, b: str) -> bool:
    """Whether two key expressions share a key (one of them concrete, as the services use them)."""
    return key_matches(a, b) or key_matches(b, a)


class MemoryNetwork:
    """What the sessions share: their endpoints, in declaration order."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.subscribers: list[MemorySubscriber[Any]] = []
        self.queryables: list[MemoryQueryable[Any]] = []
        self.tokens: list[MemoryToken] = []
        self.watchers: list[MemoryLivelinessWatcher] = []
        self._ids = itertools.count(1)

    def session_id(self) -> str:
        """A new session id."""
        return f"mem{next(self._ids)}"

    def bus(self, prefix: str = "mobman") -> MemoryBus:
        """A new session on this network."""
        return MemoryBus(prefix, self)

    def _liveliness(self, key: str, alive: bool) -> None:
        with self.lock:
            watchers = list(self.watchers)
        for w in watchers:
            if key_matches(w.key_expr, key):
                w._change(key, alive)


class MemoryPublisher(Generic[M]):
    """Publishes messages of one type on one key (at once, or at its outbox's flush)."""

    def __init__(
        self,
        bus: MemoryBus,
        key_expr: str,
        message_type: type[M],
        remote_only: bool,
        outbox: Outbox | None,
    ) -> None:
        self.key_expr = key_expr
        self.message_type = message_type
        self._bus = bus
        self._remote_only = remote_only
        self._outbox = outbox._items if outbox is not None else None
        self.sent = 0
        self._closed = False

    def _deliver(self, message: Any) -> None:
        net = self._bus.network
        with net.lock:
            subs = [
                s
                for s in net.subscribers
                if not (self._remote_only and s.session is self._bus)
                and keys_intersect(s.key_expr, self.key_expr)
            ]
        for s in subs:
            s._push(self.key_expr, message)

    def put(self, message: M) -> None:
        """Publish ``message`` (must be of this publisher's type)."""
        if type(message) is not self.message_type:
            raise BusError(
                f"publisher on {self.key_expr} carries {self.message_type.__name__}, got {type(message).__name__}",
                hint="publish through a publisher declared for that type",
            )
        if self._closed:
            return
        if self._outbox is not None:
            self._outbox.append((self._deliver, message))  # type: ignore[arg-type]
        else:
            self._deliver(message)
        self.sent += 1

    def wait_matched(self, timeout_s: float) -> bool:
        """Whether a subscriber matches now (no waiting: declarations are immediate here)."""
        net = self._bus.network
        with net.lock:
            return any(keys_intersect(s.key_expr, self.key_expr) for s in net.subscribers)

    def close(self) -> None:
        """Stop publishing."""
        self._closed = True


class MemorySubscriber(Generic[M]):
    """Receives the messages of a key expression: the newest only (``latest``) or a FIFO (``queue`` and ``ring`` alike: full, it drops its oldest)."""

    def __init__(
        self,
        bus: MemoryBus,
        key_expr: str,
        message_type: type[M] | None,
        mode: Literal["latest", "queue", "ring"],
        depth: int,
    ) -> None:
        self.key_expr = key_expr
        self.message_type = message_type
        self.session = bus
        self._latest = mode == "latest"
        self._queue: collections.deque[tuple[str, Any]] = collections.deque(
            maxlen=1 if self._latest else depth
        )
        self._cond = threading.Condition()
        self._dropped = 0
        self.rejected = 0
        self._closed = False

    @property
    def dropped(self) -> int:
        """Messages a full queue pushed out (latest-value: every message not taken)."""
        return self._dropped

    def _push(self, key: str, message: Any) -> None:
        if self.message_type is not None and type(message) is not self.message_type:
            self.rejected += 1
            self.session.rejects.reject(key, f"not a {self.message_type.__name__}")
            return
        with self._cond:
            if self._closed:
                return
            if len(self._queue) == self._queue.maxlen:
                self._dropped += 1
            self._queue.append((key, message))
            self._cond.notify_all()

    def recv(self, timeout_s: float | None = None) -> Received[M] | None:
        """The next message, waiting up to ``timeout_s`` (None: forever); None on timeout."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self._cond:
            while not self._queue:
                if self._closed:
                    return None
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return None
                self._cond.wait(remaining)
            key, message = self._queue.popleft()
        return Received(
            key_expr=key,
            message=message,
            receive_ns=time.monotonic_ns(),
            receive_wall_ns=time.time_ns(),
        )

    def poll(self) -> Received[M] | None:
        """The next message if one waits, else None."""
        return self.recv(0.0)

    def drain(self) -> list[Received[M]]:
        """Every message waiting."""
        out = []
        while (got := self.poll()) is not None:
            out.append(got)
        return out

    def __iter__(self) -> Iterator[Received[M]]:
        while not self._closed:
            got = self.recv()
            if got is not None:
                yield got

    def close(self) -> None:
        """Stop receiving (a blocked recv returns None)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        net = self.session.network
        with net.lock:
            if self in net.subscribers:
                net.subscribers.remove(self)


class MemoryIncomingQuery(Generic[M]):
    """A query handed to a queryable; reply exactly once with :meth:`reply` or :meth:`error`."""

    def __init__(self, key_expr: str, request: M, parameters: str = "") -> None:
        self.key_expr = key_expr
        self.request = request
        self.parameters = parameters
        self.answered = False
        self.result: Message | None = None
        self._done = threading.Event()

    def reply(self, message: Message) -> None:
        """Send the reply and finish the query."""
        if not self.answered:
            self.result = message
        self.finish()

    def error(self, code: str, message: str, hint: str = "", **details: str) -> None:
        """Send an Error reply and finish the query."""
        self.reply(
            Error(
                code=str(code),
                message=message[:4000],
                hint=hint,
                details={k: str(v)[:4000] for k, v in details.items()},
            )
        )

    def finish(self) -> None:
        """Release the query (the querier sees the end of replies)."""
        self.answered = True
        self._done.set()

    def wait(self, timeout_s: float) -> bool:
        """Whether the query was finished within ``timeout_s`` (querier side)."""
        return self._done.wait(timeout_s)


class MemoryQueryable(Generic[M]):
    """Answers queries whose request is a ``request_type`` (others: ``malformed``, counted)."""

    def __init__(
        self, bus: MemoryBus, key_expr: str, request_type: type[M], arrivals: Arrivals | None
    ) -> None:
        self.key_expr = key_expr
        self.request_type = request_type
        self.session = bus
        self._arrivals = arrivals
        self._queue: collections.deque[MemoryIncomingQuery[M]] = collections.deque()
        self._cond = threading.Condition()
        self.received = 0
        self.rejected = 0
        self._worker: threading.Thread | None = None
        self._stop = threading.Event()

    def _offer(self, incoming: MemoryIncomingQuery[Any]) -> None:
        self.received += 1
        if type(incoming.request) is not self.request_type:
            self.rejected += 1
            self.session.rejects.reject(incoming.key_expr, "wrong request type")
            incoming.error(
                ErrorCode.MALFORMED,
                f"expected a {self.request_type.__name__}, got {type(incoming.request).__name__}",
            )
        else:
            with self._cond:
                self._queue.append(incoming)
                self._cond.notify_all()
        if self._arrivals is not None:
            self._arrivals.note()

    def recv(self, timeout_s: float | None = None) -> MemoryIncomingQuery[M] | None:
        """Next valid query, or None on timeout."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self._cond:
            while not self._queue:
                remaining = None if deadline is None else deadline - time.monotonic()
                if (remaining is not None and remaining <= 0) or self._stop.is_set():
                    return None
                self._cond.wait(remaining)
            return self._queue.popleft()

    def serve(self, handler: Callable[[M], Message], *, name: str = "") -> None:
        """Answer queries in a worker thread with ``handler(request) -> reply``.

        Errors as the bus's :func:`mobman.bus.answer`: a MobmanError's code, else ``internal``.
        """

        def run() -> None:
            while not self._stop.is_set():
                incoming = self.recv(0.05)
                if incoming is None:
                    continue
                try:
                    incoming.reply(handler(incoming.request))
                except MobmanError as exc:
                    incoming.error(error_code(exc), exc.message, exc.hint)
                except Exception as exc:
                    incoming.error(ErrorCode.INTERNAL, f"{type(exc).__name__}: {exc}")

        self._worker = threading.Thread(
            target=run, name=name or f"serve:{self.key_expr}", daemon=True
        )
        self._worker.start()

    def close(self) -> None:
        """Stop the worker and undeclare (queries waiting are released unanswered)."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
            waiting = list(self._queue)
            self._queue.clear()
        for incoming in waiting:
            incoming.finish()
        if self._worker is not None:
            self._worker.join(timeout=1.0)
        net = self.session.network
        with net.lock:
            if self in net.queryables:
                net.queryables.remove(self)


class MemoryToken:
    """A liveliness token (alive until undeclared or its session closes)."""

    def __init__(self, bus: MemoryBus, key_expr: str) -> None:
        self.key_expr = key_expr
        self.session = bus
        self._alive = True

    def undeclare(self) -> None:
        """Withdraw the token (watchers see it go)."""
        net = self.session.network
        with net.lock:
            if not self._alive:
                return
            self._alive = False
            net.tokens.remove(self)
        net._liveliness(self.key_expr, False)

    close = undeclare


class MemoryLivelinessWatcher:
    """Tracks which tokens under a key expression are alive (already-alive ones are reported)."""

    def __init__(self, bus: MemoryBus, key_expr: str) -> None:
        self.key_expr = key_expr
        self.session = bus
        self._lock = threading.Lock()
        self._alive: collections.Counter[str] = collections.Counter()
        self._events: collections.deque[tuple[str, bool, int]] = collections.deque()
        self._cond = threading.Condition(self._lock)

    def _change(self, key: str, alive: bool) -> None:
        with self._cond:
            before = self._alive[key] > 0
            self._alive[key] += 1 if alive else -1
            if self._alive[key] <= 0:
                del self._alive[key]
            if before != (key in self._alive):
                self._events.append((key, alive, time.monotonic_ns()))
                self._cond.notify_all()

    @property
    def alive(self) -> set[str]:
        """Keys of the tokens alive now."""
        with self._lock:
            return set(self._alive)

    def next_event(self, timeout_s: float | None = None) -> tuple[str, bool, int] | None:
        """Next (key, alive, monotonic_ns) change, or None on timeout."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self._cond:
            while not self._events:
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return self._events.popleft()

    def wait_for(self, key: str, alive: bool, timeout_s: float) -> bool:
        """Wait until ``key`` is (alive=True) or is not (alive=False) alive; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while (key in self.alive) != alive:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            with self._cond:
                self._cond.wait(min(remaining, 0.05))
        return True

    def close(self) -> None:
        """Stop watching."""
        net = self.session.network
        with net.lock:
            if self in net.watchers:
                net.watchers.remove(self)


class MemoryBus:
    """One session on a :class:`MemoryNetwork`, with the public API of :class:`mobman.bus.Bus`.

    Args:
        prefix: The key namespace of the stack.
        network: The network it joins (default: a network of its own).
    """

    def __init__(self, prefix: str = "mobman", network: MemoryNetwork | None = None) -> None:
        self.network = network if network is not None else MemoryNetwork()
        self._prefix = prefix
        self.rejects = RejectCounter()
        self._zid = self.network.session_id()
        self._closables: list[Any] = []
        self._closed = False

    @property
    def prefix(self) -> str:
        """The key namespace of this stack."""
        return self._prefix

    @property
    def session_id(self) -> str:
        """This session's id."""
        return self._zid

    def key(self, *parts: str) -> str:
        """``<prefix>/part/part…``."""
        return "/".join((self._prefix, *parts))

    def _keep(self, item: Any) -> Any:
        if self._closed:
            raise BusError("the memory bus is closed", hint="open a new one")
        self._closables.append(item)
        return item

    # -- pub/sub
    def publisher(
        self,
        key_expr: str,
        message_type: type[M],
        *,
        express: bool = True,
        remote_only: bool = False,
        outbox: Outbox | None = None,
    ) -> MemoryPublisher[M]:
        """Declare a typed publisher (``express`` has no meaning here)."""
        return self._keep(MemoryPublisher(self, key_expr, message_type, remote_only, outbox))

    def subscriber(
        self,
        key_expr: str,
        message_type: type[M] | None,
        *,
        mode: Literal["latest", "queue", "ring"] = "queue",
        depth: int = 10_000,
    ) -> MemorySubscriber[M]:
        """Declare a typed subscriber (``message_type=None`` accepts any message)."""
        sub: MemorySubscriber[M] = MemorySubscriber(self, key_expr, message_type, mode, depth)
        with self.network.lock:
            self.network.subscribers.append(sub)
        return self._keep(sub)

    # -- queries
    def queryable(
        self, key_expr: str, request_type: type[M], *, arrivals: Arrivals | None = None
    ) -> MemoryQueryable[M]:
        """Declare a typed queryable (``arrivals``: told of every query)."""
        q: MemoryQueryable[M] = MemoryQueryable(self, key_expr, request_type, arrivals)
        with self.network.lock:
            self.network.queryables.append(q)
        return self._keep(q)

    def send_query(self, key_expr: str, request: Message) -> MemoryIncomingQuery[Any]:
        """Hand ``request`` to the first matching queryable and return at once.

        The caller waits with ``.wait(timeout_s)`` and reads ``.result``; a test can step a loop
        meanwhile.

        Raises:
            QueryTimeout: No queryable matches.
        """
        with self.network.lock:
            targets = [q for q in self.network.queryables if keys_intersect(q.key_expr, key_expr)]
        if not targets:
            raise QueryTimeout(key_expr, 0.0)
        incoming: MemoryIncomingQuery[Any] = MemoryIncomingQuery(key_expr, request)
        targets[0]._offer(incoming)
        return incoming

    def query(
        self, key_expr: str, request: Message, reply_type: type[R], *, timeout_s: float = 2.0
    ) -> R | Error:
        """Send ``request`` and return the reply, or the Error reply.

        Raises:
            QueryTimeout: No queryable matches, or none replied within ``timeout_s``.
        """
        incoming = self.send_query(key_expr, request)
        if not incoming.wait(timeout_s) or incoming.result is None:
            raise QueryTimeout(key_expr, timeout_s)
        result = incoming.result
        if isinstance(result, (Error, reply_type)):
            return result  # type: ignore[return-value]
        return Error(
            code=ErrorCode.MALFORMED_REPLY.value,
            message=f"expected a {reply_type.__name__}, got {type(result).__name__}",
        )

    def call(
        self, key_expr: str, request: Message, reply_type: type[R], *, timeout_s: float = 2.0
    ) -> R:
        """Like :meth:`query` but raises :class:`mobman.errors.RemoteError` on an Error reply."""
        result = self.query(key_expr, request, reply_type, timeout_s=timeout_s)
        if isinstance(result, Error):
            raise RemoteError(key_expr, result.code, result.message, result.hint)
        return result

    # -- liveliness
    def liveliness_token(self, key_expr: str) -> MemoryToken:
        """Declare a liveliness token (alive while this session is)."""
        token = MemoryToken(self, key_expr)
        with self.network.lock:
            self.network.tokens.append(token)
        self.network._liveliness(key_expr, True)
        return self._keep(token)

    def liveliness_watcher(self, key_expr: str) -> MemoryLivelinessWatcher:
        """Watch tokens matching ``key_expr`` (already-alive ones are reported too)."""
        watcher = MemoryLivelinessWatcher(self, key_expr)
        with self.network.lock:
            self.network.watchers.append(watcher)
            alive = [t.key_expr for t in self.network.tokens if key_matches(key_expr, t.key_expr)]
        for key in alive:
            watcher._change(key, True)
        return self._keep(watcher)

    def liveliness_keys(self, key_expr: str, *, timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens alive now matching ``key_expr``."""
        with self.network.lock:
            return sorted(
                {t.key_expr for t in self.network.tokens if key_matches(key_expr, t.key_expr)}
            )

    def connected(self) -> int:
        """Other sessions on the network (always reachable)."""
        return 1

    def wait_connected(self, timeout_s: float, *, settle_s: float = 0.2) -> bool:
        """Always connected."""
        return True

    # -- lifecycle
    def close(self) -> None:
        """Undeclare everything (tokens go: watchers see this session's liveliness end)."""
        if self._closed:
            return
        self._closed = True
        for item in reversed(self._closables):
            if isinstance(item, MemoryToken):
                item.undeclare()
            else:
                item.close()

    def __enter__(self) -> MemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
