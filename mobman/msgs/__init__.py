"""Typed, immutable messages of the stack; they mirror ``schemas/``."""

from mobman.msgs.base import Message, message_types, type_for_schema
from mobman.msgs.codec import decode, decode_any, encode, encoding_for, schema_of_encoding
from mobman.msgs.host import *
from mobman.msgs.player import *
from mobman.msgs.sim import *
from mobman.msgs.types import *

__all__ = [
    "Message",
    "message_types",
    "type_for_schema",
    "decode",
    "decode_any",
    "encode",
    "encoding_for",
    "schema_of_encoding",
] + sorted(t.__name__ for t in message_types().values())
