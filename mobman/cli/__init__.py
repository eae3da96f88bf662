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
    rich_markup_mode=None,  # help texts are plain: units like [s] stay visible
    add_completion=False,
)
# Command groups: each module exposes register(app).
from mobman.cli import (
    auth_cmd,  # mobman auth
    bag,  # mobman bag, view, plot
    bus_cmds,  # mobman ping, pong
    control,  # mobman control
    ident_cmd,  # mobman ident
    main_cmd,  # mobman main (+ scenario mobile_manipulator, fault)
    model,  # mobman model
    robot_cmd,  # mobman robot inspect, init
    scenario,  # mobman scenario
    schemas_cmd,  # mobman schemas
    services_cmd,  # mobman sim, twil-host, wam-host, ident-service, router
    topic_cmds,  # mobman topic list/echo/hz/pub, call, echo
    up,  # mobman up
)

for _module in (
    bus_cmds,
    topic_cmds,
    schemas_cmd,
    model,
    robot_cmd,
    bag,
    ident_cmd,
    scenario,
    control,
    services_cmd,
    auth_cmd,
    up,
    main_cmd,
):
    _module.register(app)


def main() -> None:
    """Console-script entry point: MobmanErrors become a one-line message and exit code 1."""
    try:
        app()
    except MobmanError as exc:
        typer.secho(f"error: {exc}", fg="red", err=True)
        sys.exit(1)
