"""The exception hierarchy: one root, each subclass carrying what is needed to debug and fix it.

Raise these at configure time. Inside a running loop, services catch them, fall back to the safe
command and count the fault; nothing derived from :class:`MobmanError` is allowed to end a loop.
"""

from __future__ import annotations

import enum
from typing import Any


class MobmanError(Exception):
    """Root of every error mobman raises on purpose.

    Args:
        message: What went wrong, in one sentence.
        hint: How to fix it (shown to users after the message).
        **data: Values that help debugging (kept in ``self.data``).
    """

    def __init__(self, message: str, *, hint: str = "", **data: Any) -> None:
        self.message = message
        self.hint = hint
        self.data = data
        text = message if not hint else f"{message} (fix: {hint})"
        super().__init__(text)


class ConfigError(MobmanError):
    """A configuration value is missing, of the wrong type or out of range.

    Args:
        key: Dotted path of the offending key, e.g. ``bus.mode``.
        expected: What would have been accepted.
        got: What was found.
    """

    def __init__(self, key: str, expected: str, got: Any, *, source: str = "") -> None:
        where = f" in {source}" if source else ""
        super().__init__(
            f"config key '{key}'{where}: expected {expected}, got {got!r}",
            hint=f"set '{key}' to {expected}",
            key=key,
            expected=expected,
            got=got,
            source=source,
        )
        self.key = key


class MessageError(MobmanError):
    """A payload could not be decoded or did not validate against its schema."""

    def __init__(
        self, message: str, *, key_expr: str = "", type_name: str = "", **data: Any
    ) -> None:
        super().__init__(
            message,
            hint="send a payload that validates against schemas/"
            + (f"mobman.{type_name}.json" if type_name else ""),
            key_expr=key_expr,
            type_name=type_name,
            **data,
        )
        self.key_expr = key_expr
        self.type_name = type_name


class BusError(MobmanError):
    """Zenoh could not be opened or an operation on it failed."""


class QueryTimeout(BusError):
    """A query got no reply within its timeout."""

    def __init__(self, key_expr: str, timeout_s: float) -> None:
        super().__init__(
            f"no reply from '{key_expr}' within {timeout_s:g} s",
            hint="check that the service answering it is running (mobman up) and on the same key prefix",
            key_expr=key_expr,
            timeout_s=timeout_s,
        )
        self.key_expr = key_expr
        self.timeout_s = timeout_s


class StackNotFound(BusError):
    """No mobman stack (nor any other peer) answered at the endpoints a command connects to."""

    def __init__(self, endpoints: tuple[str, ...], waited_s: float) -> None:
        super().__init__(
            f"no mobman stack at {', '.join(endpoints)} (waited {waited_s:g} s)",
            hint="start one with `mobman up --detach` (or `mobman bag play FILE`), or point to it with "
            "--connect ENDPOINT or MOBMAN_CONNECT=ENDPOINT; an authenticated stack refuses a session without "
            "credentials: log in with MOBMAN_BUS_USER, MOBMAN_BUS_PASSWORD and MOBMAN_BUS_MODE=client "
            "(set -a; . secrets/operator.env; set +a)",
            endpoints=endpoints,
            waited_s=waited_s,
        )
        self.endpoints = endpoints


#: How to fix each kind of refused switch (SwitchRejected.code).
SWITCH_HINTS = {
    "conflict": "deactivate the interfaces' holder in the same switch (--deactivate NAME), or pick a "
    "controller that claims other interfaces (mobman control list -v shows who holds what)",
    "unknown_controller": "load it first (mobman control load NAME), or check the name with mobman control list",
    "invalid_state": "activate only configured (inactive) controllers and deactivate only active ones "
    "(mobman control list shows their states)",
    "invalid": "check the request: each controller named once, activate and deactivate disjoint",
}


class SwitchRejected(MobmanError):
    """A switch refused by the supervisor before anything was done.

    Args:
        code: ``conflict``, ``unknown_controller``, ``invalid_state`` or ``invalid``.
        message: Why (names interfaces and holders for conflicts).
        dropped: The entries at fault (``mobman.msgs.DroppedController``).
    """

    def __init__(self, code: str, message: str, dropped: tuple[Any, ...] = ()) -> None:
        super().__init__(message, hint=SWITCH_HINTS.get(code, ""), code=code, dropped=dropped)
        self.code = code
        self.dropped = dropped


class EndpointTaken(BusError):
    """The endpoint a stack would listen on is already held by another process."""

    def __init__(self, endpoint: str, holder: str) -> None:
        super().__init__(
            f"{endpoint} is already taken by {holder}",
            hint="stop that one first (`mobman down` stops a stack started by `mobman up`), or start this one "
            "on another endpoint: `mobman up --endpoint tcp/127.0.0.1:7450` (and MOBMAN_CONNECT=tcp/127.0.0.1:7450 "
            "for the commands that talk to it)",
            endpoint=endpoint,
            holder=holder,
        )
        self.endpoint = endpoint
        self.holder = holder


