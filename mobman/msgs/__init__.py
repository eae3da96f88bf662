"""Typed, immutable messages of the stack; they mirror ``schemas/``."""

from mobman.msgs.base import Message, message_types, type_for_schema
from mobman.msgs.codec import decode, decode_any, encode, encoding_for, schema_of_encoding
from mobman.msgs.types import *  # noqa: F401,F403
from mobman.msgs.sim import *  # noqa
from mobman.msgs.player import *  # noqa
from mobman.msgs.types import __dict__ as _types_dict

__all__ = [
    "Message",
    "message_types",
    "type_for_schema",
    "decode",
    "decode_any",
    "encode",
    "encoding_for",
    "schema_of_encoding",
] + [name for name, value in _types_dict.items() if isinstance(value, type) and issubclass(value, Message) and value is not Message]
