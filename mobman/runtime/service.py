"""What every service process shares: bus options on the command line, logging, signals."""

from __future__ import annotations

import contextlib
import functools
import inspect
import logging
import os
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import typer

from mobman.bus.config import BusConfig, bus_config_from_env, endpoint_host_port, stack_endpoints
from mobman.errors import ConfigError

# Typer option declarations reused by every service command (``mobman sim``, ``python -m services.sim``).
PrefixOpt = typer.Option(None, "--prefix", help="Key-expression namespace (default mobman).")
ZenohModeOpt = typer.Option(None, "--zenoh-mode", help="Zenoh mode: peer, client or router.")
ListenOpt = typer.Option(
    None, "--listen", help="Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447."
)
ConnectOpt = typer.Option(None, "--connect", help="Endpoint to connect to (repeatable).")
MulticastOpt = typer.Option(
    None, "--multicast/--no-multicast", help="Multicast scouting (default off)."
)
LeaseOpt = typer.Option(None, "--lease-ms", help="Zenoh lease [ms] (liveliness of frozen peers).")


def bus_config(
    prefix: str | None = None,
    zenoh_mode: str | None = None,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    multicast: bool | None = None,
    lease_ms: int | None = None,
    base: BusConfig | None = None,
) -> BusConfig:
    """Defaults (or ``base`` from a file), then ``MOBMAN_BUS_*`` environment, then CLI values."""
    config = bus_config_from_env(base)
    return config.with_overrides(
        prefix=prefix,
        mode=zenoh_mode,
        listen=tuple(listen) if listen else None,
        connect=tuple(connect) if connect else None,
        multicast=multicast,
        lease_ms=lease_ms,
    )


@dataclass(frozen=True)
class BusOptions:
    """The bus options of one command line (None = not given: environment, file or default).

    Attributes:
        prefix: ``--prefix``.
        zenoh_mode: ``--zenoh-mode``.
        listen: ``--listen`` (repeatable).
        connect: ``--connect`` (repeatable).
        multicast: ``--multicast/--no-multicast``.
        lease_ms: ``--lease-ms``.
    """

    prefix: str | None = None
    zenoh_mode: str | None = None
    listen: list[str] | None = None
    connect: list[str] | None = None
    multicast: bool | None = None
    lease_ms: int | None = None

    def config(
        self, base: BusConfig | None = None, *, find: Literal["stack", "hub", "none"] = "stack"
    ) -> BusConfig:
        """Defaults (or ``base``), then ``MOBMAN_BUS_*``, then these options (:func:`bus_config`).

        Then, if nothing says where to listen or connect, where the local stack is.

        Args:
            base: Values from a file.
            find: With no endpoint given: ``stack`` connects to the stack's endpoint
                (``$MOBMAN_CONNECT`` or ``tcp/127.0.0.1:7447``, retrying until it is up);
                ``hub`` (a bag player, a lone simulator: a process others look for) listens on
                it when it is free and connects to it when a stack holds it; ``none`` leaves the
                config as it is.

        Raises:
            ConfigError: A value of the wrong form.
        """

        def build(on: BusConfig | None) -> BusConfig:
            return bus_config(
                self.prefix,
                self.zenoh_mode,
                self.listen,
                self.connect,
                self.multicast,
                self.lease_ms,
                base=on,
            )

        try:
            config = build(base)
        except ConfigError as exc:
            # client mode from the environment (MOBMAN_BUS_MODE=client, as an authenticated
            # operator runs) is checked before the command line's endpoints are applied: a client
            # connects to the --connect given, else to the stack's
            connect = (
                tuple(self.connect)
                if self.connect
                else (stack_endpoints() if find != "none" else ())
            )
            if exc.key != "bus.connect" or not connect:
                raise
            return build((base or BusConfig()).with_overrides(connect=connect))
        if (
            find == "none"
            or config.listen
            or config.connect
            or config.mode == "router"
            or config.config_file
        ):
            return config
        endpoints = stack_endpoints()
        if find == "hub" and endpoint_free(endpoints[0]):
            return config.with_overrides(listen=endpoints[:1])
        return config.with_overrides(connect=endpoints)


#: (parameter, typer option, annotation) of every bus option, in help order.
_BUS_PARAMETERS: tuple[tuple[str, Any, Any], ...] = (
    ("prefix", PrefixOpt, str | None),
    ("zenoh_mode", ZenohModeOpt, str | None),
    ("listen", ListenOpt, list[str] | None),
    ("connect", ConnectOpt, list[str] | None),
    ("multicast", MulticastOpt, bool | None),
    ("lease_ms", LeaseOpt, int | None),
)

F = TypeVar("F", bound=Callable[..., Any])


