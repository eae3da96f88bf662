"""JSON wire format: encode a message, decode and validate a payload against its schema name.

The Zenoh encoding of every sample is ``application/json;<schema name>``, e.g.
``application/json;mobman.JointState``, so a receiver knows the type before decoding.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgspec

from mobman.errors import MessageError
from mobman.msgs.base import Message, type_for_schema

M = TypeVar("M", bound=Message)

ENCODING_PREFIX = "application/json;"
_encoder = msgspec.json.Encoder()
_decoders: dict[type, msgspec.json.Decoder[Any]] = {}


def encoding_for(message_type: type[Message]) -> str:
    """The Zenoh encoding string carried with samples of ``message_type``."""
    return ENCODING_PREFIX + message_type.schema_name


def schema_of_encoding(encoding: str) -> str:
    """The schema name in an encoding string ('' when there is none)."""
    if not encoding.startswith(ENCODING_PREFIX):
        return ""
    return encoding[len(ENCODING_PREFIX) :]


def encode(message: Message) -> bytes:
    """Serialise ``message`` to JSON bytes."""
    return _encoder.encode(message)


#: :func:`encode` without the Python call around it, for per-sample hot paths.
encode_fast = _encoder.encode


def decoder_for(message_type: type[M]) -> msgspec.json.Decoder[M]:
    """The cached msgspec decoder of ``message_type``.

    Decodes and validates; raises :data:`DECODE_ERRORS`, which :func:`decode_failure` turns into a
    MessageError.
    """
    decoder = _decoders.get(message_type)
    if decoder is None:
        decoder = _decoders[message_type] = msgspec.json.Decoder(message_type)
    return decoder


#: What a decoder from :func:`decoder_for` may raise on a bad payload.
DECODE_ERRORS = (
    msgspec.DecodeError,
    msgspec.ValidationError,
    ValueError,
    TypeError,
    RecursionError,
)


def decode_failure(
    exc: BaseException, message_type: type[Message], key_expr: str = ""
) -> MessageError:
    """The MessageError for one of :data:`DECODE_ERRORS` raised decoding ``message_type``."""
    text = str(exc) if isinstance(exc, msgspec.DecodeError) else repr(exc)
    return MessageError(text, key_expr=key_expr, type_name=message_type.__name__)


def decode(
    payload: bytes, message_type: type[M], *, schema: str | None = None, key_expr: str = ""
) -> M:
    """Decode and validate ``payload`` as ``message_type``.

    Args:
        payload: JSON bytes.
        message_type: Expected type.
        schema: Schema name carried with the sample; if given it must match the type's.
        key_expr: Where it came from (for the error).

    Raises:
        MessageError: Wrong schema, malformed JSON, wrong types, missing fields, non-finite
            numbers, mismatched or absurd array lengths.
    """
    if schema is not None and schema != message_type.schema_name:
        raise MessageError(
            f"expected schema {message_type.schema_name}, got {schema or 'none'}",
            key_expr=key_expr,
            type_name=message_type.__name__,
        )
    try:
        return decoder_for(message_type).decode(payload)
    except DECODE_ERRORS as exc:  # ValueError etc.: defensive, never let one escape
        raise decode_failure(exc, message_type, key_expr) from None


def decode_any(payload: bytes, schema: str, *, key_expr: str = "") -> Message:
    """Decode a payload whose type is given only by its schema name.

    Raises:
        MessageError: Unknown schema or invalid payload.
    """
    message_type = type_for_schema(schema)
    if message_type is None:
        raise MessageError(f"unknown schema {schema!r}", key_expr=key_expr)
    return decode(payload, message_type, key_expr=key_expr)