class RemoteError(BusError):
    """A queryable answered with an Error reply."""

    def __init__(self, key_expr: str, code: str, message: str, hint: str = "") -> None:
        super().__init__(f"{key_expr}: {code}: {message}", hint=hint, key_expr=key_expr, code=code)
        self.key_expr = key_expr
        self.code = code
        self.remote_message = message


class ModelError(MobmanError):
    """A robot model cannot be built or evaluated (bad URDF, singular configuration, ...)."""


class UnreachableError(ModelError):
    """An inverse-kinematics target is outside the workspace or the joint limits."""


class ControllerError(MobmanError):
    """A controller was misconfigured or asked for something its lifecycle state forbids."""


class ErrorCode(enum.StrEnum):
    """Every ``Error.code`` a mobman service puts on the wire (snake_case; values are the strings).

    ``schemas/README.md`` has the table: code, meaning, what to do. A StrEnum (``str(code)`` is the value), so a code compares equal to its string and can be
    passed wherever a string is expected. :func:`error_code` gives the code of an exception.
    """

    # the bus (mobman.bus.session) and the runtime
    TIMEOUT = "timeout"  #: a service did not answer in time (QueryTimeout; host and sim calls)
    MALFORMED = "malformed"  #: a request that does not decode or validate
    MALFORMED_REPLY = "malformed_reply"  #: a reply that does not decode (caller side)
    REMOTE = "remote"  #: an error reply that is not a mobman Error (caller side)
    INTERNAL = "internal"  #: a handler raised something other than a MobmanError
    UNKNOWN_VERB = "unknown_verb"  #: a verb the component does not declare
    # controller lifecycle (hosts, supervisor)
    INVALID_STATE = "invalid_state"  #: the transition is not allowed in the controller's state
    INVALID_PARAMETERS = "invalid_parameters"  #: parameters the controller refuses
    UNKNOWN_CONTROLLER = "unknown_controller"  #: no controller of that name
    UNKNOWN_TYPE = "unknown_type"  #: no controller type of that name
    EXISTS = "exists"  #: a controller of that name is loaded already
    WRONG_ROBOT = "wrong_robot"  #: the controller commands another robot than the host's
    WRONG_HOST = "wrong_host"  #: the request names another host
    ACTIVATION_FAILED = "activation_failed"  #: the controller's activation raised
    NO_STATE = "no_state"  #: the host has received no joint state to activate from
    # supervisor
    DEAD = "dead"  #: the controller's host is gone
    BUSY = "busy"  #: another change holds the supervisor's transaction lock
    NO_SIMULATOR = "no_simulator"  #: the simulator is not known yet
    NO_HOST = "no_host"  #: no host given and more than one is alive
    NO_EVENT = "no_event"  #: no activity published yet
    CONFLICT = "conflict"  #: a switch wants an interface another controller holds
    INVALID = "invalid"  #: a malformed switch (a name twice, activate and deactivate overlap)
    # a MobmanError raised by a handler: the code of the nearest class (error_code)
    ERROR = "error"  #: a MobmanError of no more specific kind
    CONFIG_ERROR = "config_error"  #: ConfigError: a configuration value is wrong
    MESSAGE_ERROR = "message_error"  #: MessageError: a message the handler built or read is bad
    BUS_ERROR = "bus_error"  #: BusError: a bus operation failed
    MODEL_ERROR = "model_error"  #: ModelError: a model cannot be built or evaluated
    UNREACHABLE = "unreachable"  #: UnreachableError: an IK target out of reach
    CONTROLLER_ERROR = "controller_error"  #: ControllerError: a controller refused the request
    RECORDING_ERROR = "recording_error"  #: RecordingError (mobman.record): a recording is bad


#: The code of each MobmanError class, by class name (the nearest class in the MRO wins).
CLASS_CODES: dict[str, ErrorCode] = {
    "MobmanError": ErrorCode.ERROR,
    "ConfigError": ErrorCode.CONFIG_ERROR,
    "MessageError": ErrorCode.MESSAGE_ERROR,
    "BusError": ErrorCode.BUS_ERROR,
    "QueryTimeout": ErrorCode.TIMEOUT,
    "RemoteError": ErrorCode.REMOTE,
    "ModelError": ErrorCode.MODEL_ERROR,
    "UnreachableError": ErrorCode.UNREACHABLE,
    "ControllerError": ErrorCode.CONTROLLER_ERROR,
    "RecordingError": ErrorCode.RECORDING_ERROR,
}


def error_code(exc: BaseException) -> ErrorCode:
    """The wire code of an exception a handler raised.

    An exception carrying a ``code`` that is an :class:`ErrorCode` (``Refused``, ``SwitchRejected``,
    a re-raised ``RemoteError``) gives that code; else the code of the nearest class of
    :data:`CLASS_CODES` in its MRO (a ``QueryTimeout`` is ``timeout``); anything that is not a
    :class:`MobmanError` is ``internal``.
    """
    if not isinstance(exc, MobmanError):
        return ErrorCode.INTERNAL
    code = getattr(exc, "code", None)
    if isinstance(code, str):
        try:
            return ErrorCode(code)
        except ValueError:
            pass
    for cls in type(exc).__mro__:
        found = CLASS_CODES.get(cls.__name__)
        if found is not None:
            return found
    return ErrorCode.ERROR
