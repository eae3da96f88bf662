"""The replay loop: publish a recording back onto Zenoh with its recorded timing.

Controls are queries under ``<prefix>/player/<verb>`` (pause, resume, toggle, step, burst, seek,
set_rate, get_rate, status, stop).

The player is a component (:mod:`mobman.runtime.component`): the controls are answered on its
dispatch's worker (``step`` and ``burst``, which wait for the loop to publish, on its pool).

Timing: message i is due at ``anchor_wall + (log_time_i - anchor_log) / rate``; pausing,
resuming, seeking and changing the rate move the anchor so playback never jumps. The loop
sleeps until shortly before a message is due and spins the last fraction of a millisecond.
Payloads go out byte for byte as recorded, with the encoding ``application/json;<schema>``.
Channels the recorder derived (Foxglove copies) are not published.

From the shell: ``mobman bag pause|resume|step|seek T|rate [R]|status`` (:func:`control_player`;
``step`` publishes the next single message of a paused player).
"""

from __future__ import annotations

import bisect
import logging
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mobman.bus import Bus, Keys, Publisher
from mobman.errors import BusError, MobmanError, QueryTimeout, RemoteError
from mobman.msgs import (
    BurstRequest,
    Clock,
    Empty,
    Message,
    PlayerStatus,
    SeekRequest,
    SetRateRequest,
    codec,
    type_for_schema,
)
from mobman.record.reader import RecordedMessage, read_attachment, read_messages, recording_parts
from mobman.record.writer import RecordingError
from mobman.runtime.component import ComponentBase, Query

log = logging.getLogger("mobman.player")

#: Control verbs and their request types.
VERBS: dict[str, type[Message]] = {
    "pause": Empty,
    "resume": Empty,
    "toggle": Empty,
    "step": Empty,
    "burst": BurstRequest,
    "seek": SeekRequest,
    "set_rate": SetRateRequest,
    "get_rate": Empty,
    "status": Empty,
    "stop": Empty,
}
#: The loop sleeps until this long before a message is due, then spins [s].
SPIN_S = 0.0005


def keyexpr_regex(key_expr: str) -> re.Pattern[str]:
    """A regular expression matching the keys a Zenoh key expression denotes.

    ``*`` = one chunk, ``**`` = any number of chunks, including none.
    """
    chunks = key_expr.split("/")
    pattern = ""
    for i, chunk in enumerate(chunks):
        if chunk == "**":
            if len(chunks) == 1:
                pattern = ".*"
            elif i == 0:
                pattern += "(?:.*/)?"
            else:
                pattern += "(?:/.*)?"
            continue
        sep = "/" if i > 0 and chunks[i - 1] != "**" else ""
        if i > 1 and chunks[i - 1] == "**":
            sep = "/"
        pattern += sep + re.escape(chunk).replace(r"\*", "[^/]*")
    return re.compile("^" + pattern + "$")


def _compile_filters(key_exprs: Sequence[str]) -> list[re.Pattern[str]]:
    return [keyexpr_regex(k) for k in key_exprs]


@dataclass
class PlayerOptions:
    """How to play a recording.

    Attributes:
        rate: Playback speed (1 = recorded timing).
        loop: Start over at the end.
        start_offset_s: Start this far into the recording [s].
        until_s: Stop at this offset from the recording's start [s] (0 = the end).
        topics: Play only key expressions matching these (relative to the recorded prefix or
            absolute); empty = all.
        exclude: Regular expression of keys not to play.
        start_paused: Wait for ``resume`` (or ``step``) before playing.
        clock_hz: Publish a Clock of the playback position on ``<prefix>/player/clock`` at this rate (0 = no).
        delay_s: Wait this long after declaring the publishers (subscriptions propagate).
    """

    rate: float = 1.0
    loop: bool = False
    start_offset_s: float = 0.0
    until_s: float = 0.0
    topics: Sequence[str] = ()
    exclude: str | None = None
    start_paused: bool = False
    clock_hz: float = 0.0
    delay_s: float = 0.3


