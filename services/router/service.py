"""The stack's Zenoh router, in Python.

What ``mobman up`` runs in place of the ``eclipse/zenoh`` container, and the router of the
authenticated deployment (``docker-compose.auth.yml``).

Peers that connect to it learn each other through gossip and then talk directly, as behind
``zenohd``. In the authenticated deployment every other service connects to it in client mode,
so all traffic passes through it. With ``--users`` it accepts only sessions
that present a user name and password from that dictionary; with ``--acl`` it applies the roles
of ``config/acl.yaml`` (default deny). It holds the liveliness token ``<prefix>/alive/router``.
"""

from __future__ import annotations

from pathlib import Path

import typer

from mobman.bus import Bus
from mobman.bus.acl import load_roles, router_overrides
from mobman.runtime import service


def run(
    acl: Path | None = typer.Option(
        None, "--acl", help="Roles file (config/acl.yaml): enforce access control."
    ),
    users: Path | None = typer.Option(
        None, "--users", help="user:password dictionary: require authentication."
    ),
    prefix: str | None = service.PrefixOpt,
    listen: list[str] | None = service.ListenOpt,
    connect: list[str] | None = service.ConnectOpt,
    multicast: bool | None = service.MulticastOpt,
    lease_ms: int | None = service.LeaseOpt,
) -> None:
    """Run a Zenoh router for the stack."""
    log = service.setup_logging("router")
    config = service.bus_config(
        prefix, "router", listen or ["tcp/127.0.0.1:7447"], connect, multicast, lease_ms
    )
    if users is not None and not users.is_file():
        typer.secho(
            f"error: users file {users} not found (create it with: mobman auth init DIR)",
            fg="red",
            err=True,
        )
        raise typer.Exit(2)
    overrides = router_overrides(load_roles(acl), config.prefix, users) if acl is not None else {}
    if acl is None and users is not None:
        overrides = {"transport/auth/usrpwd/dictionary_file": str(users)}
    stop = service.stop_event_on_signals()
    with Bus(config, zenoh_overrides=overrides) as bus:
        bus.liveliness_token(bus.key("alive", "router"))
        log.info(
            "router on %s (prefix %s, authentication %s, access control %s)",
            ", ".join(config.listen),
            config.prefix,
            "on" if users else "off",
            "on" if acl else "off",
        )
        while not stop.wait(0.5):  # wake regularly so signals are handled promptly
            pass
    log.info("router stopped")


cli_app = typer.Typer(add_completion=False, help="The Zenoh router of the stack.")
cli_app.command()(run)

__all__ = ["run", "cli_app"]
