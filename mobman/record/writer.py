"""MCAP writer of mobman recordings.

``json`` messages, ``jsonschema`` schemas, key-expression channels, attachments, periodic flushes
and splitting by size or duration.

Conventions of a mobman MCAP file (this list is their reference):

- one channel per key expression: ``topic`` = the key expression, ``message_encoding`` =
  ``json``, metadata ``{"key_expr": …, "message_type": "mobman.JointState"}``;
- one schema per message type: ``name`` = the schema name (``mobman.JointState``, or a Foxglove
  name such as ``foxglove.PoseInFrame``), ``encoding`` = ``jsonschema``, ``data`` = the text of
  ``schemas/<name>.json``;
- ``log_time`` = receive time (wall clock, ns since the Unix epoch), ``publish_time`` = the
  message's own ``stamp_ns`` (simulation time) when it has one, else the receive time;
- ``sequence`` = per-channel message counter from 1;
- attachments: the URDFs and configuration files in use; metadata record ``mobman.recording``
  at the start and ``mobman.lost`` / ``mobman.gaps`` / ``mobman.counts`` at a clean end
  (see :mod:`mobman.record.lost`).
"""

from __future__ import annotations

import io
import json
import struct
import sys
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

from mobman import SCHEMAS_DIR
from mobman.errors import MobmanError

#: Message encoding of every channel.
MESSAGE_ENCODING = "json"
#: Schema encoding of every schema.
SCHEMA_ENCODING = "jsonschema"
#: MCAP profile written in the header ('' = no ROS profile).
PROFILE = ""
LIBRARY = "mobman-record"


class RecordingError(MobmanError):
    """A recording could not be written or read."""


def schema_text(schema_name: str, schemas_dir: Path = SCHEMAS_DIR) -> bytes:
    """The JSON Schema text of ``schema_name``.

    ``schemas/<name>.json``, else generated from the registered message type, else a Foxglove schema
    from :mod:`mobman.viz.foxglove`.

    Raises:
        RecordingError: No schema is known under that name.
    """
    path = schemas_dir / f"{schema_name}.json"
    if path.exists():
        return path.read_bytes()
    from mobman.msgs import type_for_schema
    from mobman.msgs.schema import render

    message_type = type_for_schema(schema_name)
    if message_type is not None:
        return render(message_type).encode()
    from mobman.viz.foxglove import FOXGLOVE_SCHEMAS

    if schema_name in FOXGLOVE_SCHEMAS:  # foxglove.* and std_msgs/String (the robot description)
        return json.dumps(FOXGLOVE_SCHEMAS[schema_name], indent=2).encode()
    raise RecordingError(
        f"no schema named {schema_name!r}",
        hint="record only registered message types (mobman schemas --write) or known foxglove.* types",
    )


@dataclass
class Attachment:
    """A file stored in every part of a recording.

    Attributes:
        name: Name in the file (e.g. ``robots/twil_wam.urdf``).
        media_type: MIME type.
        data: Contents.
    """

    name: str
    media_type: str
    data: bytes


def attachment_from_file(path: Path, name: str | None = None) -> Attachment:
    """An :class:`Attachment` with the contents of ``path`` (media type from the suffix)."""
    media = {
        ".urdf": "application/xml",
        ".xml": "application/xml",
        ".yaml": "application/yaml",
        ".yml": "application/yaml",
        ".toml": "application/toml",
        ".json": "application/json",
    }.get(path.suffix.lower(), "text/plain")
    return Attachment(name or path.name, media, path.read_bytes())


#: A Message record's opcode, record length, channel id, sequence, log time and publish time.
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")
_MESSAGE_OPCODE = 0x05
_MESSAGE_FIXED_BYTES = 2 + 4 + 8 + 8


class _FastMessageIndex(MessageIndex):
    """A MessageIndex record whose entries are kept in one flat ``array('Q')``.

    The (log time, offset) entries are written with one copy (same bytes as the base class's
    per-entry writes).
    """

    def __init__(self, channel_id: int) -> None:
        super().__init__(channel_id=channel_id, records=[])
        self.flat = array("Q")

    def write(self, stream: Any) -> None:
        flat = self.flat
        if sys.byteorder != "little":
            flat = array("Q", flat)
            flat.byteswap()
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(flat) * 8)
        stream.write(flat.tobytes())
        stream.finish_record()


