"""What every service process shares: bus options on the command line, logging, signals."""

from __future__ import annotations

import logging
import signal
import threading
from typing import Optional

import typer

from mobman.bus.config import BusConfig, bus_config_from_env

# Typer option declarations reused by every service command (``mobman sim``, ``python -m services.sim``).
PrefixOpt = typer.Option(None, "--prefix", help="Key-expression namespace (default mobman).")
ZenohModeOpt = typer.Option(None, "--zenoh-mode", help="Zenoh mode: peer, client or router.")
ListenOpt = typer.Option(None, "--listen", help="Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.")
ConnectOpt = typer.Option(None, "--connect", help="Endpoint to connect to (repeatable).")
MulticastOpt = typer.Option(None, "--multicast/--no-multicast", help="Multicast scouting (default off).")
LeaseOpt = typer.Option(None, "--lease-ms", help="Zenoh lease [ms] (liveliness of frozen peers).")


def bus_config(
    prefix: Optional[str] = None,
    zenoh_mode: Optional[str] = None,
    listen: Optional[list[str]] = None,
    connect: Optional[list[str]] = None,
    multicast: Optional[bool] = None,
    lease_ms: Optional[int] = None,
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


def setup_logging(name: str, level: str = "INFO") -> logging.Logger:
    """Log lines ``time level service: message`` to stderr."""
    logging.basicConfig(level=level, format=f"%(asctime)s %(levelname)s {name}: %(message)s")
    return logging.getLogger(name)


def stop_event_on_signals() -> threading.Event:
    """An event set by SIGTERM or SIGINT, so a service loop ends cleanly and closes its session."""
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)
    return stop
