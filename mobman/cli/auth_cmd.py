"""``mobman auth``: credentials and access control for the authenticated deployment."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from mobman import CONFIG_DIR

auth_app = typer.Typer(
    help="Credentials and access control of an authenticated bus.", no_args_is_help=True
)


@auth_app.command("init")
def init(
    directory: Path = typer.Argument(
        ..., help="Where to write users.txt and one <user>.env per service."
    ),
    acl: Path = typer.Option(CONFIG_DIR / "acl.yaml", "--acl", help="Roles file."),
) -> None:
    """Create random passwords for every user of the roles file (keep the directory secret)."""
    from mobman.bus.acl import load_roles, write_credentials

    passwords = write_credentials(load_roles(acl), directory)
    typer.echo(
        f"wrote {directory}/users.txt and {len(passwords)} .env files ({', '.join(sorted(passwords))})"
    )


@auth_app.command("acl")
def show_acl(
    acl: Path = typer.Option(CONFIG_DIR / "acl.yaml", "--acl", help="Roles file."),
    prefix: str = typer.Option("mobman", "--prefix", help="Key prefix of the stack."),
) -> None:
    """Print the router's Zenoh access_control configuration generated from the roles file."""
    from mobman.bus.acl import access_control, load_roles

    typer.echo(json.dumps(access_control(load_roles(acl), prefix), indent=2))


def register(app: typer.Typer) -> None:
    """Add the ``auth`` group."""
    app.add_typer(auth_app, name="auth")
