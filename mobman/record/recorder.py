"""The recording loop.

Subscribe to key expressions, validate every sample, write its payload bytes exactly as received to
MCAP in receive-time order, count lost messages and gaps per channel (:mod:`mobman.record.lost`),
flush periodically.
"""

from __future__ import annotations

import bisect
import logging
import math
import re
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mobman import CONFIG_DIR, ROBOTS_DIR
from mobman.bus import MAX_PAYLOAD_BYTES, Bus
from mobman.errors import ConfigError, MessageError
from mobman.msgs import ActivityEvent, BasePose, JointState, codec, type_for_schema
from mobman.record.lost import ChannelCounter, LossCounter
from mobman.record.writer import Attachment, McapRecordWriter, attachment_from_file
from mobman.viz import foxglove
from mobman.viz.link_frames import DEFAULT_RATE_HZ, LinkFrameStream, link_topic

log = logging.getLogger("mobman.record")

#: When nothing is waiting, the recording loop sleeps at least this long before looking again [s]
#: (receive times come from the Zenoh timestamps stamped on arrival, so they do not depend on it).
IDLE_POLL_S = 0.005
#: … and at most this long [s]: each wake-up of the process costs more CPU than the samples it
#: finds (twil_wam lockstep, recorder CPU per simulated tick: ~520 µs polling every 5 ms,
#: ~480 µs every 20 ms, ~430 µs every 50 ms), so it sleeps as long as the stream allows.
MAX_IDLE_POLL_S = 0.05
#: The stream allows a sleep in which about this many samples arrive: half of the 256 that
#: Zenoh's default subscriber channel holds (beyond it Zenoh's receiving thread waits, which
#: loses nothing but holds back the senders).
IDLE_BACKLOG_SAMPLES = 128


#: Samples of several subscribers are merged in receive-time order, holding back those stamped
#: within this long before a drain [ns] (the time between a sample's stamp and its append).
MERGE_HOLD_BACK_NS = 2_000_000


def _receive_ns(item: tuple[int, int, Any]) -> int:
    return item[0]


def idle_period_s(samples_per_s: float) -> float:
    """How long the recording loop sleeps when caught up, at a stream of ``samples_per_s``.

    :data:`IDLE_BACKLOG_SAMPLES` worth, within [:data:`IDLE_POLL_S`, :data:`MAX_IDLE_POLL_S`].
    """
    if samples_per_s <= 0.0:
        return MAX_IDLE_POLL_S
    return min(MAX_IDLE_POLL_S, max(IDLE_POLL_S, IDLE_BACKLOG_SAMPLES / samples_per_s))


@dataclass(frozen=True, slots=True)
class RawReceived:
    """A validated sample together with its payload bytes as received.

    Attributes:
        key_expr: Key expression.
        schema_name: Schema name from the sample's encoding.
        payload: Bytes as received.
        message: The decoded, validated message.
        receive_wall_ns: Receive time [ns since the Unix epoch] (see :class:`RawSubscriber`).
    """

    key_expr: str
    schema_name: str
    payload: bytes
    message: Any
    receive_wall_ns: int


#: Zenoh configuration entries of the recorder's session: with timestamping on, the session's
#: hybrid logical clock stamps every sample as it arrives (in Zenoh's receiving thread, no
#: Python), which gives the receive time without running Python per message.
RECEIVE_TIMESTAMPING: dict[str, object] = {"timestamping/enabled": True}