class Player(ComponentBase):
    """Plays one recording onto a bus (a component: its controls are queries, :meth:`run` the loop).

    Args:
        bus: Open bus; messages are published under its prefix (the recorded prefix is remapped).
        path: Recording (first file).
        options: Playback options.
        on_progress: Called as ``on_progress(played, total, position_s)`` about 10 times a second.
    """

    name = "player"

    def __init__(
        self,
        bus: Bus,
        path: str | Path,
        options: PlayerOptions | None = None,
        on_progress: Callable[[int, int, float], None] | None = None,
    ) -> None:
        self.bus = bus
        self.options = options = options or PlayerOptions()
        if not options.rate > 0:
            raise RecordingError(f"rate {options.rate} is not positive", hint="give --rate > 0")
        self.path = Path(path)
        recorded_prefix = self._recorded_prefix()
        filters = _compile_filters(
            [
                t if t.startswith(recorded_prefix + "/") else f"{recorded_prefix}/{t}"
                for t in options.topics
            ]
        )
        exclude = re.compile(options.exclude) if options.exclude else None
        messages: list[RecordedMessage] = []
        for m in read_messages(self.path, include_derived=False):
            if filters and not any(f.match(m.key_expr) for f in filters):
                continue
            if exclude is not None and exclude.search(m.key_expr):
                continue
            if type_for_schema(m.schema_name) is None:
                continue
            messages.append(m)
        self.messages = messages
        self.log_times = [m.log_time_ns for m in messages]
        self.start_log_ns = self.log_times[0] if messages else 0
        self.end_log_ns = self.log_times[-1] if messages else 0
        if options.until_s:
            self._end_index = bisect.bisect_right(
                self.log_times, self.start_log_ns + int(options.until_s * 1e9)
            )
        else:
            self._end_index = len(messages)
        self._first_index = bisect.bisect_left(
            self.log_times, self.start_log_ns + int(options.start_offset_s * 1e9)
        )
        # publishers (remap the recorded prefix to the bus's)
        self._publishers: dict[str, Publisher] = {}  # type: ignore[type-arg]
        self._targets: list[Publisher] = []  # type: ignore[type-arg]
        self._encodings: list[str] = []
        for m in messages:
            pub = self._publishers.get(m.key_expr)
            if pub is None:
                key = m.key_expr
                if (
                    recorded_prefix
                    and key.startswith(recorded_prefix + "/")
                    and recorded_prefix != bus.prefix
                ):
                    key = bus.prefix + key[len(recorded_prefix) :]
                message_type = type_for_schema(m.schema_name)
                assert message_type is not None
                # express: no batching, so recorded timing survives; the bus publishes with BLOCK (never drops)
                pub = self._publishers[m.key_expr] = bus.publisher(key, message_type, express=True)
            self._targets.append(pub)
            self._encodings.append(codec.encoding_for(pub.message_type))
        self.keys = Keys(bus.prefix)
        self._clock_pub = (
            bus.publisher(self.keys.player("clock"), Clock, express=True)
            if options.clock_hz
            else None
        )
        # state (guarded by _cond)
        self._cond = threading.Condition()
        self.index = self._first_index
        self.rate = options.rate
        self.paused = options.start_paused
        self.played = 0
        self._pending_steps = 0
        self._anchor_wall = 0.0
        self._anchor_log = self.log_times[self.index] if self.index < len(messages) else 0
        self._stop = threading.Event()
        self.on_progress = on_progress
        self.finished = threading.Event()
        self.open_queries(bus, self.keys.player)

    def _recorded_prefix(self) -> str:
        from mcap.reader import make_reader

        from mobman.record.reader import is_finished

        first = recording_parts(self.path)[0]
        if is_finished(first):
            with open(first, "rb") as f:
                for meta in make_reader(f).iter_metadata():
                    if meta.name == "mobman.recording" and "prefix" in meta.metadata:
                        return meta.metadata["prefix"]
        for m in read_messages(self.path, include_derived=False):
            return m.key_expr.split("/", 1)[0]
        return ""

    # -- status and controls (called from query worker threads)
    def _position_s_locked(self) -> float:
        if self.index >= len(self.log_times):
            return (self.end_log_ns - self.start_log_ns) * 1e-9
        return (self.log_times[self.index] - self.start_log_ns) * 1e-9

    def status(self, ok: bool = True, message: str = "") -> PlayerStatus:
        """The player's state now."""
        with self._cond:
            return PlayerStatus(
                ok=ok,
                message=message,
                paused=self.paused,
                rate=self.rate,
                position_s=self._position_s_locked(),
                duration_s=(self.end_log_ns - self.start_log_ns) * 1e-9,
                played=self.played,
                file=str(self.path.resolve()),
                loop=self.options.loop,
            )

    def _rebase_locked(self) -> None:
        self._anchor_wall = time.monotonic()
        self._anchor_log = (
            self.log_times[self.index] if self.index < len(self.log_times) else self.end_log_ns
        )

    def pause(self) -> None:
        """Stop publishing until :meth:`resume`."""
        with self._cond:
            self.paused = True
            self._cond.notify_all()

    def resume(self) -> None:
        """Continue from the next message, with the recorded spacing from now on."""
        with self._cond:
            if self.paused:
                self.paused = False
                self._rebase_locked()
            self._cond.notify_all()

    def step(self, n: int = 1, timeout_s: float = 10.0) -> bool:
        """While paused, publish the next ``n`` messages now; True once they went out."""
        with self._cond:
            if not self.paused:
                return False
            self._pending_steps += n
            self._cond.notify_all()
            deadline = time.monotonic() + timeout_s
            while self._pending_steps > 0 and not self._stop.is_set():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(remaining)
            return True

    def seek(self, time_s: float) -> None:
        """Continue from the first message at or after ``time_s`` from the recording's start."""
        with self._cond:
            self.index = bisect.bisect_left(self.log_times, self.start_log_ns + int(time_s * 1e9))
            self._rebase_locked()
            self._cond.notify_all()

    def set_rate(self, rate: float) -> None:
        """Change the playback speed without a jump."""
        with self._cond:
            if not self.paused:
                now = time.monotonic()
                self._anchor_log = self._anchor_log + int(
                    (now - self._anchor_wall) * self.rate * 1e9
                )
                self._anchor_wall = now
            self.rate = rate
            self._cond.notify_all()

    def stop(self) -> None:
        """End playback."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()

    # -- the queries (on the dispatch's worker; step and burst on its pool)
    def queries(self) -> Sequence[Query[Any]]:
        """The control verbs; each answers the status after the control."""

        def control(verb: str, action: Callable[[Any], None]) -> Callable[[Any], Message]:
            def handle(request: Any) -> Message:
                action(request)
                return self.status(True, verb)

            return handle

        def stepping(verb: str) -> Callable[[Any], Message]:
            def handle(request: Any) -> Message:
                n = request.n if isinstance(request, BurstRequest) else 1
                if not self.paused:
                    return self.status(False, f"{verb} needs a paused player (pause first)")
                if not self.step(n):
                    return self.status(False, f"{verb} did not complete")
                return self.status(True, verb)

            return handle

        def toggle(_: Any) -> None:
            self.resume() if self.paused else self.pause()

        handlers: dict[str, Callable[[Any], Message]] = {
            "pause": control("pause", lambda _: self.pause()),
            "resume": control("resume", lambda _: self.resume()),
            "toggle": control("toggle", toggle),
            "step": stepping("step"),
            "burst": stepping("burst"),
            "seek": control("seek", lambda r: self.seek(r.time_s)),
            "set_rate": control("set_rate", lambda r: self.set_rate(r.rate)),
            "get_rate": control("get_rate", lambda _: None),
            "status": control("status", lambda _: None),
            "stop": control("stop", lambda _: self.stop()),
        }
        return [
            Query(verb, request_type, handlers[verb], blocks=verb in ("step", "burst"))
            for verb, request_type in VERBS.items()
        ]

    # -- the loop
    def run(self, stop: threading.Event | None = None) -> int:
        """Play until the end, :meth:`stop` or ``stop`` set; returns the messages published."""
        if self.options.delay_s:
            time.sleep(self.options.delay_s)
        with self._cond:
            self._rebase_locked()
        last_progress = 0.0
        clock_period = 1.0 / self.options.clock_hz if self.options.clock_hz else 0.0
        next_clock = 0.0
        own = self._stop.is_set

        def ended() -> bool:
            return own() or (stop is not None and stop.is_set())

        try:
            while not ended():
                with self._cond:
                    if self.index >= self._end_index:
                        if self.options.loop and self._end_index > self._first_index:
                            self.index = self._first_index
                            self._rebase_locked()
                            continue
                        break
                    if self.paused and self._pending_steps == 0:
                        self._cond.wait(0.05)
                        continue
                    i = self.index
                    stepping = self.paused and self._pending_steps > 0
                    due = (
                        0.0
                        if stepping
                        else self._anchor_wall
                        + (self.log_times[i] - self._anchor_log) * 1e-9 / self.rate
                    )
                now = time.monotonic()
                if not stepping and due - now > SPIN_S:
                    # sleep in slices so controls stay responsive
                    time.sleep(min(due - now - SPIN_S, 0.02))
                    continue
                while not stepping and time.monotonic() < due:
                    pass
                with self._cond:
                    if self.index != i or (
                        self.paused and not stepping
                    ):  # a control moved us meanwhile
                        continue
                    self._targets[i].put_raw(self.messages[i].payload, self._encodings[i])
                    self.index = i + 1
                    self.played += 1
                    if stepping:
                        self._pending_steps -= 1
                        if self._pending_steps == 0:
                            self._rebase_locked()
                        self._cond.notify_all()
                now = time.monotonic()
                if self._clock_pub is not None and now >= next_clock:
                    next_clock = now + clock_period
                    self._clock_pub.put(
                        Clock(
                            tick=self.played,
                            stamp_ns=max(0, self.log_times[i] - self.start_log_ns),
                            period_ns=max(1, int(clock_period * 1e9)),
                            paused=self.paused,
                        )
                    )
                if self.on_progress is not None and now - last_progress > 0.1:
                    last_progress = now
                    self.on_progress(
                        self.played,
                        len(self.messages),
                        (self.log_times[i] - self.start_log_ns) * 1e-9,
                    )
        finally:
            self.finished.set()
            if self.on_progress is not None:
                self.on_progress(self.played, len(self.messages), self.status().position_s)
        return self.played

    def close(self) -> None:
        """Stop and undeclare the queryables."""
        self.stop()
        super().close()


class PlayerNotFound(BusError):
    """Nothing answers the bag player's queries (no ``mobman bag play`` on this bus and prefix)."""

    def __init__(self, key_expr: str, prefix: str) -> None:
        super().__init__(
            f"no bag player answers on '{key_expr}'",
            hint="start one with `mobman bag play FILE` (on the same prefix as this command, "
            f"'{prefix}', and endpoint: --connect/--listen or MOBMAN_CONNECT)",
            key_expr=key_expr,
            prefix=prefix,
        )
        self.key_expr = key_expr


