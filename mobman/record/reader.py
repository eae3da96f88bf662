"""Reading mobman recordings.

Messages in log-time order, summaries for ``bag info``, and recovery of files a killed recorder
never finished (NonSeekingReader up to the last complete chunk).
"""

from __future__ import annotations

import contextlib
import heapq
import json
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
from mcap.reader import NonSeekingReader, make_reader

from mobman.msgs import ActivityEvent
from mobman.record.lost import ChannelLoss, LossCounter
from mobman.record.writer import RecordingError

_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One recorded message.

    Attributes:
        key_expr: Channel topic (the key expression it arrived on).
        schema_name: Its type (``mobman.JointState``, ``foxglove.PoseInFrame`` …).
        payload: JSON bytes exactly as received.
        log_time_ns: Receive time [ns since the Unix epoch].
        publish_time_ns: Message stamp [ns] (or receive time).
        sequence: Per-channel counter from 1.
        derived: True for channels the recorder derived (Foxglove copies), not received.
    """

    key_expr: str
    schema_name: str
    payload: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    derived: bool = False


def recording_parts(path: str | Path) -> list[Path]:
    """The files of a recording: ``run.mcap`` then its split parts ``run_1.mcap``, ``run_2.mcap`` ….

    Raises:
        RecordingError: ``path`` does not exist.
    """
    first = Path(path)
    if not first.exists():
        raise RecordingError(f"no recording at {first}", hint="give the path of an .mcap file")
    parts = [first]
    i = 1
    while (p := first.with_name(f"{first.stem}_{i}{first.suffix}")).exists():
        parts.append(p)
        i += 1
    return parts


def is_finished(path: str | Path) -> bool:
    """Whether the file ends with a footer and the closing magic (the writer reached finish())."""
    with open(path, "rb") as f:
        f.seek(0, 2)
        size = f.tell()
        if size < 2 * len(_MAGIC):
            return False
        f.seek(size - len(_MAGIC))
        return f.read() == _MAGIC


def _iter_file(
    path: Path,
    topics: Iterable[str] | None,
    stats: dict[str, int] | None,
    log_time_order: bool = False,
) -> Iterator[RecordedMessage]:
    """The messages of one file, in file order or (``log_time_order``) in log-time order.

    Ties stay in file order (a finished file through its chunk index; an unfinished one sorted in
    memory).
    """
    finished = is_finished(path)
    if log_time_order and not finished:
        yield from sorted(_iter_file(path, topics, stats), key=lambda m: m.log_time_ns)
        return
    with open(path, "rb") as f:
        reader = make_reader(f) if finished else NonSeekingReader(f)
        iterator = reader.iter_messages(
            topics=list(topics) if topics is not None else None, log_time_order=log_time_order
        )
        derived_cache: dict[int, bool] = {}
        while True:
            try:
                schema, channel, message = next(iterator)
            except StopIteration:
                return
            except Exception:  # truncated tail of a killed recorder (EOF, struct or CRC errors)
                if stats is not None:
                    stats["truncated"] = stats.get("truncated", 0) + 1
                return
            derived = derived_cache.get(channel.id)
            if derived is None:
                derived = derived_cache[channel.id] = "derived_from" in channel.metadata
            yield RecordedMessage(
                channel.topic,
                schema.name if schema is not None else channel.metadata.get("message_type", ""),
                message.data,
                message.log_time,
                message.publish_time,
                message.sequence,
                derived,
            )


def read_messages(
    path: str | Path, *, topics: Iterable[str] | None = None, include_derived: bool = True
) -> Iterator[RecordedMessage]:
    """Every message of a recording (all its parts) in log-time (receive-time) order.

    The recorder writes in receive order, but nothing here relies on it: each part is read in
    log-time order (a finished file through its chunk index, an unfinished one — recorder killed
    — up to its last complete record and sorted) and the parts are merged by log time; messages
    with the same log time keep their file order.

    Args:
        path: First file of the recording.
        topics: Only these channel topics (None = all).
        include_derived: Also the Foxglove copies the recorder derived.
    """
    parts = [_iter_file(part, topics, None, log_time_order=True) for part in recording_parts(path)]
    for msg in parts[0] if len(parts) == 1 else heapq.merge(*parts, key=lambda m: m.log_time_ns):
        if include_derived or not msg.derived:
            yield msg


@dataclass
class ChannelInfo:
    """Per-channel summary.

    Attributes:
        key_expr: Topic.
        schema_name: Message type.
        count: Messages.
        rate_hz: Mean rate over the channel's own span [Hz].
        lost: Lost messages (see :mod:`mobman.record.lost`), -1 when the channel carries no counter.
        derived: A Foxglove copy made by the recorder.
        loss: The full verdict (period, gaps, inactive stretches), None without a counter.
    """

    key_expr: str
    schema_name: str
    count: int = 0
    rate_hz: float = 0.0
    lost: int = -1
    derived: bool = False
    first_ns: int = 0
    last_ns: int = 0
    loss: ChannelLoss | None = None

    @property
    def gaps(self) -> int:
        """Stretches while the channel's publisher was gone."""
        return len(self.loss.gaps) if self.loss is not None else 0

    @property
    def gap_ticks(self) -> int:
        """Ticks (counter units) spent in gaps."""
        return self.loss.gap_ticks if self.loss is not None else 0