class RawSubscriber:
    """A queue subscriber that keeps the raw payload of every sample and validates it as any registered type.

    Samples wait in Zenoh's own FIFO channel (the session's default handler, 256 samples; when
    it is full Zenoh's receiving thread waits, so a sample is never dropped) and are taken in
    batches by the consumer's thread: no Python runs per message on Zenoh's threads and nothing
    is woken per message. Decoding and validation happen in the consumer's thread; invalid
    samples are rejected and counted in the bus's reject counter.

    Receive time: the sample's Zenoh timestamp when it has one — stamped on arrival by this
    session's clock when the bus was opened with :data:`RECEIVE_TIMESTAMPING` (as the recorder
    service does; a router on the way that timestamps stamps it first, earlier by that hop's
    latency) — else the wall-clock time the consumer took it from the channel (late by up to a
    poll period; logged once).
    """

    def __init__(self, bus: Bus, key_expr: str, depth: int = 2_000_000) -> None:
        self.key_expr = key_expr
        self.depth = (
            depth  # kept for callers; Zenoh's channel bounds the backlog (backpressure, not drops)
        )
        self._rejects = bus.rejects
        self.received = 0
        self.accepted = 0
        self.dropped = 0
        self.untimestamped = 0
        self._subscriber = bus.raw_subscriber(key_expr)
        self._take = self._subscriber.take

    def take(self) -> tuple[str, bytes, str, int] | None:
        """The next sample waiting, undecoded: (key, payload, encoding, receive ns), or None."""
        sample = self._take()
        if sample is None:
            return None
        self.received += 1
        return self._stamped(sample)

    def take_all(self) -> list[tuple[str, bytes, str, int]]:
        """Every sample waiting now, undecoded, as :meth:`take` gives them one by one."""
        samples = self._subscriber.take_all()
        self.received += len(samples)
        if any(s[3] is None for s in samples):
            return [self._stamped(s) for s in samples]
        return samples  # type: ignore[return-value]

    def _stamped(self, sample: tuple[str, bytes, str, int | None]) -> tuple[str, bytes, str, int]:
        key_expr, payload, encoding, receive_ns = sample
        if receive_ns is None:
            if not self.untimestamped:
                log.warning(
                    "samples on %s carry no Zenoh timestamp: receive times are the times they were "
                    "taken (open the bus with RECEIVE_TIMESTAMPING)",
                    self.key_expr,
                )
            self.untimestamped += 1
            receive_ns = time.time_ns()
        return key_expr, payload, encoding, receive_ns

    def recv(self, timeout_s: float | None = None) -> RawReceived | None:
        """Next valid sample, or None when none arrives within ``timeout_s`` (polls every ms)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            item = self.take()
            if item is None:
                if self._subscriber.closed or (
                    deadline is not None and time.monotonic() >= deadline
                ):
                    return None
                time.sleep(0.001)
                continue
            decoded = self.decode(item)
            if decoded is not None:
                return decoded

    def decode(self, item: tuple[str, bytes, str, int]) -> RawReceived | None:
        """Validate a taken sample; None (rejected and counted) when invalid."""
        key_expr, payload, encoding, receive_wall_ns = item
        if len(payload) > MAX_PAYLOAD_BYTES:
            self._rejects.reject(
                key_expr, f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}"
            )
            return None
        schema = codec.schema_of_encoding(encoding)
        try:
            message = codec.decode_any(payload, schema, key_expr=key_expr)
        except MessageError as exc:
            self._rejects.reject(key_expr, exc.message)
            return None
        self.accepted += 1
        return RawReceived(key_expr, schema, payload, message, receive_wall_ns)

    def close(self) -> None:
        """Undeclare the subscriber."""
        self._subscriber.close()


class _Route:
    """The recorder's per-(key, encoding) decisions; see :meth:`Recorder._route`."""

    __slots__ = (
        "key",
        "schema_name",
        "message_type",
        "excluded",
        "has_stamp",
        "counter_field",
        "pose_topics",
        "pose_due_ns",
        "links_topic",
        "is_event",
    )

    def __init__(self, key: str, schema_name: str) -> None:
        self.key = key
        self.schema_name = schema_name
        self.message_type: type | None = None
        self.excluded = False
        self.has_stamp = False
        self.counter_field: str | None = None
        self.pose_topics: tuple[str, str] | None = None
        #: The stamp from which the next Foxglove copies of this key's poses are due [ns].
        self.pose_due_ns = -1
        self.links_topic: str | None = None
        self.is_event = False


def default_attachments(extra: Sequence[Path] = ()) -> list[Attachment]:
    """The robots' URDFs, ``config/`` files and any extra files (stack configuration) in use."""
    files = sorted(ROBOTS_DIR.glob("*.urdf")) + sorted(
        p for p in CONFIG_DIR.glob("*") if p.is_file()
    )
    out = [attachment_from_file(p, f"robots/{p.name}") for p in files if p.parent == ROBOTS_DIR]
    out += [attachment_from_file(p, f"config/{p.name}") for p in files if p.parent == CONFIG_DIR]
    out += [attachment_from_file(Path(p), f"config/{Path(p).name}") for p in extra]
    return out


