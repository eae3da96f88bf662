"""``mobman schemas``: write or check the JSON Schemas in schemas/."""

from __future__ import annotations

from pathlib import Path

import typer

from mobman import SCHEMAS_DIR


def register(app: typer.Typer) -> None:
    """Add the ``schemas`` command."""

    @app.command("schemas")
    def schemas(
        write: bool = typer.Option(False, "--write", help="Regenerate the files."),
        directory: Path = typer.Option(SCHEMAS_DIR, "--dir", help="Schema directory."),
    ) -> None:
        """Check (default) or regenerate the JSON Schemas generated from mobman.msgs."""
        from mobman.msgs.schema import drift, write_all

        if write:
            files = write_all(directory)
            typer.echo(f"wrote {len(files)} schemas to {directory}")
            return
        problems = drift(directory)
        if problems:
            typer.secho(
                "stale or missing: " + ", ".join(problems) + " (run: mobman schemas --write)",
                fg="red",
                err=True,
            )
            raise typer.Exit(1)
        typer.echo(f"schemas in {directory} match mobman.msgs")