def with_bus_options(command: F) -> F:
    """Give a typer command the bus options as one argument, ``bus_options: BusOptions``.

    The options: ``--prefix``, ``--zenoh-mode``, ``--listen``, ``--connect``,
    ``--multicast/--no-multicast``, ``--lease-ms``. The command declares ``bus_options``
    keyword-only, without a default.
    """
    signature = inspect.signature(command)
    if "bus_options" not in signature.parameters:
        raise TypeError(
            f"{command.__name__} must take a keyword-only 'bus_options: BusOptions' parameter"
        )
    kept = [p for name, p in signature.parameters.items() if name != "bus_options"]
    added = [
        inspect.Parameter(
            name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=annotation
        )
        for name, option, annotation in _BUS_PARAMETERS
    ]

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        options = BusOptions(**{name: kwargs.pop(name, None) for name, _, _ in _BUS_PARAMETERS})
        return command(*args, bus_options=options, **kwargs)

    wrapper.__signature__ = signature.replace(parameters=[*kept, *added])  # type: ignore[attr-defined]
    annotations = {
        k: v for k, v in getattr(command, "__annotations__", {}).items() if k != "bus_options"
    }
    annotations.update({name: annotation for name, _, annotation in _BUS_PARAMETERS})
    wrapper.__annotations__ = annotations
    return wrapper  # type: ignore[return-value]


def endpoint_free(endpoint: str) -> bool:
    """Whether nothing listens on the ``tcp/<host>:<port>`` endpoint (a bind succeeds)."""
    import socket

    try:
        host, port = endpoint_host_port(endpoint)
    except Exception:
        return False
    with socket.socket(
        socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM
    ) as probe:
        # As a listener binds (Zenoh's does): connections of a stack just stopped, lingering in
        # TIME_WAIT, do not make the port taken; a listening socket does.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError:
            return False
    return True


@contextlib.contextmanager
def cli_bus(
    options: BusOptions,
    *,
    require: bool = True,
    wait_s: float = 5.0,
    find: Literal["stack", "hub", "none"] = "stack",
) -> Iterator[Any]:
    """Open the bus of a command that talks to a stack and wait until a peer is linked.

    For ``mobman control …``, ``topic …``, ``call``: connect where :meth:`BusOptions.config` says,
    and wait for the link so the first query is routed rather than timing out.

    Args:
        options: The command's bus options.
        require: Raise :class:`~mobman.errors.StackNotFound` when no peer links within ``wait_s``
            (queries); False only says so on stderr and keeps waiting in the background (echo).
        wait_s: How long to wait for a link [s].
        find: See :meth:`BusOptions.config`.

    Yields:
        The open :class:`~mobman.bus.Bus` (closed on exit).
    """
    import sys

    from mobman.bus import Bus
    from mobman.errors import StackNotFound

    config = options.config(find=find)
    with Bus(config) as bus:
        if config.connect and not bus.wait_connected(wait_s):
            if require:
                raise StackNotFound(config.connect, wait_s)
            sys.stderr.write(
                f"waiting for a stack at {', '.join(config.connect)} "
                f"(start one with `mobman up --detach` or `mobman bag play FILE`; or --connect / MOBMAN_CONNECT)\n"
            )
        yield bus


def setup_logging(name: str, level: str = "INFO") -> logging.Logger:
    """Log lines ``time level service: message`` to stderr."""
    logging.basicConfig(level=level, format=f"%(asctime)s %(levelname)s {name}: %(message)s")
    return logging.getLogger(name)


#: Environment variable: SCHED_FIFO priority (1–99) of the control path's threads, 0 or unset = off.
RT_PRIORITY_ENV = "MOBMAN_RT_PRIORITY"


def apply_realtime_priority(who: str, environ: dict[str, str] | None = None) -> int:
    """Run this process's threads under SCHED_FIFO at ``$MOBMAN_RT_PRIORITY``.

    As a real robot's control loop runs (ros2_control's controller manager does the same): a thread
    of the control path that wakes up preempts every ordinary process at once, whatever the
    observers load.

    Call it before the bus opens: the threads created afterwards (Zenoh's runtime, the bus's
    alarm thread) inherit the policy. Only for processes whose threads block between ticks (the
    simulator in realtime mode, controller hosts): a SCHED_FIFO thread that never blocks keeps a
    core. Without the right (root or CAP_SYS_NICE) it logs a warning and leaves the process as
    it is.

    Returns:
        The priority applied (0: none).

    Raises:
        ConfigError: The variable is not an integer in [0, 99].
    """
    from mobman.errors import ConfigError

    raw = (os.environ if environ is None else environ).get(RT_PRIORITY_ENV, "").strip()
    if not raw:
        return 0
    try:
        priority = int(raw)
    except ValueError:
        raise ConfigError(RT_PRIORITY_ENV, "an integer in [0, 99]", raw) from None
    if not 0 <= priority <= 99:
        raise ConfigError(RT_PRIORITY_ENV, "an integer in [0, 99]", raw)
    if priority == 0:
        return 0
    log = logging.getLogger(who)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        log.warning(
            "cannot run under SCHED_FIFO priority %d (%s): needs root or CAP_SYS_NICE; running as an ordinary process",
            priority,
            exc,
        )
        return 0
    log.info("control path: SCHED_FIFO priority %d", priority)
    return priority


def stop_event_on_signals() -> threading.Event:
    """An event set by SIGTERM or SIGINT, so a service loop ends cleanly and closes its session."""
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    return stop
