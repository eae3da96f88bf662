"""Generate the JSON Schemas in ``schemas/`` from the message types (the contract for any client)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import msgspec

from mobman.msgs.base import MAX_ARRAY_LEN, Message, message_types

_NOTE = (
    "Generated from mobman.msgs by `mobman schemas --write`; do not edit. "
    "Beyond this schema, receivers reject non-finite numbers and parallel arrays of unequal length."
)


def json_schema(message_type: type[Message]) -> dict[str, Any]:
    """A self-contained JSON Schema (draft 2020-12) for ``message_type``."""
    _, components = msgspec.json.schema_components([message_type], ref_template="#/$defs/{name}")
    name = message_type.__name__
    root = dict(components.pop(name))
    schema: dict[str, Any] = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://mobman.dev/schemas/{message_type.schema_name}.json",
        "title": message_type.schema_name,
        "$comment": _NOTE,
    }
    schema.update(root)
    schema["title"] = message_type.schema_name
    if components:
        schema["$defs"] = dict(sorted(components.items()))
    return schema


def render(message_type: type[Message]) -> str:
    """The schema text as written to ``schemas/<schema name>.json``."""
    return json.dumps(json_schema(message_type), indent=2, sort_keys=False) + "\n"


def write_all(directory: Path) -> list[Path]:
    """Write one schema file per message type; return the files written."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for schema_name, message_type in sorted(message_types().items()):
        path = directory / f"{schema_name}.json"
        path.write_text(render(message_type))
        written.append(path)
    return written


def drift(directory: Path) -> list[str]:
    """Schema names whose checked-in file is missing, stale, or has no type any more."""
    problems = []
    expected = {f"{name}.json": t for name, t in message_types().items()}
    for file_name, message_type in sorted(expected.items()):
        path = directory / file_name
        if not path.exists() or path.read_text() != render(message_type):
            problems.append(file_name)
    for path in sorted(directory.glob("mobman.*.json")):
        if path.name not in expected:
            problems.append(path.name)
    return problems


__all__ = ["json_schema", "render", "write_all", "drift", "MAX_ARRAY_LEN"]
