"""Base type of every message on the bus and the registry that maps schema names to types.

Every message is an immutable :class:`msgspec.Struct`. Validation beyond types (finite numbers,
parallel arrays of equal length, bounded sizes) runs in ``__post_init__``, which msgspec also
calls when decoding, so a decoded message is always a valid one.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, ClassVar

import msgspec

#: Upper bound on any array in a message (joints, names, values); larger is rejected as absurd.
MAX_ARRAY_LEN = 4096
#: Upper bound on any string in a message.
MAX_STRING_LEN = 4096
#: Schema names are ``mobman.<TypeName>``.
SCHEMA_PREFIX = "mobman."

_REGISTRY: dict[str, type[Message]] = {}


class Message(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Base of every bus message: frozen, keyword-only, unknown fields rejected."""

    schema_name: ClassVar[str]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.schema_name = SCHEMA_PREFIX + cls.__name__
        _REGISTRY[cls.schema_name] = cls


def message_types() -> dict[str, type[Message]]:
    """All registered message types by schema name (``mobman.JointState`` → JointState)."""
    return dict(_REGISTRY)


def type_for_schema(schema_name: str) -> type[Message] | None:
    """The message type registered under ``schema_name``, or None if unknown."""
    return _REGISTRY.get(schema_name)


def check_finite(field: str, values: Iterable[float]) -> None:
    """Raise ValueError if any value is NaN or infinite (msgspec turns it into a ValidationError).

    The fast path sums in C: a NaN or an infinity makes the sum non-finite. Only then are the
    values looked at one by one (which also lets a sum that merely overflowed through).
    """
    try:
        if math.isfinite(math.fsum(values)):
            return
    except OverflowError:  # fsum of finite values too large to represent: all finite
        return
    except ValueError:  # fsum raises on inf + -inf
        pass
    for i, value in enumerate(values):
        if not math.isfinite(value):
            raise ValueError(f"{field}[{i}] = {value!r} is not finite")


def check_finite_scalar(field: str, value: float) -> None:
    """Raise ValueError if a scalar is NaN or infinite."""
    if not math.isfinite(value):
        raise ValueError(f"{field} = {value!r} is not finite")


def check_parallel(reference_field: str, reference_len: int, **arrays: tuple[Any, ...]) -> None:
    """Raise ValueError unless every non-empty array has ``reference_len`` elements."""
    for name, array in arrays.items():
        if len(array) not in (0, reference_len):
            raise ValueError(
                f"{name} has {len(array)} elements but {reference_field} has {reference_len}"
            )


def check_unique(field: str, values: tuple[str, ...]) -> None:
    """Raise ValueError if names repeat."""
    if len(set(values)) != len(values):
        raise ValueError(f"{field} contains duplicates")