@dataclass
class BagInfo:
    """What ``mobman bag info`` shows.

    Attributes:
        paths: Files of the recording.
        finished: Whether every file was finished (False: recovered from a killed recorder).
        start_ns, end_ns: First and last log time [ns].
        messages: Total messages.
        channels: Per-channel summaries.
        schemas: Schema name → encoding.
        attachments: Attachment names.
        metadata: Metadata records (name → map), later parts overriding earlier ones.
    """

    paths: list[Path]
    finished: bool
    start_ns: int = 0
    end_ns: int = 0
    messages: int = 0
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)
    attachments: list[str] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Log-time span [s]."""
        return max(0, self.end_ns - self.start_ns) * 1e-9

    @property
    def lost_total(self) -> int:
        """Lost messages over all channels."""
        return sum(c.lost for c in self.channels.values() if c.lost > 0)

    @property
    def gaps_total(self) -> int:
        """Gaps over all channels."""
        return sum(c.gaps for c in self.channels.values())

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (``bag info --json``)."""
        return {
            "paths": [str(p) for p in self.paths],
            "finished": self.finished,
            "duration_s": self.duration_s,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "messages": self.messages,
            "lost": self.lost_total,
            "gaps": self.gaps_total,
            "channels": {
                k: {
                    "type": c.schema_name,
                    "count": c.count,
                    "rate_hz": c.rate_hz,
                    "lost": c.lost,
                    "derived": c.derived,
                    **(_loss_dict(c.loss) if c.loss is not None else {}),
                }
                for k, c in sorted(self.channels.items())
            },
            "schemas": self.schemas,
            "attachments": self.attachments,
            "metadata": self.metadata,
        }


def _loss_dict(loss: ChannelLoss) -> dict[str, object]:
    return {
        "period": loss.period,
        "gaps": len(loss.gaps),
        "gap_ticks": loss.gap_ticks,
        "inactive": loss.inactive,
        "gap_list": [
            {
                "before": g.before,
                "after": g.after,
                "ticks": g.ticks,
                "duration_s": g.duration_s,
                "cause": g.cause,
            }
            for g in loss.gaps
        ],
    }


class _Counters(msgspec.Struct):
    tick: int | None = None
    seq: int | None = None


_counter_decoder = msgspec.json.Decoder(_Counters)
_event_decoder = msgspec.json.Decoder(ActivityEvent)


