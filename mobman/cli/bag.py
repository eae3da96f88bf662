"""``mobman bag record|info|play|to-rerun``, ``mobman view`` and ``mobman plot`` (like ``ros2 bag``)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from mobman.runtime import service


def register(app: typer.Typer) -> None:
    """Add the ``bag`` group and the ``view`` and ``plot`` commands."""
    from services.recorder.service import record_command

    bag = typer.Typer(
        name="bag",
        help="Record, inspect, replay and convert MCAP recordings.",
        no_args_is_help=True,
    )
    bag.command("record")(record_command)

    @bag.command("info")
    def info(
        file: Path = typer.Argument(
            ..., help="Recording (FILE.mcap; split parts are found next to it)."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    ) -> None:
        """Duration, per-key counts and rates, schemas, lost counts."""
        from mobman.record.reader import bag_info, format_info

        summary = bag_info(file)
        typer.echo(json.dumps(summary.as_dict(), indent=2) if as_json else format_info(summary))

    @bag.command("play")
    @service.with_bus_options
    def play(
        file: Path = typer.Argument(..., help="Recording to play."),
        rate: float = typer.Option(
            1.0, "--rate", "-r", help="Playback speed (1 = recorded timing)."
        ),
        loop: bool = typer.Option(False, "--loop", "-l", help="Start over at the end."),
        start_offset: float = typer.Option(
            0.0, "--start-offset", help="Start this far into the recording [s]."
        ),
        until: float = typer.Option(
            0.0, "--until", help="Stop at this offset from the start [s] (0 = end)."
        ),
        topics: list[str] | None = typer.Option(
            None, "--topics", help="Key expressions to play (repeatable)."
        ),
        exclude: str | None = typer.Option(
            None, "--exclude", "-x", help="Regex of keys not to play."
        ),
        start_paused: bool = typer.Option(
            False, "--start-paused", help="Wait for <prefix>/player/resume."
        ),
        clock: float = typer.Option(
            0.0, "--clock", help="Publish <prefix>/player/clock at this rate [Hz] (0 = off)."
        ),
        delay: float = typer.Option(
            0.3, "--delay", help="Wait before playing [s] (subscriptions propagate)."
        ),
        progress: bool = typer.Option(
            True, "--progress/--no-progress", help="Show a progress bar."
        ),
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Publish a recording back onto Zenoh with its timing; control it with `mobman bag pause|resume|step|seek|rate|status`."""
        from mobman.bus import Bus
        from mobman.record.player import Player, PlayerOptions

        options = PlayerOptions(
            rate=rate,
            loop=loop,
            start_offset_s=start_offset,
            until_s=until,
            topics=tuple(topics or ()),
            exclude=exclude,
            start_paused=start_paused,
            clock_hz=clock,
            delay_s=delay,
        )
        stop = service.stop_event_on_signals()
        # no endpoint given: listen where the shell commands look (or join the stack holding it)
        config = bus_options.config(find="hub")
        where = [f"listening on {', '.join(config.listen)}"] if config.listen else []
        where += [f"connecting to {', '.join(config.connect)}"] if config.connect else []
        typer.echo(
            f"player: {'; '.join(where + ['controls: mobman bag status|pause|resume|step|seek|rate'])}",
            err=True,
        )
        with Bus(config) as bus:
            if progress:
                from rich.progress import (
                    BarColumn,
                    MofNCompleteColumn,
                    Progress,
                    TextColumn,
                    TimeElapsedColumn,
                )

                with Progress(
                    TextColumn("[bold]playing"),
                    BarColumn(),
                    MofNCompleteColumn(),
                    TextColumn("{task.fields[pos]:.2f} s"),
                    TimeElapsedColumn(),
                ) as bar:
                    task = bar.add_task("play", total=None, pos=0.0)

                    def on_progress(played: int, total: int, position_s: float) -> None:
                        bar.update(task, completed=played, total=total, pos=position_s)

                    player = Player(bus, file, options, on_progress)
                    player.run(stop)
            else:
                player = Player(bus, file, options)
                player.run(stop)
            player.close()
        typer.echo(f"played {player.played} messages")

    @bag.command("to-rerun")
    def to_rerun(
        file: Path = typer.Argument(..., help="Recording (FILE.mcap)."),
        output: Path = typer.Option(..., "-o", "--output", help="Output FILE.rrd."),
        urdf: Path | None = typer.Option(
            None, "--urdf", help="Robot description (default: attached to the recording)."
        ),
    ) -> None:
        """Convert a recording to a Rerun .rrd (robot, paths, efforts, status, estimates, blueprint)."""
        from mobman.viz.convert import mcap_to_rrd

        counts = mcap_to_rrd(file, output, urdf=urdf)
        typer.echo(f"wrote {output} from {sum(counts.values())} messages")

    from mobman.cli.bag_control import register_controls

    register_controls(bag)  # pause, resume, step, seek, rate, status of a running `bag play`
    app.add_typer(bag)

    @app.command("view")
    @service.with_bus_options
    def view(
        urdf: Path | None = typer.Option(
            None, "--urdf", help="Robot description (default robots/<world>.urdf)."
        ),
        world: str = typer.Option(
            "twil_wam", "--world", help="The robot file (packaged name or YAML path) of the URDF."
        ),
        save: Path | None = typer.Option(
            None, "--save", help="Write an .rrd instead of streaming to a viewer."
        ),
        url: str | None = typer.Option(None, "--url", help="gRPC URL of a running Rerun viewer."),
        spawn: bool = typer.Option(False, "--spawn", help="Start a Rerun viewer."),
        duration: float = typer.Option(
            0.0, "--duration", help="Stop after this many seconds (0 = until Ctrl-C)."
        ),
        foxglove: bool = typer.Option(
            False,
            "--foxglove",
            help="Serve a Foxglove WebSocket instead (needs the foxglove extra).",
        ),
        port: int = typer.Option(8765, "--port", help="--foxglove: TCP port of the server."),
        host: str = typer.Option(
            "127.0.0.1", "--host", help="--foxglove: address to bind (0.0.0.0 for other machines)."
        ),
        tf_rate: float = typer.Option(
            30.0, "--tf-rate", help="--foxglove: link transforms per second of sim time [Hz]."
        ),
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Show the live stack in Rerun, or with --foxglove serve it to Foxglove.

        Rerun: robot, paths, efforts, joints, status, estimates. Foxglove (ws://HOST:PORT):
        messages, link transforms, URDF.
        """
        from mobman.bus import Bus
        from mobman.viz.live import view_live

        stop = service.stop_event_on_signals()
        if foxglove:
            from mobman.viz.foxglove_live import serve_foxglove

            with service.cli_bus(bus_options, require=False) as bus:
                bridge = serve_foxglove(
                    bus,
                    host=host,
                    port=port,
                    world=world,
                    urdf=urdf,
                    tf_rate_hz=tf_rate,
                    stop=stop,
                    duration_s=duration,
                    ready=lambda p: typer.echo(f"foxglove: ws://{host}:{p}"),
                )
            typer.echo(f"served {bridge.messages} messages and {bridge.transforms} link transforms")
            return
        with Bus(bus_options.config()) as bus:
            n = view_live(
                bus,
                urdf=urdf,
                world=world,
                save=save,
                connect_url=url,
                spawn=spawn,
                stop=stop,
                duration_s=duration,
            )
        typer.echo(f"logged {n} messages")

    @app.command("plot")
    def plot(
        file: Path = typer.Argument(..., help="Recording (FILE.mcap)."),
        figure: str = typer.Option(
            ...,
            "--figure",
            help="open_loop, linearization, backstepping, identification or wam_step.",
        ),
        output: Path = typer.Option(Path("figures"), "-o", "--output", help="Output directory."),
    ) -> None:
        """Write PNG figures like the thesis's chapter 5 from a recording."""
        from mobman.viz.plots import figures_from_recording

        for path in figures_from_recording(file, figure, output):
            typer.echo(str(path))


__all__ = ["register"]
