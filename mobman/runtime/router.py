"""A Zenoh router in a Python process: what ``mobman up`` runs in place of the ``eclipse/zenoh``
container of ``docker-compose.yml`` when there is no container engine.

``python -m mobman.runtime.router --listen tcp/127.0.0.1:7447 [--prefix P]``

It opens a session in Zenoh's ``router`` mode (multicast scouting off, explicit endpoints), declares
the liveliness token ``<prefix>/alive/router`` and routes until SIGTERM/SIGINT. Peers that connect
to it learn each other through gossip and then talk directly, as they do behind ``zenohd``.
"""

from __future__ import annotations

from typing import Optional

import typer

from mobman.bus import Bus
from mobman.runtime.service import LeaseOpt, ListenOpt, PrefixOpt, bus_config, setup_logging, stop_event_on_signals


def run(
    listen: Optional[list[str]] = ListenOpt,
    prefix: Optional[str] = PrefixOpt,
    lease_ms: Optional[int] = LeaseOpt,
    log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
) -> None:
    """Route Zenoh traffic between the stack's processes until SIGTERM/SIGINT."""
    log = setup_logging("router", log_level)
    config = bus_config(prefix, "router", listen or ["tcp/127.0.0.1:7447"], None, False, lease_ms)
    stop = stop_event_on_signals()
    with Bus(config) as bus:
        bus.liveliness_token(bus.key("alive", "router"))
        log.info("routing on %s (prefix %s)", ", ".join(config.listen), config.prefix)
        while not stop.wait(0.5):
            pass
    log.info("router stopped")


cli_app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, help="A local Zenoh router.")
cli_app.command()(run)

if __name__ == "__main__":
    cli_app(prog_name="python -m mobman.runtime.router")

__all__ = ["run", "cli_app"]