@dataclass
class RecorderStats:
    """Counters of a recording.

    Attributes:
        messages: Messages written (received ones; Foxglove copies not included).
        by_key: Messages per key expression.
        lost: Lost messages per key expression (see :mod:`mobman.record.lost`).
        gaps: Per key expression with gaps (its publisher was gone): (count, ticks).
        excluded: Samples dropped by the exclude pattern.
        rejected: Samples the bus rejected as invalid.
        dropped: Samples dropped because the receive queue was full (0: a full Zenoh channel holds
            back the senders instead of dropping; kept for the file format).
        wall_s: Recording time [s].
    """

    messages: int = 0
    by_key: dict[str, int] = field(default_factory=dict)
    lost: dict[str, int] = field(default_factory=dict)
    gaps: dict[str, tuple[int, int]] = field(default_factory=dict)
    excluded: int = 0
    rejected: int = 0
    dropped: int = 0
    wall_s: float = 0.0

    @property
    def lost_total(self) -> int:
        """All lost messages."""
        return sum(self.lost.values())


class Recorder:
    """Records key expressions of a bus into a :class:`McapRecordWriter`.

    Args:
        bus: Open bus.
        writer: Where messages go.
        key_exprs: Key expressions; relative ones are under the bus prefix (``twil/joint_states``);
            empty = everything under the prefix (``-a``).
        exclude: Regular expression; matching key expressions are not recorded.
        foxglove_copies: Also write BasePose as ``foxglove.PoseInFrame``/``FrameTransform``, the
            per-link ``foxglove.FrameTransform`` of ``links`` and the URDF on ``/robot_description``.
        links: The per-link transforms (default: the ``twil_wam`` robot's at 30 Hz of sim time).
        pose_copies_rate_hz: Foxglove copies of each BasePose key per second of sim time [Hz]
            (None: the link transforms' rate; 0: every pose). The copies feed Foxglove's 3D
            panel, which the link transforms feed at their rate; every pose is in its own
            channel at its full rate whatever this is. At 1 kHz the copies cost the recorder
            about 7 µs per tick of twil_wam.
    """

    def __init__(
        self,
        bus: Bus,
        writer: McapRecordWriter,
        key_exprs: Sequence[str] = (),
        *,
        exclude: str | None = None,
        foxglove_copies: bool = True,
        links: LinkFrameStream | None = None,
        pose_copies_rate_hz: float | None = None,
    ) -> None:
        self.bus = bus
        self.writer = writer
        prefix = bus.prefix + "/"
        keys = [
            k if k.startswith(prefix) or k == bus.prefix else bus.key(k) for k in key_exprs
        ] or [bus.key("**")]
        self.key_exprs = keys
        self.exclude = re.compile(exclude) if exclude else None
        self.foxglove_copies = foxglove_copies
        self.links = (links or LinkFrameStream.for_world("twil_wam")) if foxglove_copies else None
        self._base_height_m = self.links.base_height_m if self.links is not None else 0.0
        if pose_copies_rate_hz is None:
            pose_copies_rate_hz = self.links.rate_hz if self.links is not None else DEFAULT_RATE_HZ
        if not math.isfinite(pose_copies_rate_hz) or pose_copies_rate_hz < 0:
            raise ConfigError(
                "pose_copies_rate_hz", "a rate >= 0 [Hz] (0: every pose)", pose_copies_rate_hz
            )
        #: Period of the Foxglove pose copies [ns] (0: every pose).
        self._pose_period_ns = round(1e9 / pose_copies_rate_hz) if pose_copies_rate_hz > 0 else 0
        self._description_part = -1
        self.lost = LossCounter()
        self._held_back: list[tuple[int, int, tuple[str, bytes, str, int]]] = []
        self._final = False
        self.stats = RecorderStats()
        self.subscribers = [RawSubscriber(bus, k) for k in keys]
        self._routes: dict[tuple[str, str], _Route] = {}
        self._idle_s = IDLE_POLL_S
        self._rate_n = 0
        self._rate_t0 = time.monotonic()

    def _route(self, key: str, encoding: str) -> _Route:
        """What to do with samples of ``key`` carrying ``encoding`` (computed once per pair)."""
        route = _Route(key, codec.schema_of_encoding(encoding))
        route.excluded = self.exclude is not None and self.exclude.search(key) is not None
        message_type = type_for_schema(route.schema_name)
        route.message_type = message_type
        if message_type is not None:
            fields = message_type.__struct_fields__
            route.has_stamp = "stamp_ns" in fields
            route.counter_field = "seq" if "seq" in fields else "tick" if "tick" in fields else None
            route.is_event = message_type is ActivityEvent
            if self.foxglove_copies and message_type is BasePose:
                route.pose_topics = foxglove.derived_topics(key)
            if self.links is not None and message_type in (JointState, BasePose):
                route.links_topic = link_topic(key)
        self._routes[(key, encoding)] = route
        return route

    def _write_pose_copies(
        self, route: _Route, pose: BasePose, log_ns: int, publish_ns: int
    ) -> None:
        """The Foxglove copies of ``pose`` when due (every pose with a period of 0)."""
        period = self._pose_period_ns
        if period:
            stamp = pose.stamp_ns
            # due, or the sim time went back (a reset): copies again from there
            if stamp < route.pose_due_ns and stamp >= route.pose_due_ns - period:
                return
            route.pose_due_ns = (stamp // period + 1) * period
        key, topics = route.key, route.pose_topics
        assert topics is not None
        pose_in_frame, frame_transform = foxglove.pose_copies(pose, self._base_height_m)
        self.writer.write(topics[0], foxglove.POSE_IN_FRAME, pose_in_frame, log_ns, publish_ns, key)
        self.writer.write(
            topics[1], foxglove.FRAME_TRANSFORM, frame_transform, log_ns, publish_ns, key
        )

    def _write_links(self, key: str, topic: str, message: Any, log_ns: int) -> None:
        """The per-link transforms ``message`` gives (when due), after the URDF once per file part."""
        links = self.links
        assert links is not None
        transforms = links.add(message)
        if not transforms:
            return
        if self._description_part != len(self.writer.paths):
            self._description_part = len(self.writer.paths)
            self.writer.write(
                foxglove.ROBOT_DESCRIPTION_TOPIC,
                foxglove.ROBOT_DESCRIPTION,
                foxglove.robot_description(links.kinematics.urdf_xml),
                log_ns,
                log_ns,
                f"robots/{Path(links.kinematics.source).name}",
            )
        write = self.writer.write
        for t in transforms:
            write(topic, foxglove.FRAME_TRANSFORM, t.payload, log_ns, t.stamp_ns, key)

    def pump(self, timeout_s: float = 0.05) -> int:
        """Write everything waiting.

        If nothing was, sleep up to ``timeout_s`` (at most :func:`idle_period_s` of the recent
        sample rate) first and write what arrived meanwhile. Flush if due.

        The recorder never blocks on its channels: Zenoh's receiving threads only append to
        them (no thread is waiting to be woken), so a 1 kHz stream costs one wake-up of this
        thread per poll period instead of one per message.
        """
        n = self._drain()
        if n == 0 and timeout_s > 0:
            time.sleep(min(timeout_s, self._idle_s))
            n = self._drain()
        self._rate_n += n
        now = time.monotonic()
        if now - self._rate_t0 >= 0.1:  # re-estimate the rate (and the sleep) every 100 ms
            self._idle_s = idle_period_s(self._rate_n / (now - self._rate_t0))
            self._rate_n, self._rate_t0 = 0, now
        self.writer.maybe_flush()
        return n

    def _batches(self) -> Iterator[tuple[RawSubscriber, Iterable[tuple[str, bytes, str, int]]]]:
        """The samples waiting, in receive-time order, as runs of one subscriber's samples.

        One subscriber's channel is in arrival order already (its samples go as they come);
        several subscribers' (``mobman bag record`` with several key expressions) are merged by
        receive time, so the file is in log-time order across channels too.
        """
        subscribers = self.subscribers
        if len(subscribers) == 1:
            sub = subscribers[0]
            while batch := sub.take_all():  # what came meanwhile too, as one take did
                yield sub, batch
            return
        # A sample is stamped on arrival and then appended to its subscriber's channel, and the
        # channels are read one after the other: one stamped before the cut-off is in its channel
        # by now; later ones wait for the next drain (all of them at the end), so no sample can
        # come after a later-stamped one of another subscriber.
        cutoff_ns = time.time_ns() - MERGE_HOLD_BACK_NS
        taken = self._held_back
        for i, sub in enumerate(subscribers):
            taken.extend((raw[3], i, raw) for raw in sub.take_all())
        taken.sort(key=_receive_ns)
        split = (
            len(taken) if self._final else bisect.bisect_right(taken, cutoff_ns, key=_receive_ns)
        )
        self._held_back = taken[split:]
        run: list[tuple[str, bytes, str, int]] = []
        run_i = -1
        for _, i, raw in taken[:split]:
            if i != run_i and run:
                yield subscribers[run_i], run
                run = []
            run_i = i
            run.append(raw)
        if run:
            yield subscribers[run_i], run

    def _drain(self) -> int:
        """Validate and write every sample waiting; returns how many were taken.

        The per-sample work is what a 1 kHz stream of several keys pays in this thread, so the
        per-key decisions (schema, type, exclusion, stamp and counter fields, Foxglove topics)
        are made once per (key, encoding) in :meth:`_route`.
        """
        n = 0
        routes = self._routes
        write = self.writer.write
        stats = self.stats
        by_key = stats.by_key
        lost_channels = self.lost.channels
        rejects = self.bus.rejects
        for sub, batch in self._batches():
            for raw in batch:
                n += 1
                if n % 4096 == 0:
                    self.writer.maybe_flush()
                key, payload, encoding, receive_ns = raw
                route = routes.get((key, encoding))
                if route is None:
                    route = self._route(key, encoding)
                if route.excluded:
                    stats.excluded += 1
                    continue
                if len(payload) > MAX_PAYLOAD_BYTES:
                    rejects.reject(
                        key, f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}"
                    )
                    continue
                if route.message_type is None:
                    rejects.reject(key, f"unknown schema {route.schema_name!r}")
                    continue
                try:
                    message: Any = codec.decode(payload, route.message_type, key_expr=key)
                except MessageError as exc:
                    rejects.reject(key, exc.message)
                    continue
                sub.accepted += 1
                publish_ns = message.stamp_ns if route.has_stamp else receive_ns
                write(key, route.schema_name, payload, receive_ns, publish_ns)
                by_key[key] = by_key.get(key, 0) + 1
                stats.messages += 1
                if route.counter_field is not None:
                    value = getattr(message, route.counter_field)
                    if route.is_event:
                        self.lost.add_event(key, message, receive_ns)
                    elif value is not None and value >= 0:
                        counter = lost_channels.get(key)
                        if counter is None:
                            counter = lost_channels[key] = ChannelCounter()
                        counter.add(value, receive_ns)
                if route.pose_topics is not None:
                    self._write_pose_copies(route, message, receive_ns, publish_ns)
                if route.links_topic is not None:
                    self._write_links(key, route.links_topic, message, receive_ns)
        return n

    def run(
        self, stop: threading.Event, *, duration_s: float = 0.0, max_messages: int = 0
    ) -> RecorderStats:
        """Record until ``stop`` is set (or ``duration_s`` passed, or ``max_messages`` written)."""
        start = time.monotonic()
        while not stop.is_set():
            self.pump(0.05)
            if duration_s and time.monotonic() - start >= duration_s:
                break
            if max_messages and self.stats.messages >= max_messages:
                break
        self._final = True  # the last drain holds nothing back
        self.pump(0.0)
        self.stats.wall_s = time.monotonic() - start
        return self.update_stats()

    def update_stats(self) -> RecorderStats:
        """Refresh the lost/rejected/dropped counters."""
        report = self.lost.report()
        self.stats.lost = {k: v.lost for k, v in report.items()}
        self.stats.gaps = {k: (len(v.gaps), v.gap_ticks) for k, v in report.items() if v.gaps}
        self.stats.rejected = self.bus.rejects.total
        self.stats.dropped = sum(s.dropped for s in self.subscribers)
        return self.stats

    def final_metadata(self) -> dict[str, dict[str, str]]:
        """Metadata records written at a clean end."""
        s = self.update_stats()
        return {
            "mobman.lost": {k: str(v) for k, v in s.lost.items()},
            "mobman.gaps": {
                k: f"{count} gaps, {ticks} ticks" for k, (count, ticks) in s.gaps.items()
            },
            "mobman.counts": {
                **{k: str(v) for k, v in sorted(s.by_key.items())},
                "_total": str(s.messages),
                "_rejected": str(s.rejected),
                "_dropped": str(s.dropped),
                "_excluded": str(s.excluded),
            },
        }

    def close(self) -> list[Path]:
        """Finish the file(s) with the final counts."""
        if self._held_back:
            self._final = True
            self._drain()
        for sub in self.subscribers:
            sub.close()
        return self.writer.close(self.final_metadata())