def bag_info(path: str | Path) -> BagInfo:
    """Summarise a recording by reading it through: counts, rates, schemas, lost counts and gaps.

    Lost counts and gaps are computed from the recorded ticks and activity events (the same rule
    as the recorder's, see :mod:`mobman.record.lost`), so they are also available for a
    recovered file.
    """
    parts = recording_parts(path)
    info = BagInfo(parts, finished=all(is_finished(p) for p in parts))
    lost = LossCounter()
    counts: Counter[str] = Counter()
    for part in parts:
        with open(part, "rb") as f:
            reader = make_reader(f) if is_finished(part) else NonSeekingReader(f)
            try:
                for record in _iter_records(reader):
                    kind, value = record
                    if kind == "attachment":
                        info.attachments.append(value.name)
                    elif kind == "metadata":
                        info.metadata[value.name] = dict(value.metadata)
            except Exception:
                pass
        for msg in _iter_file(part, None, None, log_time_order=True):
            channel = info.channels.get(msg.key_expr)
            if channel is None:
                channel = info.channels[msg.key_expr] = ChannelInfo(
                    msg.key_expr, msg.schema_name, derived=msg.derived
                )
                channel.first_ns = msg.log_time_ns
                info.schemas[msg.schema_name] = "jsonschema"
            channel.count += 1
            channel.last_ns = msg.log_time_ns
            counts[msg.key_expr] += 1
            if info.messages == 0:
                info.start_ns = msg.log_time_ns
            info.start_ns = min(info.start_ns, msg.log_time_ns)
            info.end_ns = max(info.end_ns, msg.log_time_ns)
            info.messages += 1
            if not msg.derived:
                if msg.schema_name == ActivityEvent.schema_name:
                    with contextlib.suppress(msgspec.DecodeError):
                        lost.add_event(
                            msg.key_expr, _event_decoder.decode(msg.payload), msg.log_time_ns
                        )
                    continue
                try:
                    c = _counter_decoder.decode(msg.payload)
                except msgspec.DecodeError:
                    continue
                value = c.seq if c.seq is not None else c.tick
                lost.add(msg.key_expr, value, msg.log_time_ns)
    verdicts = lost.report()
    for key, channel in info.channels.items():
        span = (channel.last_ns - channel.first_ns) * 1e-9
        channel.rate_hz = (channel.count - 1) / span if span > 0 and channel.count > 1 else 0.0
        channel.loss = verdicts.get(key)
        channel.lost = channel.loss.lost if channel.loss is not None else -1
    return info


def _iter_records(reader: object) -> Iterator[tuple[str, object]]:
    """Attachments and metadata of a reader."""
    if isinstance(reader, NonSeekingReader):
        from mcap.records import Attachment, Metadata

        for record in reader._stream_reader.records:
            if isinstance(record, Attachment):
                yield "attachment", record
            elif isinstance(record, Metadata):
                yield "metadata", record
        return
    for att in reader.iter_attachments():  # type: ignore[attr-defined]
        yield "attachment", att
    for meta in reader.iter_metadata():  # type: ignore[attr-defined]
        yield "metadata", meta


def read_attachment(path: str | Path, name: str) -> bytes | None:
    """Contents of the attachment called ``name`` in the first file of a recording (None if absent)."""
    first = recording_parts(path)[0]
    with open(first, "rb") as f:
        reader = make_reader(f) if is_finished(first) else NonSeekingReader(f)
        try:
            for kind, record in _iter_records(reader):
                if kind == "attachment" and record.name == name:  # type: ignore[attr-defined]
                    return bytes(record.data)  # type: ignore[attr-defined]
        except Exception:
            return None
    return None


def format_info(info: BagInfo) -> str:
    """Human-readable ``bag info`` text."""
    lines = [
        f"files:       {', '.join(str(p) for p in info.paths)}"
        + ("" if info.finished else "  (unfinished: recovered)"),
        f"duration:    {info.duration_s:.3f} s",
        f"messages:    {info.messages}",
        f"lost:        {info.lost_total}",
        f"gaps:        {info.gaps_total}  (publisher gone: reset, restart, host lost; not loss)",
        f"attachments: {', '.join(info.attachments) or '-'}",
        f"schemas:     {', '.join(sorted(info.schemas))}",
        "channels:",
    ]
    width = max((len(k) for k in info.channels), default=10)
    for key, c in sorted(info.channels.items()):
        lost = "-" if c.lost < 0 else str(c.lost)
        gaps = (
            "-" if c.loss is None else f"{c.gaps}" + (f" ({c.gap_ticks} ticks)" if c.gaps else "")
        )
        lines.append(
            f"  {key:<{width}}  {c.schema_name:<28} {c.count:>9}  {c.rate_hz:>9.1f} Hz  lost {lost:<6} gaps {gaps}"
        )
    if "mobman.lost" in info.metadata:
        lines.append("recorder's lost counts: " + json.dumps(info.metadata["mobman.lost"]))
    return "\n".join(lines)


__all__ = [
    "RecordedMessage",
    "read_messages",
    "recording_parts",
    "is_finished",
    "bag_info",
    "BagInfo",
    "ChannelInfo",
    "format_info",
    "read_attachment",
]