def control_player(
    bus: Bus, verb: str, request: Message | None = None, *, timeout_s: float = 3.0
) -> PlayerStatus:
    """Send one control query to a running player (``<prefix>/player/<verb>``) and return its status.

    Args:
        bus: Open bus on the player's prefix.
        verb: One of :data:`VERBS`.
        request: The verb's request (default ``Empty()``).
        timeout_s: How long to wait for the reply [s].

    Returns:
        The player's status after the control (``ok`` False: it did not take effect, ``message``
        says why).

    Raises:
        PlayerNotFound: No player answered.
        RemoteError: The player answered with an Error (a malformed request).
    """
    if verb not in VERBS:
        raise MobmanError(f"unknown player verb '{verb}'", hint=f"use one of {', '.join(VERBS)}")
    key = Keys(bus.prefix).player(verb)
    try:
        return bus.call(
            key, request if request is not None else Empty(), PlayerStatus, timeout_s=timeout_s
        )
    except QueryTimeout:
        raise PlayerNotFound(key, bus.prefix) from None


def urdf_of_recording(path: str | Path, name: str) -> bytes | None:
    """A URDF attached to a recording (``robots/<name>.urdf``), None if absent."""
    return read_attachment(path, f"robots/{name}.urdf")


__all__ = [
    "Player",
    "PlayerOptions",
    "PlayerNotFound",
    "VERBS",
    "control_player",
    "keyexpr_regex",
    "urdf_of_recording",
    "MobmanError",
    "RemoteError",
]