def recording_metadata(bus: Bus, key_exprs: Sequence[str]) -> dict[str, str]:
    """The ``mobman.recording`` metadata: prefix, key expressions, start time, versions."""
    import mobman

    return {
        "prefix": bus.prefix,
        "key_exprs": ",".join(key_exprs),
        "start_wall_ns": str(time.time_ns()),
        "mobman_version": mobman.__version__,
        "log_time": "receive time, ns since the Unix epoch",
        "publish_time": "message stamp_ns (simulation time) when present, else receive time",
    }


__all__ = [
    "Recorder",
    "RecorderStats",
    "RawSubscriber",
    "RawReceived",
    "default_attachments",
    "recording_metadata",
    "RECEIVE_TIMESTAMPING",
    "idle_period_s",
]


def run_recording(
    bus: Bus,
    output: str | Path,
    key_exprs: Sequence[str] = (),
    *,
    exclude: str | None = None,
    split_size_bytes: int = 0,
    split_duration_s: float = 0.0,
    flush_period_s: float = 0.5,
    compression: str = "zstd",
    extra_attachments: Sequence[Path] = (),
    stop: threading.Event | None = None,
    duration_s: float = 0.0,
    max_messages: int = 0,
    ready: Callable[[Recorder], None] | None = None,
    world: str | Path = "twil_wam",
    urdf: str | Path | None = None,
    tf_rate_hz: float = DEFAULT_RATE_HZ,
    pose_copies_rate_hz: float | None = None,
) -> tuple[RecorderStats, list[Path]]:
    """Record until ``stop`` (or the limits).

    The body of ``mobman bag record`` and of the ``recorder`` service. Declares the liveliness token
    ``<prefix>/alive/recorder``.

    ``world`` (a robot file, packaged name or path: the URDF the simulator loads for it, or
    ``urdf``) and ``tf_rate_hz`` [Hz of simulation time] make the per-link Foxglove transforms
    (:meth:`mobman.viz.link_frames.LinkFrameStream.for_world`); ``pose_copies_rate_hz`` is
    :class:`Recorder`'s.

    Returns:
        The counters and the files written.

    Raises:
        ConfigError: ``world`` is no robot file that loads.
    """
    stop = stop or threading.Event()
    keys = list(key_exprs)
    links = LinkFrameStream.for_world(world, urdf=urdf, rate_hz=tf_rate_hz)
    writer = McapRecordWriter(
        output,
        split_size_bytes=split_size_bytes,
        split_duration_s=split_duration_s,
        flush_period_s=flush_period_s,
        compression=compression,
        attachments=default_attachments(extra_attachments),
        metadata=recording_metadata(bus, keys or [bus.key("**")]),
    )
    recorder = Recorder(
        bus, writer, keys, exclude=exclude, links=links, pose_copies_rate_hz=pose_copies_rate_hz
    )
    bus.liveliness_token(bus.key("alive", "recorder"))
    if ready is not None:
        ready(recorder)
    try:
        stats = recorder.run(stop, duration_s=duration_s, max_messages=max_messages)
    finally:
        paths = recorder.close()
    return stats, paths


__all__ += ["run_recording"]