class _FastWriter(Writer):
    """``mcap.writer.Writer`` whose :meth:`add_message` packs a Message record in one call.

    It appends the record to the chunk in progress with one ``struct.pack`` instead of building a
    record object and seven writes.

    Bytes, message indexes, chunk indexes and statistics are exactly those of the base class
    (it does the same bookkeeping on the base class's own state); everything else — schemas,
    channels, chunk compression, attachments, metadata, summary — is the base class's. When the
    installed ``mcap`` lays out its state differently, it falls back to the base method.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        builder = getattr(self, "_Writer__chunk_builder", None)
        self._fast = (
            builder is not None
            and hasattr(self, "_Writer__statistics")
            and isinstance(getattr(self, "_Writer__chunk_size", None), int)
            and callable(getattr(self, "_Writer__finalize_chunk", None))
            and isinstance(
                getattr(getattr(builder, "record_writer", None), "_buffer", None), io.BytesIO
            )
            and all(
                hasattr(builder, a)
                for a in (
                    "message_indices",
                    "message_start_time",
                    "message_end_time",
                    "num_messages",
                )
            )
        )
        if self._fast:
            self._stats = self._Writer__statistics  # type: ignore[attr-defined]
            self._chunk = builder
            self._chunk_limit = self._Writer__chunk_size  # type: ignore[attr-defined]
            self._finalize = self._Writer__finalize_chunk  # type: ignore[attr-defined]

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        if not self._fast:
            super().add_message(
                channel_id=channel_id,
                log_time=log_time,
                data=data,
                publish_time=publish_time,
                sequence=sequence,
            )
            return
        stats = self._stats
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        chunk = self._chunk
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = _FastMessageIndex(channel_id)
        buffer = chunk.record_writer._buffer
        offset = buffer.tell()
        index.flat.extend((log_time, offset))
        chunk.num_messages += 1
        buffer.write(
            _MESSAGE_HEADER.pack(
                _MESSAGE_OPCODE,
                _MESSAGE_FIXED_BYTES + len(data),
                channel_id,
                sequence,
                log_time,
                publish_time,
            )
        )
        buffer.write(data)
        if offset + 31 + len(data) > self._chunk_limit:
            self._finalize()


@dataclass
class _Part:
    path: Path
    stream: IO[bytes]
    writer: Writer
    schema_ids: dict[str, int] = field(default_factory=dict)
    channel_ids: dict[tuple[str, str], int] = field(default_factory=dict)
    bytes_written: int = 0
    first_log_time: int = -1


class McapRecordWriter:
    """Writes one recording, possibly split in several MCAP files.

    Args:
        path: File of the first part (``run.mcap``); later parts are ``run_1.mcap``, ``run_2.mcap`` …
        split_size_bytes: Start a new part when a part reaches this many bytes (0 = never).
        split_duration_s: Start a new part when a part spans this much log time (0 = never).
        flush_period_s: Close the chunk in progress and flush to the OS at least this often, so a
            killed writer loses at most about this much (0 = only when a chunk is full).
        chunk_size: Target uncompressed chunk size [bytes].
        compression: ``zstd``, ``lz4`` or ``none``.
        attachments: Stored in every part.
        metadata: Name → string map stored as the ``mobman.recording`` metadata of every part.
        schemas_dir: Where the schema texts are read from.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        split_size_bytes: int = 0,
        split_duration_s: float = 0.0,
        flush_period_s: float = 0.5,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        attachments: list[Attachment] | None = None,
        metadata: dict[str, str] | None = None,
        schemas_dir: Path = SCHEMAS_DIR,
    ) -> None:
        self.base_path = Path(path)
        if self.base_path.suffix != ".mcap":
            raise RecordingError(f"{path} does not end in .mcap", hint="name the output FILE.mcap")
        self.split_size_bytes = split_size_bytes
        self.split_duration_ns = int(split_duration_s * 1e9)
        self.flush_period_ns = int(flush_period_s * 1e9)
        self.chunk_size = chunk_size
        try:
            self.compression = {
                "zstd": CompressionType.ZSTD,
                "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE,
            }[compression]
        except KeyError:
            raise RecordingError(
                f"unknown compression {compression!r}", hint="use zstd, lz4 or none"
            ) from None
        self.attachments = list(attachments or [])
        self.metadata = dict(metadata or {})
        self.schemas_dir = schemas_dir
        self._schema_texts: dict[str, bytes] = {}
        self._sequences: dict[str, int] = {}
        self.paths: list[Path] = []
        self.messages = 0
        self._last_flush_ns = time.monotonic_ns()
        self._part: _Part | None = None
        self._open_part()

    # -- parts
    def _part_path(self, index: int) -> Path:
        if index == 0:
            return self.base_path
        return self.base_path.with_name(f"{self.base_path.stem}_{index}{self.base_path.suffix}")

    def _open_part(self) -> None:
        path = self._part_path(len(self.paths))
        path.parent.mkdir(parents=True, exist_ok=True)
        stream = open(path, "wb")  # noqa: SIM115 (the part's stream, closed when the part ends)
        writer = _FastWriter(stream, chunk_size=self.chunk_size, compression=self.compression)
        writer.start(profile=PROFILE, library=LIBRARY)
        part = _Part(path, stream, writer)
        now = time.time_ns()
        for att in self.attachments:
            writer.add_attachment(
                create_time=now,
                log_time=now,
                name=att.name,
                media_type=att.media_type,
                data=att.data,
            )
        if self.metadata:
            writer.add_metadata("mobman.recording", {**self.metadata, "part": str(len(self.paths))})
        stream.flush()
        self.paths.append(path)
        self._part = part

    def _close_part(self, final_metadata: dict[str, dict[str, str]] | None = None) -> None:
        part = self._part
        if part is None:
            return
        for name, data in (final_metadata or {}).items():
            part.writer.add_metadata(name, data)
        part.writer.finish()
        part.stream.close()
        self._part = None

    # -- channels
    def _schema(self, part: _Part, schema_name: str) -> int:
        sid = part.schema_ids.get(schema_name)
        if sid is None:
            text = self._schema_texts.get(schema_name)
            if text is None:
                text = self._schema_texts[schema_name] = schema_text(schema_name, self.schemas_dir)
            sid = part.schema_ids[schema_name] = part.writer.register_schema(
                name=schema_name, encoding=SCHEMA_ENCODING, data=text
            )
        return sid

    def _channel(self, part: _Part, key_expr: str, schema_name: str, derived_from: str = "") -> int:
        channel_key = (key_expr, schema_name)
        cid = part.channel_ids.get(channel_key)
        if cid is None:
            sid = self._schema(part, schema_name)
            metadata = {"key_expr": key_expr, "message_type": schema_name}
            if derived_from:
                metadata["derived_from"] = derived_from
            cid = part.channel_ids[channel_key] = part.writer.register_channel(
                topic=key_expr, message_encoding=MESSAGE_ENCODING, schema_id=sid, metadata=metadata
            )
        return cid

    # -- data
    def write(
        self,
        key_expr: str,
        schema_name: str,
        payload: bytes,
        log_time_ns: int,
        publish_time_ns: int,
        derived_from: str = "",
    ) -> None:
        """Append one message (payload bytes exactly as received).

        Args:
            key_expr: Key expression it arrived on (the channel's topic).
            schema_name: Its type (``mobman.JointState``).
            payload: JSON bytes.
            log_time_ns: Receive time [ns since the Unix epoch].
            publish_time_ns: The message's own stamp [ns] (or the receive time).
            derived_from: For a channel the recorder derives (Foxglove copies), the source key.
        """
        part = self._part
        assert part is not None, "writer is closed"
        if part.first_log_time < 0:
            part.first_log_time = log_time_ns
        elif (
            self.split_duration_ns and log_time_ns - part.first_log_time >= self.split_duration_ns
        ) or (self.split_size_bytes and part.bytes_written >= self.split_size_bytes):
            self._close_part()
            self._open_part()
            part = self._part
            assert part is not None
            part.first_log_time = log_time_ns
        cid = part.channel_ids.get((key_expr, schema_name))
        if cid is None:
            cid = self._channel(part, key_expr, schema_name, derived_from)
        seq = self._sequences.get(key_expr, 0) + 1
        self._sequences[key_expr] = seq
        part.writer.add_message(cid, log_time_ns, payload, publish_time_ns, seq)
        part.bytes_written += len(payload) + 31
        self.messages += 1

    def maybe_flush(self, now_ns: int | None = None) -> bool:
        """Flush if ``flush_period_s`` passed since the last flush; True if it flushed."""
        now_ns = time.monotonic_ns() if now_ns is None else now_ns
        if self.flush_period_ns and now_ns - self._last_flush_ns >= self.flush_period_ns:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS."""
        if self._part is not None:
            self._part.writer.flush()
            self._part.bytes_written = self._part.stream.tell()
        self._last_flush_ns = time.monotonic_ns()

    def close(self, final_metadata: dict[str, dict[str, str]] | None = None) -> list[Path]:
        """Finish the last part (summary, indexes, statistics); returns every part's path.

        Args:
            final_metadata: Metadata records (name → string map) written at the end of the last part.
        """
        self._close_part(final_metadata)
        return list(self.paths)

    def __enter__(self) -> McapRecordWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


__all__ = [
    "McapRecordWriter",
    "Attachment",
    "attachment_from_file",
    "schema_text",
    "RecordingError",
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
]
