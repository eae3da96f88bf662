"""The typed Zenoh bus: the only place in mobman that imports zenoh.

Callbacks registered with Zenoh only copy the sample's bytes and hand them to a queue; decoding,
validation and replies happen in the consumer's thread. A malformed payload is rejected, counted
per key expression and logged at most once a second per key; a malformed query gets an Error
reply. Nothing raised by a payload ever reaches a service loop.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import logging
import queue
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any, Generic, Literal, NamedTuple, TypeVar

import msgspec
import zenoh

from mobman.bus.config import BusConfig
from mobman.bus.keys import Keys
from mobman.errors import BusError, ErrorCode, MessageError, QueryTimeout, RemoteError, error_code
from mobman.msgs import Error, Message, codec

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)

log = logging.getLogger("mobman.bus")

#: Largest payload accepted from the wire [bytes]; anything bigger is rejected unread.
MAX_PAYLOAD_BYTES = 4 * 1024 * 1024

_ERROR_ENCODING = codec.encoding_for(Error)
_encode = codec.encode_fast

_zenoh_encodings: dict[str, zenoh.Encoding] = {}


def zenoh_encoding(encoding: str) -> zenoh.Encoding:
    """The (cached) Zenoh encoding object of an encoding string: built once, not per put."""
    found = _zenoh_encodings.get(encoding)
    if found is None:
        found = _zenoh_encodings[encoding] = zenoh.Encoding(encoding)
    return found


def encoding_of(message_type: type[Message]) -> zenoh.Encoding:
    """The (cached) Zenoh encoding of samples of ``message_type``."""
    return zenoh_encoding(codec.encoding_for(message_type))


class Received(msgspec.Struct, Generic[M], frozen=True, gc=False):
    """A decoded sample with where and when it arrived.

    Immutable; a msgspec Struct because one is built per sample and that is ~6x cheaper than a
    frozen dataclass.

    Attributes:
        key_expr: Key expression of the sample.
        message: The validated message.
        receive_ns: ``time.monotonic_ns()`` when the consumer took the sample from the channel.
        receive_wall_ns: ``time.time_ns()`` at the same moment.
    """

    key_expr: str
    message: M
    receive_ns: int
    receive_wall_ns: int


class RejectCounter:
    """Thread-safe per-key-expression counts of rejected payloads, with rate-limited logging."""

    def __init__(self, log_period_s: float = 1.0) -> None:
        self._lock = threading.Lock()
        self.by_key: Counter[str] = Counter()
        self._last_log: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()
        self._log_period_s = log_period_s

    def reject(self, key_expr: str, reason: str) -> None:
        """Count one rejected payload on ``key_expr`` and log it (rate-limited)."""
        now = time.monotonic()
        with self._lock:
            self.by_key[key_expr] += 1
            last = self._last_log.get(key_expr, -1e18)
            if now - last < self._log_period_s:
                self._suppressed[key_expr] += 1
                return
            suppressed = self._suppressed.pop(key_expr, 0)
            self._last_log[key_expr] = now
        more = f" (+{suppressed} more since last report)" if suppressed else ""
        log.warning("rejected payload on %s: %s%s", key_expr, reason[:300], more)

    @property
    def total(self) -> int:
        """All rejections so far."""
        with self._lock:
            return sum(self.by_key.values())

    def snapshot(self) -> dict[str, int]:
        """Copy of the per-key counts."""
        with self._lock:
            return dict(self.by_key)


class Outbox:
    """Messages of one tick sent together.

    Publishers declared with this outbox append their encoded messages, :meth:`flush` puts them all
    at once, in order.

    Zenoh writes a message as soon as its transmit task is free, so puts spread over a tick cost
    one write (and one wake-up of the transmit thread, and of every receiver's) each; the same
    puts in one burst share writes. Measured on two processes on loopback, 7 batched puts of
    600 bytes per 1 ms tick: publisher 110–123 → 50–56 µs of CPU per tick, subscriber 190–197 →
    110–126 µs. For messages nobody waits for within the tick (observers' topics) only.
    """

    def __init__(self) -> None:
        self._items: list[tuple[Callable[[bytes], None], bytes]] = []

    def __len__(self) -> int:
        return len(self._items)

    def flush(self) -> int:
        """Put every message waiting, in order; returns how many."""
        items = self._items  # the publishers append to this very list
        if not items:
            return 0
        batch = items[:]
        items.clear()
        for put, payload in batch:
            put(payload)
        return len(batch)


class Publisher(Generic[M]):
    """Publishes messages of one type on one key expression.

    At once, or at the flush of its :class:`Outbox`.
    """

    def __init__(
        self,
        bus: Bus,
        key_expr: str,
        message_type: type[M],
        express: bool,
        remote_only: bool = False,
        outbox: Outbox | None = None,
    ) -> None:
        self.key_expr = key_expr
        self.message_type = message_type
        self._encoding = encoding_of(message_type)
        self._publisher = bus.session.declare_publisher(
            key_expr,
            encoding=self._encoding,
            express=express,
            # BLOCK by default: in lockstep a state or command dropped under load would be a
            # lost tick for the recorder and a miss for the sim, and the slowest subscriber may
            # pace the run. DROP in realtime (BusConfig.congestion_control): a frozen observer
            # must not stall the control loop; its link alone drops (Zenoh marks it congested
            # after one 1 ms wait and drops at once until it drains), the others still get it.
            congestion_control=(
                zenoh.CongestionControl.DROP
                if bus.config.congestion_control == "drop"
                else zenoh.CongestionControl.BLOCK
            ),
            # remote_only: a component whose in-process peers get the message directly (colocated
            # controller hosts hand their commands to the simulator's loop) publishes for the
            # other processes only, so nothing in this session receives it twice
            allowed_destination=zenoh.Locality.REMOTE if remote_only else zenoh.Locality.ANY,
        )
        self._put = self._publisher.put
        self._outbox = outbox._items if outbox is not None else None
        self.sent = 0
        # Declared once here, undeclared at close: `mobman topic list` finds the stack's topics,
        # their types and publishers from these tokens even while nothing is being published.
        self._token = bus._declare_publisher_token(key_expr, message_type)

    def put(self, message: M) -> None:
        """Publish ``message`` (must be of this publisher's type)."""
        if type(message) is not self.message_type:
            raise BusError(
                f"publisher on {self.key_expr} carries {self.message_type.__name__}, got {type(message).__name__}",
                hint="publish through a publisher declared for that type",
            )
        if self._outbox is not None:
            self._outbox.append((self._put, _encode(message)))
        else:
            self._put(_encode(message))
        self.sent += 1

    def put_raw(self, payload: bytes, encoding: str | None = None) -> None:
        """Publish raw bytes (recorder replay and fault-injection tests); no validation.

        ``encoding=None`` sends the bytes with no schema at all (``zenoh/bytes``).
        """
        self._publisher.put(
            payload, encoding=zenoh.Encoding(encoding) if encoding else zenoh.Encoding.ZENOH_BYTES
        )
        self.sent += 1

    def wait_matched(self, timeout_s: float) -> bool:
        """Wait until a subscriber matching this publisher is known, at most ``timeout_s``.

        In this session or one reachable. Returns whether one is (a put before that reaches nobody:
        ``mobman topic pub --once``).
        """
        deadline = time.monotonic() + timeout_s
        while not self._publisher.matching_status.matching:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def close(self) -> None:
        """Undeclare the publisher and its liveliness token."""
        for declared in (self._token, self._publisher):
            if declared is None:
                continue
            with contextlib.suppress(Exception):  # already closed with the session
                declared.undeclare()
        self._token = None


class RawSample(NamedTuple):
    """A sample as it came off the wire, undecoded (a :class:`RawSubscriber`'s).

    Attributes:
        key_expr: The sample's key expression.
        payload: Its bytes as received.
        encoding: Its Zenoh encoding as a string (``<mime>;<schema name>`` for the stack's types).
        timestamp_ns: Its Zenoh timestamp [ns since the Unix epoch] (stamped on arrival by the
            session's clock when the bus was opened with ``timestamping/enabled``, or earlier by
            a router or publisher that stamps), or None when it carries none.
    """

    key_expr: str
    payload: bytes
    encoding: str
    timestamp_ns: int | None


def _raw_sample(sample: zenoh.Sample) -> RawSample:
    ts = sample.timestamp
    return RawSample(
        str(sample.key_expr),
        sample.payload.to_bytes(),
        str(sample.encoding),
        ts.get_time_as_ntp64().as_nanos() if ts is not None else None,
    )


class RawSubscriber:
    """Samples of any type on a key expression, undecoded (recorders, tools, tests).

    Without a callback the samples wait in Zenoh's own FIFO channel (the session's default
    handler, 256 samples; when it is full Zenoh's receiving thread waits, so none is dropped)
    and :meth:`take` takes them one by one in the consumer's thread: no Python runs per message
    on Zenoh's threads. With ``callback`` each sample is handed to it on Zenoh's thread instead
    (it must only copy: tests stamping arrival times). Nothing is validated: the caller decodes
    (and counts rejects) itself.
    """

    def __init__(
        self,
        bus: Bus,
        key_expr: str,
        callback: Callable[[RawSample], None] | None = None,
    ) -> None:
        self.key_expr = key_expr
        self.closed = False
        if callback is None:
            self._subscriber = bus.session.declare_subscriber(key_expr)
            self._try_recv = self._subscriber.try_recv
        else:

            def on_sample(sample: zenoh.Sample) -> None:  # Zenoh callback: copy and hand off
                callback(_raw_sample(sample))

            self._subscriber = bus.session.declare_subscriber(key_expr, on_sample)
            self._try_recv = None

    def take(self) -> RawSample | None:
        """The next sample waiting, or None (none waiting, closed, or a callback subscriber)."""
        if self.closed or self._try_recv is None:
            return None
        try:
            sample = self._try_recv()
        except Exception:  # channel closed with the subscriber or the session
            self.closed = True
            return None
        return None if sample is None else _raw_sample(sample)

    def take_all(self) -> list[RawSample]:
        """Every sample waiting now, in order (empty: none waiting, closed, or a callback subscriber).

        One loop for the batch: a recorder taking a 1 kHz tick's samples pays one conversion per
        sample (:func:`_raw_sample`) and no call of its own.
        """
        try_recv = self._try_recv
        if self.closed or try_recv is None:
            return []
        out: list[RawSample] = []
        try:
            out.extend(_raw_sample(sample) for sample in iter(try_recv, None))
        except Exception:  # channel closed with the subscriber or the session
            self.closed = True
        return out

    def close(self) -> None:
        """Undeclare the subscriber (idempotent)."""
        self.closed = True
        with contextlib.suppress(Exception):  # already closed with the session
            self._subscriber.undeclare()


class RawPublisher:
    """Puts bytes with any encoding on one key expression, unvalidated (fault injection, tools)."""

    def __init__(self, bus: Bus, key_expr: str) -> None:
        self.key_expr = key_expr
        self._publisher = bus.session.declare_publisher(key_expr)
        self.sent = 0

    def put(self, payload: bytes, encoding: str | None = None) -> None:
        """Put ``payload`` with ``encoding`` (None: Zenoh's default, ``zenoh/bytes``)."""
        if encoding is None:
            self._publisher.put(payload)
        else:
            self._publisher.put(payload, encoding=zenoh.Encoding(encoding))
        self.sent += 1

    def close(self) -> None:
        """Undeclare the publisher (idempotent)."""
        with contextlib.suppress(Exception):  # already closed with the session
            self._publisher.undeclare()


WAKE_ENCODING = "zenoh/bytes;mobman.wake"
_WAKE = zenoh_encoding(WAKE_ENCODING)
_NOT_WAITING = 0

#: recv(timeout) with less than this to wait tries the channel before blocking [s].
_LOOK_FIRST_S = 0.001

_monotonic_ns = time.monotonic_ns
_time_ns = time.time_ns


def wake_key(key_expr: str) -> str:
    """A concrete key matching ``key_expr`` (wildcard chunks replaced), where wake-ups are put."""
    chunks = []
    for chunk in key_expr.split("/"):
        chunks.append("_wake" if ("*" in chunk or "$" in chunk) else chunk)
    return "/".join(chunks)


class Alarms:
    """Wakes blocked subscribers at their deadlines by putting a session-local wake sample.

    Subscribers receive through Zenoh's own Rust channels (no Python runs on Zenoh's threads and
    the consumer blocks with the GIL released), which have no receive-with-timeout; a timeout is
    an alarm that, if the consumer is still blocked past its deadline, puts a ``WAKE_ENCODING``
    sample on a key the subscriber matches, visible only inside this session.

    One alarm per subscriber, reused across receives: a consumer about to block writes its
    deadline into ``Subscriber._waiting_until`` and only calls :meth:`watch` (lock, heap push,
    maybe a notify) when the subscriber has no alarm due at or before that deadline. When the
    alarm comes due, the thread looks at what the consumer waits for now: past the deadline → a
    wake-up; a later deadline → the alarm moves there; not waiting → the alarm is dropped. So a
    consumer receiving faster than its timeout costs the alarm thread one wake-up per timeout
    period, not one lock round and possible thread switch per receive.

    The consumer writes ``_waiting_until`` before it reads ``_alarm_at``; the thread clears
    ``_alarm_at`` before it reads ``_waiting_until`` again (and before it puts a wake-up), so a
    consumer that trusted an alarm being dropped is always seen waiting or woken. One consumer
    thread per subscriber.
    """

    def __init__(self, session: zenoh.Session) -> None:
        self._session = session
        self._cond = threading.Condition()
        self._heap: list[tuple[int, int, Subscriber[Any]]] = []
        self._seq = itertools.count(1)
        self._closed = False
        self._thread: threading.Thread | None = None
        #: Times :meth:`watch` registered an alarm, and wake-ups put (for tests and profiling).
        self.registrations = 0
        self.wakeups = 0

    def _push(self, sub: Subscriber[Any], deadline_ns: int) -> None:
        """Make ``deadline_ns`` the subscriber's alarm (caller holds the lock)."""
        seq = next(self._seq)
        sub._alarm_at = deadline_ns
        sub._alarm_seq = seq
        heapq.heappush(self._heap, (deadline_ns, seq, sub))

    def watch(self, sub: Subscriber[Any], deadline_ns: int) -> None:
        """Make sure ``sub`` has an alarm due at or before ``deadline_ns`` (monotonic)."""
        with self._cond:
            if self._closed:
                return
            current = sub._alarm_at
            if current is not None and current <= deadline_ns:
                return
            earliest = self._heap[0][0] if self._heap else None
            self._push(sub, deadline_ns)
            self.registrations += 1
            if self._thread is None:
                self._thread = threading.Thread(
                    target=self._run, name="mobman-bus-alarms", daemon=True
                )
                self._thread.start()
            elif earliest is None or deadline_ns < earliest:
                self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._closed:
                    now = _monotonic_ns()
                    if self._heap and self._heap[0][0] <= now:
                        break
                    self._cond.wait(None if not self._heap else (self._heap[0][0] - now) / 1e9)
                if self._closed:
                    return
                _, seq, sub = heapq.heappop(self._heap)
                if seq != sub._alarm_seq:  # superseded by an earlier alarm of the same subscriber
                    continue
                waiting = sub._waiting_until
                if waiting == _NOT_WAITING or sub._closed:
                    sub._alarm_at, sub._alarm_seq = None, 0
                    waiting = sub._waiting_until  # started waiting meanwhile, trusting this alarm?
                    if waiting == _NOT_WAITING or sub._closed:
                        continue
                if waiting > now:
                    self._push(sub, waiting)
                    continue
                sub._alarm_at, sub._alarm_seq = None, 0
                key = sub._wake_key
            self.wakeups += 1
            try:
                self._session.put(
                    key, b"", encoding=_WAKE, allowed_destination=zenoh.Locality.SESSION_LOCAL
                )
            except Exception:  # session closing
                return

    def wake_now(self, key: str) -> None:
        """Put a wake-up on ``key`` at once (unblocks a consumer that is closing)."""
        with contextlib.suppress(Exception):
            self._session.put(
                key, b"0", encoding=_WAKE, allowed_destination=zenoh.Locality.SESSION_LOCAL
            )

    def close(self) -> None:
        """Stop the alarm thread."""
        with self._cond:
            self._closed = True
            self._cond.notify()
        if self._thread is not None:
            self._thread.join(timeout=1.0)


class Subscriber(Generic[M]):
    """Receives messages of one type (or any registered type) on a key expression.

    ``mode="latest"`` keeps only the newest samples (states: Zenoh ring channel);
    ``mode="queue"`` keeps every sample up to ``depth`` (events, commands: Zenoh FIFO channel; when
    it is full, Zenoh's callback waits for the consumer, which blocks a publisher of the same
    session or the session's receiving thread: only for consumers that always drain);
    ``mode="ring"`` keeps the newest ``depth`` in order and drops the oldest, never blocking anyone
    (a consumer that may stop draining; Zenoh preallocates the ring, so keep ``depth`` small).
    Decoding and validation happen in the consumer's thread; ``receive_ns`` is the time the
    consumer took the sample from the channel.
    """

    def __init__(
        self,
        bus: Bus,
        key_expr: str,
        message_type: type[M] | None,
        mode: Literal["latest", "queue", "ring"],
        depth: int,
    ) -> None:
        if mode not in ("latest", "queue", "ring"):
            raise BusError(
                f"unknown subscriber mode {mode!r}", hint="use 'latest', 'queue' or 'ring'"
            )
        self.key_expr = key_expr
        self.message_type = message_type
        self.mode = mode
        self._latest = mode == "latest"
        self.depth = depth
        self._rejects = bus.rejects
        self._alarms = bus.alarms
        self._wake_key = wake_key(key_expr)
        # Alarm state, see Alarms: the deadline the consumer is blocked until (0 = not blocked)
        # and the subscriber's one alarm (written under the alarm lock only).
        self._waiting_until = _NOT_WAITING
        self._alarm_at: int | None = None
        self._alarm_seq = 0
        self.received = 0
        self.accepted = 0
        self._closed = False
        # Per-sample fast path: the type's Zenoh encoding (compared without formatting a
        # string), its decoder, and the key itself when no other key can match.
        self._own_encoding = encoding_of(message_type) if message_type is not None else None
        self._decoder = codec.decoder_for(message_type) if message_type is not None else None
        # A ring of 2, not 1: a wake-up racing a fresh sample must not evict it.
        handler = (
            zenoh.handlers.FifoChannel(depth)
            if mode == "queue"
            else zenoh.handlers.RingChannel(2 if mode == "latest" else max(1, depth))
        )
        self._subscriber = bus.session.declare_subscriber(key_expr, handler)
        declared = str(self._subscriber.key_expr)
        self._fixed_key = declared if ("*" not in declared and "$" not in declared) else None

    @property
    def dropped(self) -> int:
        """Samples dropped by the channel (not measurable on Zenoh's channels: always 0)."""
        return 0

    def _take(self, blocking: bool) -> zenoh.Sample | None:
        try:
            return self._subscriber.recv() if blocking else self._subscriber.try_recv()
        except Exception:  # channel closed with the subscriber or the session
            self._closed = True
            return None

    def _decode(self, sample: zenoh.Sample) -> Received[M] | None:
        receive_ns, receive_wall_ns = _monotonic_ns(), _time_ns()
        zencoding = sample.encoding
        if self._own_encoding is not None and zencoding == self._own_encoding:
            # Fast path, same checks as below: the encoding names this subscriber's type.
            self.received += 1
            key_expr = self._fixed_key or str(sample.key_expr)
            payload = sample.payload.to_bytes()
            if len(payload) > MAX_PAYLOAD_BYTES:
                self._rejects.reject(
                    key_expr, f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}"
                )
                return None
            try:
                message = self._decoder.decode(payload)  # type: ignore[union-attr]
            except codec.DECODE_ERRORS as exc:
                self._rejects.reject(
                    key_expr, codec.decode_failure(exc, self.message_type, key_expr).message
                )  # type: ignore[arg-type]
                return None
            self.accepted += 1
            return Received(key_expr, message, receive_ns, receive_wall_ns)
        encoding = str(zencoding)
        if encoding == WAKE_ENCODING:
            return None
        self.received += 1
        key_expr = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        if len(payload) > MAX_PAYLOAD_BYTES:
            self._rejects.reject(
                key_expr, f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}"
            )
            return None
        schema = codec.schema_of_encoding(encoding)
        try:
            if self.message_type is None:
                message = codec.decode_any(payload, schema, key_expr=key_expr)
            else:
                message = codec.decode(payload, self.message_type, schema=schema, key_expr=key_expr)
        except MessageError as exc:
            self._rejects.reject(key_expr, exc.message)
            return None
        self.accepted += 1
        return Received(key_expr, message, receive_ns, receive_wall_ns)  # type: ignore[arg-type]

    def _newest(self, first: zenoh.Sample) -> zenoh.Sample:
        """Latest mode: skip to the newest real sample waiting in the ring."""
        newest = first
        while (more := self._take(False)) is not None:
            if more.encoding != _WAKE:
                newest = more
        return newest

    def recv(self, timeout_s: float | None = None) -> Received[M] | None:
        """Next valid sample, or None if none arrives within ``timeout_s`` (None = wait forever).

        Invalid samples are rejected, counted and skipped while waiting.
        """
        if timeout_s is None:
            deadline_ns = None
            block = True
        else:
            deadline_ns = _monotonic_ns() + int(timeout_s * 1e9)
            # A blocking receive returns a waiting sample at once, so a receive with time to wait
            # goes straight to it; a (nearly) expired one looks first, to return without an alarm.
            block = timeout_s > _LOOK_FIRST_S
        channel = self._subscriber
        while not self._closed:
            if not block:
                try:
                    sample = channel.try_recv()
                except Exception:  # channel closed with the subscriber or the session
                    self._closed = True
                    return None
                if sample is None:
                    if deadline_ns is not None and _monotonic_ns() >= deadline_ns:
                        return None
                    block = True
                    continue
            else:
                if deadline_ns is not None:
                    # Publish the deadline first, then look at the alarm (see Alarms).
                    self._waiting_until = deadline_ns
                    alarm_at = self._alarm_at
                    if alarm_at is None or alarm_at > deadline_ns:
                        self._alarms.watch(self, deadline_ns)
                try:
                    sample = channel.recv()
                except Exception:
                    self._closed = True
                    return None
                finally:
                    self._waiting_until = _NOT_WAITING
            if self._latest:
                sample = self._newest(sample)
            decoded = self._decode(sample)
            if decoded is not None:
                return decoded
            block = (
                False  # skipped a wake-up or a rejected sample: look again, then mind the deadline
            )
        return None

    def poll(self) -> Received[M] | None:
        """Next valid sample if one is waiting, else None (never blocks)."""
        return self.recv(0.0)

    def drain(self) -> list[Received[M]]:
        """Every valid sample waiting now (queue mode), or the latest (latest mode)."""
        out = []
        while (item := self.recv(0.0)) is not None:
            out.append(item)
        return out

    def __iter__(self) -> Iterator[Received[M]]:
        while True:
            item = self.recv(None)
            if item is not None:
                yield item

    def close(self) -> None:
        """Wake any blocked consumer (its recv returns None) and undeclare the subscriber."""
        if not self._closed:
            self._closed = True
            self._alarms.wake_now(self._wake_key)
        with contextlib.suppress(Exception):
            self._subscriber.undeclare()


class IncomingQuery(Generic[M]):
    """A decoded query; reply exactly once with :meth:`reply` or :meth:`error`."""

    def __init__(self, query: zenoh.Query, key_expr: str, request: M, parameters: str) -> None:
        self._query = query
        self.key_expr = key_expr
        self.request = request
        self.parameters = parameters
        self.answered = False

    def reply(self, message: Message) -> None:
        """Send the typed reply and finish the query."""
        self._query.reply(self.key_expr, codec.encode(message), encoding=encoding_of(type(message)))
        self.finish()

    def error(self, code: str, message: str, hint: str = "", **details: str) -> None:
        """Send an Error reply and finish the query."""
        err = Error(
            code=str(code),
            message=message[:4000],
            hint=hint,
            details={k: str(v)[:4000] for k, v in details.items()},
        )
        self._query.reply_err(codec.encode(err), encoding=zenoh_encoding(_ERROR_ENCODING))
        self.finish()

    def finish(self) -> None:
        """Release the query (the querier sees the end of replies)."""
        self.answered = True
        with contextlib.suppress(Exception):
            self._query.drop()


class Arrivals:
    """Counts the queries arriving at a group of queryables and wakes who waits for one.

    A component's dispatch: one thread can then block on every verb at once. The Zenoh callback only
    bumps the count under a lock and sets the event.
    """

    def __init__(self) -> None:
        self.count = 0
        self.event = threading.Event()
        self._lock = threading.Lock()

    def note(self) -> None:
        """One query arrived (from the Zenoh callback)."""
        with self._lock:
            self.count += 1
        self.event.set()


class Queryable(Generic[M]):
    """Answers queries whose payload is a ``request_type``.

    Malformed requests are answered with an Error reply (code ``malformed``) and counted; they are
    never returned by :meth:`recv`. ``arrivals`` (optional) is told of every query.
    """

    def __init__(
        self, bus: Bus, key_expr: str, request_type: type[M], arrivals: Arrivals | None = None
    ) -> None:
        self.key_expr = key_expr
        self._arrivals = arrivals
        self.request_type = request_type
        self._rejects = bus.rejects
        self._queue: queue.SimpleQueue[zenoh.Query] = queue.SimpleQueue()
        self.received = 0
        self.rejected = 0
        self._queryable = bus.session.declare_queryable(key_expr, self._on_query)
        self._worker: threading.Thread | None = None
        self._stop = threading.Event()

    def _on_query(self, query: zenoh.Query) -> None:  # Zenoh callback: hand off only
        self.received += 1
        self._queue.put(query)
        if self._arrivals is not None:
            self._arrivals.note()

    def recv(self, timeout_s: float | None = None) -> IncomingQuery[M] | None:
        """Next valid query, or None on timeout. Malformed ones are answered with an Error here."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                query = (
                    self._queue.get(timeout=remaining)
                    if remaining != 0.0
                    else self._queue.get_nowait()
                )
            except queue.Empty:
                return None
            incoming = self._decode(query)
            if incoming is not None:
                return incoming

    def _decode(self, query: zenoh.Query) -> IncomingQuery[M] | None:
        key_expr = str(query.key_expr)
        payload_z = query.payload
        payload = payload_z.to_bytes() if payload_z is not None else b"{}"
        encoding = (
            str(query.encoding) if query.encoding is not None and payload_z is not None else ""
        )
        schema = codec.schema_of_encoding(encoding) if encoding else None
        try:
            if len(payload) > MAX_PAYLOAD_BYTES:
                raise MessageError(
                    f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}",
                    key_expr=key_expr,
                )
            request = codec.decode(payload, self.request_type, schema=schema, key_expr=key_expr)
        except MessageError as exc:
            self.rejected += 1
            self._rejects.reject(key_expr, exc.message)
            err = Error(code=ErrorCode.MALFORMED.value, message=exc.message[:4000], hint=exc.hint)
            try:
                query.reply_err(codec.encode(err), encoding=zenoh_encoding(_ERROR_ENCODING))
                query.drop()
            except Exception:
                pass
            return None
        return IncomingQuery(query, key_expr, request, str(query.parameters))

    def serve(self, handler: Callable[[M], Message], *, name: str = "") -> None:
        """Answer queries in a worker thread with ``handler(request) -> reply``.

        A :class:`mobman.errors.MobmanError` raised by the handler becomes an Error reply with its
        message and hint; any other exception an Error with code ``internal``.
        """

        def run() -> None:
            while not self._stop.is_set():
                incoming = self.recv(0.1)
                if incoming is None:
                    continue
                answer(incoming, handler)

        self._worker = threading.Thread(
            target=run, name=name or f"serve:{self.key_expr}", daemon=True
        )
        self._worker.start()

    def close(self) -> None:
        """Stop the worker (if any) and undeclare."""
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=1.0)
        with contextlib.suppress(Exception):
            self._queryable.undeclare()


def answer(incoming: IncomingQuery[M], handler: Callable[[M], Message]) -> None:
    """Run ``handler`` on a query and reply with its result or with an Error."""
    from mobman.errors import MobmanError

    try:
        reply = handler(incoming.request)
    except MobmanError as exc:
        incoming.error(error_code(exc), exc.message, exc.hint)
        return
    except Exception as exc:  # a handler bug must not kill the service
        log.exception("query handler for %s failed", incoming.key_expr)
        incoming.error(ErrorCode.INTERNAL, f"{type(exc).__name__}: {exc}")
        return
    if isinstance(reply, Error):
        incoming._query.reply_err(codec.encode(reply), encoding=zenoh_encoding(_ERROR_ENCODING))
        incoming.finish()
    else:
        incoming.reply(reply)


class LivelinessWatcher:
    """Tracks which liveliness tokens under a key expression are alive, with an event queue."""

    def __init__(self, bus: Bus, key_expr: str) -> None:
        self.key_expr = key_expr
        self._events: queue.SimpleQueue[tuple[str, bool, int]] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._alive: set[str] = set()
        self._subscriber = bus.session.liveliness().declare_subscriber(
            key_expr, self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:  # Zenoh callback: hand off only
        key = str(sample.key_expr)
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            if alive:
                self._alive.add(key)
            else:
                self._alive.discard(key)
        self._events.put((key, alive, time.monotonic_ns()))

    @property
    def alive(self) -> set[str]:
        """Keys of the tokens alive now."""
        with self._lock:
            return set(self._alive)

    def next_event(self, timeout_s: float | None = None) -> tuple[str, bool, int] | None:
        """Next (key, alive, monotonic_ns) change, or None on timeout."""
        try:
            return (
                self._events.get(timeout=timeout_s) if timeout_s != 0 else self._events.get_nowait()
            )
        except queue.Empty:
            return None

    def wait_for(self, key: str, alive: bool, timeout_s: float) -> bool:
        """Wait until ``key`` is (alive=True) or is not (alive=False) alive; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            if (key in self.alive) == alive:
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.next_event(min(remaining, 0.05))

    def close(self) -> None:
        """Undeclare the watcher."""
        with contextlib.suppress(Exception):
            self._subscriber.undeclare()


class Bus:
    """A Zenoh session with typed helpers. Use as a context manager; it always closes.

    Args:
        config: How to join the network (endpoints, mode, prefix).
        zenoh_overrides: Native Zenoh configuration entries (key path → value) applied last, e.g.
            a router's ``access_control`` and ``transport/auth/usrpwd/dictionary_file``.
    """

    def __init__(
        self, config: BusConfig | None = None, *, zenoh_overrides: dict[str, Any] | None = None
    ) -> None:
        self.config = config or BusConfig()
        zconf = (
            zenoh.Config.from_file(self.config.config_file)
            if self.config.config_file
            else zenoh.Config()
        )
        try:
            import json

            entries = {**self.config.zenoh_json(), **(zenoh_overrides or {})}
            for key, value in entries.items():
                zconf.insert_json5(key, json.dumps(value))
            self.session = zenoh.open(zconf)
        except zenoh.ZError as exc:
            hint = "check the endpoints (is the port free? is the peer to connect to running?)"
            if self.config.mode == "client" and not self.config.user:
                # a router that requires authentication closes a link without credentials at once,
                # which Zenoh reports like an absent router
                hint += "; an authenticated router refuses a session without credentials: set MOBMAN_BUS_USER and MOBMAN_BUS_PASSWORD (mobman auth init)"
            raise BusError(
                f"cannot open a Zenoh session: {exc}", hint=hint, config=self.config
            ) from None
        self.rejects = RejectCounter()
        self.alarms = Alarms(self.session)
        self._closables: list[Any] = []
        self._closed = False
        self._zid: str | None = None

    # -- keys
    @property
    def prefix(self) -> str:
        """The key namespace of this stack."""
        return self.config.prefix

    def key(self, *parts: str) -> str:
        """``<prefix>/part/part…``."""
        return "/".join((self.config.prefix, *parts))

    # -- pub/sub
    def publisher(
        self,
        key_expr: str,
        message_type: type[M],
        *,
        express: bool = True,
        remote_only: bool = False,
        outbox: Outbox | None = None,
    ) -> Publisher[M]:
        """Declare a typed publisher.

        ``express`` = no batching, for per-tick topics; ``remote_only`` = not delivered to
        subscribers of this session; ``outbox`` = sent at the outbox's flush, see :class:`Outbox`.
        """
        pub = Publisher(self, key_expr, message_type, express, remote_only, outbox)
        self._closables.append(pub)
        return pub

    def subscriber(
        self,
        key_expr: str,
        message_type: type[M] | None,
        *,
        mode: Literal["latest", "queue", "ring"] = "queue",
        depth: int = 10_000,
    ) -> Subscriber[M]:
        """Declare a typed subscriber (``message_type=None`` accepts any registered schema)."""
        sub = Subscriber(self, key_expr, message_type, mode, depth)
        self._closables.append(sub)
        return sub

    def raw_subscriber(
        self, key_expr: str, callback: Callable[[RawSample], None] | None = None
    ) -> RawSubscriber:
        """Declare a subscriber of undecoded samples of any type (see :class:`RawSubscriber`)."""
        sub = RawSubscriber(self, key_expr, callback)
        self._closables.append(sub)
        return sub

    def raw_publisher(self, key_expr: str) -> RawPublisher:
        """Declare a publisher of unvalidated bytes (see :class:`RawPublisher`)."""
        pub = RawPublisher(self, key_expr)
        self._closables.append(pub)
        return pub

    # -- queries
    def queryable(
        self, key_expr: str, request_type: type[M], *, arrivals: Arrivals | None = None
    ) -> Queryable[M]:
        """Declare a typed queryable (``arrivals``: told of every query, see :class:`Arrivals`)."""
        q = Queryable(self, key_expr, request_type, arrivals)
        self._closables.append(q)
        return q

    def query(
        self, key_expr: str, request: Message, reply_type: type[R], *, timeout_s: float = 2.0
    ) -> R | Error:
        """Send ``request`` and return the first valid reply, or the Error reply.

        Raises:
            QueryTimeout: No reply within ``timeout_s``.
        """
        replies = self.session.get(
            key_expr,
            payload=codec.encode(request),
            encoding=encoding_of(type(request)),
            timeout=timeout_s,
        )
        error: Error | None = None
        for reply in replies:
            if reply.ok is not None:
                sample = reply.ok
                schema = codec.schema_of_encoding(str(sample.encoding))
                try:
                    return codec.decode(
                        sample.payload.to_bytes(), reply_type, schema=schema, key_expr=key_expr
                    )
                except MessageError as exc:
                    self.rejects.reject(key_expr, exc.message)
                    error = Error(code=ErrorCode.MALFORMED_REPLY.value, message=exc.message)
            else:
                err = reply.err
                raw = err.payload.to_bytes()
                if codec.schema_of_encoding(str(err.encoding)) != Error.schema_name:
                    if raw == b"Timeout":  # zenoh's own end-of-query marker
                        continue
                    error = Error(
                        code=ErrorCode.REMOTE.value, message=raw.decode("utf-8", "replace")[:4000]
                    )
                    continue
                try:
                    error = codec.decode(raw, Error, key_expr=key_expr)
                except MessageError as exc:
                    self.rejects.reject(key_expr, exc.message)
                    error = Error(code=ErrorCode.MALFORMED_REPLY.value, message=exc.message)
        if error is not None:
            return error
        raise QueryTimeout(key_expr, timeout_s)

    def query_raw(
        self, key_expr: str, payload: bytes, encoding: str | None, *, timeout_s: float = 2.0
    ) -> list[tuple[bool, bytes, str]]:
        """Send raw bytes as a query (fault injection, tools); returns (ok, payload, encoding) per reply."""
        kwargs: dict[str, Any] = {"payload": payload, "timeout": timeout_s}
        if encoding is not None:
            kwargs["encoding"] = zenoh.Encoding(encoding)
        out = []
        for reply in self.session.get(key_expr, **kwargs):
            if reply.ok is not None:
                out.append((True, reply.ok.payload.to_bytes(), str(reply.ok.encoding)))
            else:
                raw = reply.err.payload.to_bytes()
                if (
                    raw == b"Timeout"
                    and codec.schema_of_encoding(str(reply.err.encoding)) != Error.schema_name
                ):
                    continue
                out.append((False, raw, str(reply.err.encoding)))
        return out

    def call(
        self, key_expr: str, request: Message, reply_type: type[R], *, timeout_s: float = 2.0
    ) -> R:
        """Like :meth:`query` but raises :class:`RemoteError` on an Error reply."""
        result = self.query(key_expr, request, reply_type, timeout_s=timeout_s)
        if isinstance(result, Error) and reply_type is not Error:
            raise RemoteError(key_expr, result.code, result.message, result.hint)
        return result  # type: ignore[return-value]

    # -- connectivity
    def connected(self) -> int:
        """How many peers and routers this session has a link to right now."""
        info = self.session.info
        return len(list(info.peers_zid())) + len(list(info.routers_zid()))

    def wait_connected(self, timeout_s: float, *, settle_s: float = 0.2) -> bool:
        """Block until the session has a link to a peer or router (at most ``timeout_s``).

        Then ``settle_s`` more so the other side's declarations (queryables, subscribers) have
        arrived and the first query or put is routed; returns whether a link came up.
        """
        deadline = time.monotonic() + timeout_s
        while not self.connected():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)
        time.sleep(settle_s)
        return True

    # -- liveliness
    @property
    def session_id(self) -> str:
        """The Zenoh id of this session (hex), as publisher tokens carry it."""
        if self._zid is None:
            self._zid = str(self.session.info.zid())
        return self._zid

    def _declare_publisher_token(
        self, key_expr: str, message_type: type[Message]
    ) -> zenoh.LivelinessToken | None:
        """The liveliness token announcing a typed publisher (see :meth:`Keys.publisher_token`).

        None for a key outside the prefix (not part of the stack) or a concrete key Zenoh refuses as
        a token.
        """
        head = self.config.prefix + "/"
        if not key_expr.startswith(head) or "*" in key_expr or "$" in key_expr:
            return None
        token_key = Keys(self.config.prefix).publisher_token(
            self.session_id, message_type.schema_name, key_expr[len(head) :]
        )
        try:
            return self.session.liveliness().declare_token(token_key)
        except zenoh.ZError as exc:  # e.g. a publisher key with an '@' chunk
            log.debug("no publisher token for %s: %s", key_expr, exc)
            return None

    def liveliness_keys(self, key_expr: str, *, timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens alive now matching ``key_expr``.

        A liveliness query: every reachable session answers; waits at most ``timeout_s``.
        """
        keys = []
        for reply in self.session.liveliness().get(key_expr, timeout=timeout_s):
            if reply.ok is not None:
                keys.append(str(reply.ok.key_expr))
        return sorted(set(keys))

    def liveliness_token(self, key_expr: str) -> zenoh.LivelinessToken:
        """Declare a liveliness token (alive while this session is)."""
        token = self.session.liveliness().declare_token(key_expr)
        self._closables.append(token)
        return token

    def liveliness_watcher(self, key_expr: str) -> LivelinessWatcher:
        """Watch tokens matching ``key_expr`` (already-alive ones are reported too)."""
        watcher = LivelinessWatcher(self, key_expr)
        self._closables.append(watcher)
        return watcher

    # -- lifecycle
    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for item in reversed(self._closables):
            try:
                if hasattr(item, "close"):
                    item.close()
                else:
                    item.undeclare()
            except Exception:
                pass
        self.alarms.close()
        with contextlib.suppress(Exception):
            self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
