"""``mobman topic …`` and ``mobman call``: look at and poke the bus.

Like ``ros2 topic`` and ``ros2 service call``.

    mobman topic list [-v] [--window S] [--json]    keys with type and publishers (-v: rate, sessions)
    mobman topic echo KEY [-n N] [--json]           messages, YAML-like (--json: one JSON object a line)
    mobman topic hz KEY [--window S] [-n N]         rate and min / max / std of the period, every second
    mobman topic pub KEY TYPE [JSON] [--rate HZ | --once | --times N]
    mobman call KEY TYPE [JSON] [--json] [--timeout S]
    mobman echo KEY [-n N]                          alias of ``mobman topic echo --json``

Keys are relative to the prefix (``twil/joint_states``; wildcards allowed where Zenoh allows
them). TYPE is a message type of :mod:`mobman.msgs` (``JointState`` or ``mobman.JointState``);
JSON is validated against it as every receiver would. ``topic list`` reads the liveliness token
every typed publisher holds (:meth:`mobman.bus.Keys.publisher_token`), so idle topics are listed
too; ``-v`` also subscribes to ``<prefix>/**`` for ``--window`` seconds to measure the rates.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import msgspec
import typer

from mobman.errors import MessageError, MobmanError
from mobman.msgs import Message, message_types
from mobman.msgs.base import SCHEMA_PREFIX
from mobman.runtime import service

topic_app = typer.Typer(
    help="Topics of the bus: list, echo, hz, pub (like ros2 topic).", no_args_is_help=True
)

KeyArg = typer.Argument(
    ..., help="Key expression under the prefix, e.g. 'twil/joint_states' or '**'."
)
TypeArg = typer.Argument(
    ..., help="Message type, e.g. JointState or BaseGoal (mobman schemas lists them)."
)
JsonArg = typer.Argument(
    "{}", help='The message as a JSON object, e.g. \'{"x_m": 1.0, "y_m": 0.5, "theta_rad": 0}\'.'
)


# -- message types and JSON ---------------------------------------------------------------------


def short_name(schema: str) -> str:
    """``mobman.JointState`` → ``JointState`` (other names unchanged)."""
    return schema.removeprefix(SCHEMA_PREFIX)


def message_type_named(name: str) -> type[Message]:
    """The message type called ``name`` (``JointState`` or ``mobman.JointState``).

    Raises:
        MobmanError: No such type; the hint lists every valid one.
    """
    types = message_types()
    found = types.get(name) or types.get(SCHEMA_PREFIX + name)
    if found is None:
        import difflib

        names = sorted(short_name(s) for s in types)
        close = difflib.get_close_matches(name, names, n=1)
        guess = f"did you mean {close[0]}? " if close else ""
        raise MobmanError(
            f"unknown message type {name!r}", hint=f"{guess}use one of: {', '.join(names)}"
        )
    return found


def describe_type(info: Any) -> str:
    """A short human name of a msgspec type description (``int``, ``[float]``, ``BasePose`` …)."""
    mi = msgspec.inspect
    simple = {
        mi.StrType: "str",
        mi.IntType: "int",
        mi.FloatType: "float",
        mi.BoolType: "bool",
        mi.NoneType: "null",
        mi.AnyType: "any",
    }
    for kind, text in simple.items():
        if isinstance(info, kind):
            return text
    if isinstance(info, (mi.ListType, mi.VarTupleType, mi.SetType, mi.FrozenSetType)):
        return f"[{describe_type(info.item_type)}]"
    if isinstance(info, mi.TupleType):
        return "[" + ", ".join(describe_type(t) for t in info.item_types) + "]"
    if isinstance(info, mi.DictType):
        return f"{{{describe_type(info.key_type)}: {describe_type(info.value_type)}}}"
    if isinstance(info, mi.StructType):
        return info.cls.__name__
    if isinstance(info, mi.LiteralType):
        return " | ".join(json.dumps(v) for v in info.values)
    if isinstance(info, mi.UnionType):
        return " | ".join(describe_type(t) for t in info.types)
    return type(info).__name__.removesuffix("Type").lower()


def describe_fields(message_type: type[Message]) -> str:
    """``robot: str, tick: int, … , effort: [float] (optional)`` for a message type."""
    info = msgspec.inspect.type_info(message_type)
    parts = []
    for f in info.fields:  # type: ignore[attr-defined]
        parts.append(
            f"{f.encode_name}: {describe_type(f.type)}" + ("" if f.required else " (optional)")
        )
    return ", ".join(parts) or "no fields"


_AT_PATH = re.compile(r" - at `\$(?P<path>[^`]*)`$")
_NAMED_FIELD = re.compile(r"(missing required|unknown) field `(?P<name>[^`]+)`")


def _field_failure(message_type: type[Message], text: str) -> tuple[str, str]:
    """(field path, what went wrong) of a msgspec validation message."""
    path = ""
    match = _AT_PATH.search(text)
    if match:
        path, text = match.group("path").lstrip("."), text[: match.start()]
    named = _NAMED_FIELD.search(text)
    if named:
        path = f"{path}.{named.group('name')}" if path else named.group("name")
        text = "missing (required)" if named.group(1) == "missing required" else "unknown field"
    return path, text[:1].lower() + text[1:]


class InvalidMessage(MessageError):
    """JSON given on the command line is not a valid message of its type.

    Args:
        message: What is wrong, naming the field.
        type_name: The message type.
        hint: How to fix it (the type's fields).
    """

    def __init__(self, message: str, *, type_name: str, hint: str) -> None:
        super().__init__(message, type_name=type_name)
        self.hint = hint
        self.args = (f"{message} (fix: {hint})",)


def build_message(message_type: type[Message], json_text: str) -> Message:
    """Decode and validate ``json_text`` as ``message_type`` (the checks every receiver runs).

    Raises:
        InvalidMessage: Not JSON, or not a valid ``message_type``; the message names the field
            and what was expected, the hint lists the type's fields.
    """
    name = message_type.__name__
    fields = f"{name} has {describe_fields(message_type)} (schemas/{message_type.schema_name}.json)"
    try:
        msgspec.json.decode(json_text)
    except msgspec.DecodeError as exc:
        raise InvalidMessage(
            f"not JSON: {exc}",
            type_name=name,
            hint=f"pass one JSON object in single quotes, e.g. '{{\"x\": 1}}'; {fields}",
        ) from None
    try:
        return msgspec.json.decode(json_text, type=message_type)
    except (msgspec.ValidationError, ValueError, TypeError) as exc:
        path, what = _field_failure(message_type, str(exc))
        where = f"{name}.{path}: " if path else ""
        raise InvalidMessage(
            f"not a valid {name}: {where}{what}", type_name=name, hint=fields
        ) from None


def to_json_line(key_expr: str, message: Message) -> str:
    """The ``--json`` line of a message: ``{"key", "type", "message"}`` (as ``mobman echo`` prints)."""
    return json.dumps(
        {"key": key_expr, "type": message.schema_name, "message": msgspec.to_builtins(message)}
    )


def to_text(message: Message) -> str:
    """A message as YAML (block style, arrays of scalars on one line)."""
    import yaml

    class Dumper(yaml.SafeDumper):
        pass

    def represent_list(dumper: yaml.SafeDumper, items: list[Any]) -> Any:
        flat = all(not isinstance(item, (list, dict)) for item in items)
        return dumper.represent_sequence("tag:yaml.org,2002:seq", items, flow_style=flat)

    Dumper.add_representer(list, represent_list)
    Dumper.add_representer(tuple, represent_list)
    data = msgspec.to_builtins(message)
    if not data:
        return "{}\n"
    return yaml.dump(
        data,
        Dumper=Dumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=120,
    )


def _write(text: str) -> None:
    sys.stdout.write(text)
    sys.stdout.flush()


# -- rates ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RateSummary:
    """Arrival statistics of one key over a window.

    Attributes:
        count: Messages in the window.
        rate_hz: 1 / mean period [Hz] (0 with fewer than two messages).
        min_period_s: Shortest period [s].
        max_period_s: Longest period [s].
        std_period_s: Standard deviation of the period [s].
    """

    count: int
    rate_hz: float
    min_period_s: float
    max_period_s: float
    std_period_s: float


@dataclass
class RateStats:
    """Arrival times of one key over the last ``window_s`` seconds.

    Receive times, like ``ros2 topic hz``.

    Args:
        window_s: Statistics cover the arrivals of this many seconds before the report [s].
    """

    window_s: float
    stamps_ns: deque[int] = field(default_factory=deque)
    total: int = 0

    def add(self, stamp_ns: int) -> None:
        """One arrival at ``stamp_ns`` (monotonic)."""
        self.stamps_ns.append(stamp_ns)
        self.total += 1

    def summary(self, now_ns: int) -> RateSummary:
        """Statistics of the arrivals within the window ending at ``now_ns``."""
        horizon = now_ns - int(self.window_s * 1e9)
        stamps = self.stamps_ns
        while stamps and stamps[0] < horizon:
            stamps.popleft()
        if len(stamps) < 2:
            return RateSummary(len(stamps), 0.0, 0.0, 0.0, 0.0)
        values = list(stamps)
        periods = [(b - a) / 1e9 for a, b in itertools.pairwise(values)]
        mean = sum(periods) / len(periods)
        std = math.sqrt(sum((p - mean) ** 2 for p in periods) / len(periods))
        return RateSummary(
            len(values), 1.0 / mean if mean > 0 else math.inf, min(periods), max(periods), std
        )


def _relative(prefix: str, key_expr: str) -> str:
    return key_expr.removeprefix(prefix + "/")


# -- topic list ----------------------------------------------------------------------------------


@dataclass
class TopicInfo:
    """What ``topic list`` knows of one key.

    Attributes:
        key: Key under the prefix.
        types: Short names of the message types published on it.
        sessions: Zenoh ids of the sessions holding a publisher token for it.
        rate_hz: Messages per second seen in the window (None: not measured).
    """

    key: str
    types: set[str] = field(default_factory=set)
    sessions: set[str] = field(default_factory=set)
    rate_hz: float | None = None

    def as_json(self) -> dict[str, Any]:
        """The ``--json`` object of this topic."""
        return {
            "key": self.key,
            "types": sorted(self.types),
            "publishers": len(self.sessions),
            "sessions": sorted(self.sessions),
            "rate_hz": self.rate_hz,
        }


def collect_topics(
    bus: Any, *, verbose: bool, window_s: float, timeout_s: float = 1.0
) -> list[TopicInfo]:
    """The stack's topics from the publisher tokens.

    And, ``verbose``, from ``window_s`` of traffic on ``<prefix>/**``: rates, and keys published
    without a token.
    """
    from mobman.bus import Keys

    keys = Keys(bus.prefix)
    topics: dict[str, TopicInfo] = {}
    for token_key in bus.liveliness_keys(keys.publisher_tokens(), timeout_s=timeout_s):
        token = keys.parse_publisher_token(token_key)
        if token is None:
            continue
        topic = topics.setdefault(token.key, TopicInfo(token.key))
        topic.types.add(short_name(token.schema))
        topic.sessions.add(token.session)
    if verbose:
        counts: dict[str, int] = {}
        sub = bus.subscriber(keys.all(), None, mode="queue")
        deadline = time.monotonic() + window_s
        while (remaining := deadline - time.monotonic()) > 0:
            got = sub.recv(remaining)
            if got is None:
                continue
            key = _relative(bus.prefix, got.key_expr)
            counts[key] = counts.get(key, 0) + 1
            topics.setdefault(key, TopicInfo(key)).types.add(short_name(got.message.schema_name))
        sub.close()
        for key, topic in topics.items():
            topic.rate_hz = counts.get(key, 0) / window_s
    return [topics[k] for k in sorted(topics)]


def format_topics(topics: list[TopicInfo], *, verbose: bool) -> str:
    """Aligned columns: key, type, publishers (``-v``: rate and publishing sessions)."""
    header = ["KEY", "TYPE", "PUBLISHERS"] + (["RATE [Hz]", "SESSIONS"] if verbose else [])
    rows = [header]
    for t in topics:
        row = [t.key, "|".join(sorted(t.types)) or "?", str(len(t.sessions))]
        if verbose:
            row += [
                f"{t.rate_hz:.1f}" if t.rate_hz is not None else "-",
                ",".join(s[:8] for s in sorted(t.sessions)) or "-",
            ]
        rows.append(row)
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines) + "\n"


# -- commands ------------------------------------------------------------------------------------


def run_echo(bus_options: service.BusOptions, key: str, count: int, as_json: bool) -> None:
    """Print the valid messages on ``key`` (under the prefix) until ``count`` or Ctrl-C."""
    seen = 0
    with service.cli_bus(bus_options, require=False) as bus:
        sub = bus.subscriber(bus.key(key), None, mode="queue")
        try:
            for got in sub:
                if as_json:
                    _write(to_json_line(got.key_expr, got.message) + "\n")
                else:
                    header = f"# {_relative(bus.prefix, got.key_expr)} [{short_name(got.message.schema_name)}]\n"
                    _write(header + to_text(got.message) + "---\n")
                seen += 1
                if count and seen >= count:
                    break
        except (KeyboardInterrupt, BrokenPipeError):
            pass


@topic_app.command("list")
@service.with_bus_options
def topic_list(
    verbose: bool = typer.Option(
        False, "--verbose", "-v", help="Also measure the rates and list the publishing sessions."
    ),
    window_s: float = typer.Option(1.0, "--window", help="-v: how long to measure the rates [s]."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object per topic and line."),
    *,
    bus_options: service.BusOptions,
) -> None:
    """List the stack's topics: key, message type, number of publishing sessions (even idle ones)."""
    if window_s <= 0:
        raise MobmanError(
            f"--window must be positive, got {window_s:g}",
            hint="pass a window in seconds, e.g. --window 1",
        )
    with service.cli_bus(bus_options, require=True) as bus:
        topics = collect_topics(bus, verbose=verbose, window_s=window_s)
    if as_json:
        _write("".join(json.dumps(t.as_json()) + "\n" for t in topics))
    elif not topics:
        typer.echo("no topics (no typed publisher on this prefix; check --prefix)", err=True)
    else:
        _write(format_topics(topics, verbose=verbose))


@topic_app.command("echo")
@service.with_bus_options
def topic_echo(
    key: str = KeyArg,
    count: int = typer.Option(0, "--count", "-n", help="Stop after N messages (0 = until Ctrl-C)."),
    as_json: bool = typer.Option(
        False, "--json", help="One JSON object per line: {key, type, message}."
    ),
    *,
    bus_options: service.BusOptions,
) -> None:
    """Print every valid message on a key expression (like ``ros2 topic echo``)."""
    run_echo(bus_options, key, count, as_json)


@topic_app.command("hz")
@service.with_bus_options
def topic_hz(
    key: str = KeyArg,
    window_s: float = typer.Option(
        10.0, "--window", help="Statistics over the arrivals of the last S seconds."
    ),
    reports: int = typer.Option(
        0, "--count", "-n", help="Stop after N reports (0 = until Ctrl-C)."
    ),
    *,
    bus_options: service.BusOptions,
) -> None:
    """Print the rate of a key and the min / max / std of its period every second (like ``ros2 topic hz``)."""
    if window_s <= 0:
        raise MobmanError(
            f"--window must be positive, got {window_s:g}",
            hint="pass a window in seconds, e.g. --window 10",
        )
    stats: dict[str, RateStats] = {}
    done = 0
    with service.cli_bus(bus_options, require=False) as bus:
        sub = bus.subscriber(bus.key(key), None, mode="queue")
        next_report = time.monotonic_ns() + 1_000_000_000
        try:
            while not reports or done < reports:
                remaining_s = (next_report - time.monotonic_ns()) / 1e9
                got = sub.recv(remaining_s) if remaining_s > 0 else None
                if got is not None:
                    stats.setdefault(got.key_expr, RateStats(window_s)).add(got.receive_ns)
                if time.monotonic_ns() < next_report:
                    continue
                next_report += 1_000_000_000
                done += 1
                _write(format_rates(bus.prefix, stats, time.monotonic_ns()))
        except (KeyboardInterrupt, BrokenPipeError):
            pass


def format_rates(prefix: str, stats: dict[str, RateStats], now_ns: int) -> str:
    """One report of ``topic hz``: per key, rate and period statistics (or that nothing came)."""
    if not stats:
        return "no messages yet\n"
    out = []
    for key_expr in sorted(stats):
        s = stats[key_expr].summary(now_ns)
        key = _relative(prefix, key_expr)
        if s.count < 2:
            out.append(f"{key}: no new messages\n")
            continue
        out.append(
            f"{key}: average rate: {s.rate_hz:.3f} Hz\n"
            f"\tmin: {s.min_period_s:.6f} s max: {s.max_period_s:.6f} s std dev: {s.std_period_s:.6f} s "
            f"window: {s.count}\n"
        )
    return "".join(out)


@topic_app.command("pub")
@service.with_bus_options
def topic_pub(
    key: str = typer.Argument(
        ..., help="Key under the prefix, e.g. 'twil/twil_backstepping/reference'."
    ),
    type_name: str = TypeArg,
    json_text: str = JsonArg,
    rate_hz: float = typer.Option(
        1.0, "--rate", "-r", help="Publish at this rate [Hz] until Ctrl-C."
    ),
    once: bool = typer.Option(False, "--once", "-1", help="Publish once and exit."),
    times: int = typer.Option(
        0, "--times", "-t", help="Publish N times and exit (0 = until Ctrl-C)."
    ),
    wait_s: float = typer.Option(
        1.0, "--wait", help="Wait this long for a subscriber before the first message [s]."
    ),
    *,
    bus_options: service.BusOptions,
) -> None:
    """Publish a typed message built from JSON (validated against TYPE), like ``ros2 topic pub``."""
    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise MobmanError(
            f"--rate must be a positive number of Hz, got {rate_hz:g}",
            hint="e.g. --rate 10, or --once",
        )
    if "*" in key or "$" in key:
        raise MobmanError(
            f"cannot publish on the key expression {key!r}",
            hint="give a concrete key (no wildcards)",
        )
    message_type = message_type_named(type_name)
    message = build_message(message_type, json_text)
    limit = 1 if once else times
    stop = service.stop_event_on_signals()
    with service.cli_bus(bus_options, require=True) as bus:
        pub = bus.publisher(bus.key(key), message_type)
        if not pub.wait_matched(wait_s):
            typer.echo(f"no subscriber on {key} yet; publishing anyway", err=True)
        typer.echo(
            f"publishing {message_type.__name__} on {key}"
            + (" once" if limit == 1 else f" {limit} times" if limit else "")
            + (f" at {rate_hz:g} Hz" if limit != 1 else "")
            + ("" if limit else " (Ctrl-C stops)"),
            err=True,
        )
        period_s = 1.0 / rate_hz
        next_s = time.monotonic()
        while not stop.is_set():
            pub.put(message)
            if limit and pub.sent >= limit:
                break
            next_s += period_s
            stop.wait(max(0.0, next_s - time.monotonic()))
        time.sleep(0.05)  # let the last put leave before the session closes
        typer.echo(f"published {pub.sent} message(s)", err=True)


def register(app: typer.Typer) -> None:
    """Add ``mobman topic …``, ``mobman call`` and the ``mobman echo`` alias."""
    app.add_typer(topic_app, name="topic")

    @app.command("call")
    @service.with_bus_options
    def call(
        key: str = typer.Argument(
            ...,
            help="Query key under the prefix, e.g. 'sim/stats' or 'supervisor/list_controllers'.",
        ),
        type_name: str = typer.Argument(..., help="Request type, e.g. Empty or StepRequest."),
        json_text: str = JsonArg,
        as_json: bool = typer.Option(
            False, "--json", help="One JSON object per reply: {key, type, message}."
        ),
        timeout_s: float = typer.Option(
            5.0, "--timeout", help="Wait at most this long for the replies [s]."
        ),
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Send a typed query built from JSON and print the replies (like ``ros2 service call``).

        An Error reply prints its code, message and hint and exits 1.
        """
        run_call(bus_options, key, type_name, json_text, as_json=as_json, timeout_s=timeout_s)

    @app.command("echo")
    @service.with_bus_options
    def echo(
        key: str = KeyArg,
        count: int = typer.Option(0, "--count", "-n", help="Stop after N messages (0 = forever)."),
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Alias of ``mobman topic echo --json``: every valid message as a JSON line."""
        run_echo(bus_options, key, count, True)


def run_call(
    bus_options: service.BusOptions,
    key: str,
    type_name: str,
    json_text: str,
    *,
    as_json: bool,
    timeout_s: float,
) -> None:
    """Send the query and print every reply; raises RemoteError on an Error reply.

    Raises:
        QueryTimeout: Nobody replied within ``timeout_s``.
        RemoteError: A reply was an Error (printed first with ``--json``).
    """
    from mobman.errors import ErrorCode, QueryTimeout, RemoteError
    from mobman.msgs import Error, codec

    message_type = message_type_named(type_name)
    request = build_message(message_type, json_text)
    with service.cli_bus(bus_options, require=True) as bus:
        full_key = bus.key(key)
        replies = bus.query_raw(
            full_key, codec.encode(request), codec.encoding_for(message_type), timeout_s=timeout_s
        )
    if not replies:
        raise QueryTimeout(full_key, timeout_s)
    failure: RemoteError | None = None
    for ok, payload, encoding in replies:
        schema = codec.schema_of_encoding(encoding)
        try:
            message = codec.decode_any(payload, schema, key_expr=full_key)
        except MessageError as exc:
            text = payload.decode("utf-8", "replace")[:4000]
            if not ok:
                failure = failure or RemoteError(full_key, "remote", text)
                continue
            raise MessageError(
                f"undecodable reply from {full_key} ({encoding}): {exc.message}: {text[:200]}"
            ) from None
        if as_json:
            _write(to_json_line(full_key, message) + "\n")
        elif not isinstance(message, Error):
            _write(f"# {short_name(message.schema_name)}\n" + to_text(message))
        if isinstance(message, Error) or not ok:
            err = (
                message
                if isinstance(message, Error)
                else Error(code=ErrorCode.REMOTE.value, message=str(message))
            )
            failure = failure or RemoteError(full_key, err.code, err.message, err.hint)
    if failure is not None:
        raise failure
