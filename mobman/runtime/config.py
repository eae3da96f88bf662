"""Typed configuration.

Frozen dataclasses filled from defaults, then a file, then the environment, then CLI overrides;
every value is checked against its annotation at load.

A dotted key addresses nested dataclasses (``bus.prefix``). Errors name the bad key, what was
expected and what was found (:class:`mobman.errors.ConfigError`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

import yaml

from mobman.errors import ConfigError
from mobman.resources import config_path

T = TypeVar("T")


def read_file(path: str | Path) -> dict[str, Any]:
    """Read a TOML (``.toml``) or YAML (``.yaml``/``.yml``) or JSON file into a dict.

    Raises:
        ConfigError: The file is missing, unreadable or not a mapping.
    """
    p = config_path(path)
    if not p.is_file():
        raise ConfigError("<file>", "an existing configuration file", str(p))
    text = p.read_text()
    try:
        if p.suffix == ".toml":
            data = tomllib.loads(text)
        elif p.suffix in (".yaml", ".yml"):
            data = yaml.safe_load(text) or {}
        elif p.suffix == ".json":
            data = json.loads(text)
        else:
            raise ConfigError("<file>", "a .toml, .yaml, .yml or .json file", str(p))
    except (tomllib.TOMLDecodeError, yaml.YAMLError, json.JSONDecodeError) as exc:
        raise ConfigError("<file>", "valid TOML/YAML/JSON", f"{p}: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(
            "<root>", "a mapping at the top level", type(data).__name__, source=str(p)
        )
    return data


def _coerce(value: Any, annotation: Any, key: str, source: str) -> Any:
    """Check/convert ``value`` to ``annotation``.

    Scalars, tuples, lists, dicts, Literals, Optionals, nested dataclasses.
    """
    origin = get_origin(annotation)
    args = get_args(annotation)
    if annotation is Any:
        return value
    if dataclasses.is_dataclass(annotation):
        if isinstance(value, annotation):
            return value
        if not isinstance(value, dict):
            raise ConfigError(key, f"a table of {annotation.__name__} fields", value, source=source)
        return build(annotation, value, prefix=key + ".", source=source)  # type: ignore[arg-type]
    if origin is Literal:
        if value not in args:
            raise ConfigError(key, "one of " + ", ".join(map(repr, args)), value, source=source)
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for option in args:
            if option is type(None):
                continue
            try:
                return _coerce(value, option, key, source)
            except ConfigError as exc:
                errors.append(exc.data.get("expected", ""))
        raise ConfigError(key, " or ".join(e for e in errors if e), value, source=source)
    if origin is tuple or origin is list:
        if isinstance(value, str):
            value = [part.strip() for part in value.split(",") if part.strip()]
        if not isinstance(value, (list, tuple)):
            raise ConfigError(key, "a list", value, source=source)
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            item_type = args[0]
            items = [_coerce(v, item_type, f"{key}[{i}]", source) for i, v in enumerate(value)]
        elif origin is tuple and args:
            if len(value) != len(args):
                raise ConfigError(key, f"a list of {len(args)} items", value, source=source)
            items = [
                _coerce(v, a, f"{key}[{i}]", source) for i, (v, a) in enumerate(zip(value, args))
            ]
        else:
            item_type = args[0] if args else Any
            items = [_coerce(v, item_type, f"{key}[{i}]", source) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(key, "a table", value, source=source)
        kt, vt = args if args else (Any, Any)
        return {
            _coerce(k, kt, f"{key}.{k}", source): _coerce(v, vt, f"{key}.{k}", source)
            for k, v in value.items()
        }
    if annotation is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in (
            "1",
            "0",
            "true",
            "false",
            "yes",
            "no",
            "on",
            "off",
        ):
            return value.lower() in ("1", "true", "yes", "on")
        raise ConfigError(key, "a boolean", value, source=source)
    if annotation is int:
        if isinstance(value, bool):
            raise ConfigError(key, "an integer", value, source=source)
        if isinstance(value, int):
            return value
        if isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                pass
        raise ConfigError(key, "an integer", value, source=source)
    if annotation is float:
        if isinstance(value, bool):
            raise ConfigError(key, "a number", value, source=source)
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
        raise ConfigError(key, "a number", value, source=source)
    if annotation is str:
        if isinstance(value, str):
            return value
        raise ConfigError(key, "a string", value, source=source)
    if isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
        raise ConfigError(key, annotation.__name__, value, source=source)
    return value


def build(cls: type[T], data: dict[str, Any], *, prefix: str = "", source: str = "") -> T:
    """Build dataclass ``cls`` from a (possibly nested) mapping, checking every value.

    Raises:
        ConfigError: Unknown key, wrong type, or a check in the dataclass's ``__post_init__``.
    """
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - set(fields)
    if unknown:
        name = sorted(unknown)[0]
        raise ConfigError(
            prefix + name, "one of " + ", ".join(sorted(fields)), data[name], source=source
        )
    kwargs = {
        name: _coerce(value, hints[name], prefix + name, source) for name, value in data.items()
    }
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(
            prefix.rstrip(".") or cls.__name__, "valid values", str(exc), source=source
        ) from None


def _set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(dotted, "a table at " + part, node)
    node[parts[-1]] = value


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key.sub=value`` (value as JSON when it parses, else as a string)."""
    if "=" not in text:
        raise ConfigError(text, "KEY=VALUE", text, source="command line")
    key, raw = text.split("=", 1)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key.strip(), value


def load_config(
    cls: type[T],
    path: str | Path | None = None,
    *,
    section: str | None = None,
    env_prefix: str | None = None,
    overrides: dict[str, Any] | None = None,
    environ: dict[str, str] | None = None,
) -> T:
    """Load ``cls``: its defaults, then ``path``, the environment, then ``overrides``.

    ``path`` optionally one ``section`` of it; the environment: ``<env_prefix><KEY>`` variables
    (``__`` separates nesting: ``MOBMAN_SIM_BUS__PREFIX``); ``overrides``: dotted keys, e.g. from
    ``--set bus.prefix=x``.

    Raises:
        ConfigError: Any bad key or value, naming it.
    """
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        file_data = read_file(path)
        source = str(path)
        if section is not None:
            file_data = file_data.get(section, {})
            if not isinstance(file_data, dict):
                raise ConfigError(section, "a table", file_data, source=source)
        data = _merge(data, file_data)
    if env_prefix:
        env = os.environ if environ is None else environ
        for name, raw in env.items():
            if name.startswith(env_prefix):
                dotted = name[len(env_prefix) :].lower().replace("__", ".")
                _set_dotted(data, dotted, raw)
    for dotted, value in (overrides or {}).items():
        if value is not None:
            _set_dotted(data, dotted, value)
    return build(cls, data, source=source)


def to_dict(config: Any) -> dict[str, Any]:
    """A dataclass config as plain data (for printing and recording)."""
    return json.loads(json.dumps(dataclasses.asdict(config), default=list))


__all__ = ["load_config", "build", "read_file", "parse_override", "to_dict", "typing"]
