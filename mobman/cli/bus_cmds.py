"""``mobman ping`` and ``mobman pong``: measure the bus.

``mobman topic …`` and ``mobman echo`` are in :mod:`mobman.cli.topic_cmds`.
"""

from __future__ import annotations

import typer

from mobman.runtime import service


def register(app: typer.Typer) -> None:
    """Add the bus commands."""

    @app.command("pong")
    @service.with_bus_options
    def pong(
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Run an echo service: every JointState on <prefix>/ping is sent back on <prefix>/pong."""
        from mobman.bus.tools import run_pong

        config = bus_options.config()
        stop = service.stop_event_on_signals()
        n = run_pong(config, stop)
        typer.echo(f"pong: echoed {n} messages")

    @app.command("ping")
    @service.with_bus_options
    def ping(
        count: int = typer.Option(1000, "--count", "-n", help="Round trips to time."),
        spawn: bool = typer.Option(
            True, "--spawn/--no-spawn", help="Start a local pong process first."
        ),
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Time typed round trips to a pong service (two real processes over Zenoh)."""
        # With --spawn and no endpoint, ping and its pong meet on a port of their own (not the stack's).
        run_ping_command(count, spawn, bus_options.config(find="none" if spawn else "stack"))


def run_ping_command(count: int, spawn: bool, config) -> None:  # type: ignore[no-untyped-def]
    """Start a pong process (optional), wait for its liveliness, ping it, print a table."""
    import sys as _sys
    import tempfile
    from pathlib import Path

    from rich.console import Console
    from rich.table import Table

    from mobman.bus import Bus
    from mobman.bus.tools import run_ping
    from mobman.runtime.launch import ProcessGroup, bus_args, free_port

    console = Console()
    if spawn and not config.listen and not config.connect:
        port = free_port()
        config = config.with_overrides(listen=(f"tcp/127.0.0.1:{port}",))
        pong_config = config.with_overrides(listen=(), connect=(f"tcp/127.0.0.1:{port}",))
    else:
        pong_config = config
    with ProcessGroup(Path(tempfile.mkdtemp(prefix="mobman-ping-"))) as group, Bus(config) as bus:
        if spawn:
            proc = group.start_module("pong", "mobman.cli", ["pong", *bus_args(pong_config)])
            watcher = bus.liveliness_watcher(bus.key("alive", "pong"))
            if not watcher.wait_for(bus.key("alive", "pong"), True, 15.0):
                console.print(f"[red]pong did not come up[/red]\n{proc.log_tail()}")
                raise typer.Exit(1)
            console.print(
                f"pong process {proc.pid} is alive on {pong_config.connect or pong_config.listen}"
            )
        stats = run_ping(bus, count)
    table = Table(title=f"mobman ping: {stats.count} typed JointState round trips")
    for col in ("count", "lost", "p50 [µs]", "p99 [µs]", "max [µs]"):
        table.add_column(col, justify="right")
    table.add_row(
        str(stats.count),
        str(stats.lost),
        f"{stats.p50_us:.0f}",
        f"{stats.p99_us:.0f}",
        f"{stats.max_us:.0f}",
    )
    console.print(table)
    if stats.count == 0:
        raise typer.Exit(1)
    _sys.stdout.flush()
