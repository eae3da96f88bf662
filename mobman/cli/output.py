"""How ``mobman`` commands report a project error and exit (one copy for every command group)."""

from __future__ import annotations

import json
from typing import NoReturn

import typer

from mobman.errors import MobmanError

__all__ = ["fail_with"]


def fail_with(error: MobmanError, as_json: bool) -> NoReturn:
    """Print ``error`` and exit 1.

    Args:
        error: The project error (its ``message`` and ``hint`` are reported).
        as_json: One JSON object ``{"error", "hint"}`` on stdout; else a red line on stderr.

    Raises:
        typer.Exit: Always, with code 1.
    """
    if as_json:
        typer.echo(json.dumps({"error": error.message, "hint": error.hint}))
    else:
        typer.secho(f"error: {error}", fg="red", err=True)
    raise typer.Exit(1)
