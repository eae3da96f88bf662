"""``mobman model …``: introspection of the robot models (users and checks rely on it)."""

from __future__ import annotations

import typer

from mobman.cli import model_base, model_wam


def register(app: typer.Typer) -> None:
    """Add the ``model`` command group (twil, wmr, wam fk/ik)."""
    model_app = typer.Typer(
        help="Robot models: Twil K1…K8, wheeled-base classes, WAM FK/IK.", no_args_is_help=True
    )
    model_base.register(model_app)
    model_wam.register(model_app)
    app.add_typer(model_app, name="model")
