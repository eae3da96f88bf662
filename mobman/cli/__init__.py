"""The ``mobman`` command line (in the style of ``ros2 control …`` and ``ros2 bag …``)."""

from __future__ import annotations

import sys

import typer

from mobman.errors import MobmanError

app = typer.Typer(
    name="mobman",
    help="Control stack for the Twil + Barrett WAM mobile manipulator over Zenoh.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
# Command groups: each module exposes register(app). One line per module.
from mobman.cli import bus_cmds, model, schemas_cmd  # noqa: E402

bus_cmds.register(app)
schemas_cmd.register(app)
model.register(app)
__import__("mobman.cli.bag", fromlist=["register"]).register(app)  # mobman bag, view, plot
__import__("mobman.cli.ident_cmd", fromlist=["register"]).register(app)  # mobman ident
__import__("mobman.cli.scenario", fromlist=["register"]).register(app)  # mobman scenario
__import__("mobman.cli.control", fromlist=["register"]).register(app)  # mobman control
__import__("mobman.cli.services_cmd", fromlist=["register"]).register(app)  # mobman sim, twil-host, …
__import__("mobman.cli.auth_cmd", fromlist=["register"]).register(app)  # mobman auth
__import__("mobman.cli.up", fromlist=["register"]).register(app)  # mobman up
__import__("mobman.cli.main_cmd", fromlist=["register"]).register(app)  # mobman main, scenario mobile_manipulator/fault


def main() -> None:
    """Console-script entry point: MobmanErrors become a one-line message and exit code 1."""
    try:
        app()
    except MobmanError as exc:
        typer.secho(f"error: {exc}", fg="red", err=True)
        sys.exit(1)
