"""``mobman bag pause|resume|step|seek|rate|status``: control a running ``mobman bag play``.

    mobman bag status [--json]        file, position (time and %), rate, paused, loop
    mobman bag pause | resume
    mobman bag step [-n N]            publish the next N messages of a paused player (default 1)
    mobman bag seek T                 continue from T seconds after the recording's first message
    mobman bag rate [R]               set the playback speed (without R: print it)

Each is one query of the player (:func:`mobman.record.player.control_player`); every command
prints the player's state after it (``--json``: the ``PlayerStatus`` reply). With no endpoint
given they connect where ``mobman bag play`` listens by default (``tcp/127.0.0.1:7447`` or
``$MOBMAN_CONNECT``). Exit code 0 on success; 1 with a one-line ``error: …`` on stderr when no
player answers or it refused (``step`` on a playing player, a seek past the end).
"""

from __future__ import annotations

import json
from typing import Any, NoReturn

import typer

from mobman.runtime import service

JsonOpt = typer.Option(False, "--json", help="Print the player's status as JSON.")
WaitOpt = typer.Option(5.0, "--wait", help="How long to wait for the player to be reachable [s].")


def _fail(message: str) -> NoReturn:
    typer.secho(f"error: {' '.join(message.split())}", fg="red", err=True)
    raise typer.Exit(1)


def percent(position_s: float, duration_s: float) -> float:
    """Position as a percentage of the duration (100 for an empty or one-message recording)."""
    return 100.0 * position_s / duration_s if duration_s > 0 else 100.0


def describe(status: Any) -> str:
    """One line: ``paused at 1.500 s of 2.000 s (75.0 %), rate 1``."""
    state = "paused" if status.paused else "playing"
    return (
        f"{state} at {status.position_s:.3f} s of {status.duration_s:.3f} s "
        f"({percent(status.position_s, status.duration_s):.1f} %), rate {status.rate:g}"
    )


def status_table(status: Any) -> str:
    """The status as aligned ``field  value`` lines."""
    rows = [
        ("file", status.file or "?"),
        (
            "position",
            f"{status.position_s:.3f} s of {status.duration_s:.3f} s ({percent(status.position_s, status.duration_s):.1f} %)",
        ),
        ("rate", f"{status.rate:g}"),
        ("paused", "yes" if status.paused else "no"),
        ("loop", "yes" if status.loop else "no"),
        ("played", f"{status.played} messages"),
    ]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)


def _control(
    bus_options: service.BusOptions,
    wait_s: float,
    steps: list[tuple[str, Any]],
    timeout_s: float = 3.0,
) -> Any:
    """Send the queries ``steps`` (verb, request) in order; return the last status.

    Exits 1 with one line when no player answers, it answers with an error or a control did not take
    effect.
    """
    from mobman.errors import MobmanError, StackNotFound
    from mobman.record.player import control_player

    try:
        with service.cli_bus(bus_options, wait_s=wait_s) as bus:
            status = None
            for verb, request in steps:
                request = request(status) if callable(request) else request
                status = control_player(bus, verb, request, timeout_s=timeout_s)
                if not status.ok:
                    _fail(status.message or f"{verb} did not take effect")
            return status
    except StackNotFound as exc:
        _fail(
            f"no bag player at {', '.join(exc.endpoints)} (waited {wait_s:g} s) (fix: start one with "
            "`mobman bag play FILE`, or point to it with --connect ENDPOINT or MOBMAN_CONNECT=ENDPOINT)"
        )
    except MobmanError as exc:
        _fail(str(exc))


def _print(status: Any, as_json: bool, table: bool = False) -> None:
    from mobman.msgs import encode

    if as_json:
        typer.echo(json.dumps(json.loads(encode(status)), indent=2))
    else:
        typer.echo(status_table(status) if table else describe(status))


def register_controls(bag: typer.Typer) -> None:
    """Add the player controls to the ``bag`` group."""

    @bag.command("status")
    @service.with_bus_options
    def status(
        as_json: bool = JsonOpt, wait: float = WaitOpt, *, bus_options: service.BusOptions
    ) -> None:
        """Show a running player's file, position (time and %), rate, paused and loop."""
        _print(_control(bus_options, wait, [("status", None)]), as_json, table=True)

    @bag.command("pause")
    @service.with_bus_options
    def pause(
        as_json: bool = JsonOpt, wait: float = WaitOpt, *, bus_options: service.BusOptions
    ) -> None:
        """Pause a running player (resume, step or seek next)."""
        _print(_control(bus_options, wait, [("pause", None)]), as_json)

    @bag.command("resume")
    @service.with_bus_options
    def resume(
        as_json: bool = JsonOpt, wait: float = WaitOpt, *, bus_options: service.BusOptions
    ) -> None:
        """Resume a paused player, with the recorded spacing from now on."""
        _print(_control(bus_options, wait, [("resume", None)]), as_json)

    @bag.command("step")
    @service.with_bus_options
    def step(
        count: int = typer.Option(1, "--count", "-n", min=1, help="Messages to publish."),
        as_json: bool = JsonOpt,
        wait: float = WaitOpt,
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Publish the next message (or N) of a paused player now; it stays paused."""
        from mobman.msgs import BurstRequest

        verb, request = ("step", None) if count == 1 else ("burst", BurstRequest(n=count))
        _print(_control(bus_options, wait, [(verb, request)], timeout_s=15.0), as_json)

    @bag.command("seek")
    @service.with_bus_options
    def seek(
        time_s: float = typer.Argument(
            ..., metavar="T", help="Seconds after the recording's first message."
        ),
        as_json: bool = JsonOpt,
        wait: float = WaitOpt,
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Continue from the first message at or after T seconds into the recording."""
        from mobman.msgs import SeekRequest

        if not 0.0 <= time_s < float("inf"):
            _fail(f"seek {time_s:g}: give a time T ≥ 0 s")

        def within(status: Any) -> SeekRequest:
            if time_s > status.duration_s:
                _fail(
                    f"seek {time_s:g} s is past the end of {status.file} ({status.duration_s:.3f} s): give T ≤ {status.duration_s:.3f}"
                )
            return SeekRequest(time_s=time_s)

        _print(_control(bus_options, wait, [("status", None), ("seek", within)]), as_json)

    @bag.command("rate")
    @service.with_bus_options
    def rate(
        value: float | None = typer.Argument(
            None, metavar="[R]", help="Playback speed (1 = recorded timing); none: print it."
        ),
        as_json: bool = JsonOpt,
        wait: float = WaitOpt,
        *,
        bus_options: service.BusOptions,
    ) -> None:
        """Set a running player's speed without a jump (without R: print it)."""
        from mobman.msgs import SetRateRequest

        if value is None:
            _print(_control(bus_options, wait, [("get_rate", None)]), as_json)
            return
        if not 0.0 < value <= 1e6:
            _fail(f"rate {value:g}: give a speed R in (0, 1e6] (1 = recorded timing)")
        _print(_control(bus_options, wait, [("set_rate", SetRateRequest(rate=value))]), as_json)


__all__ = ["register_controls", "describe", "status_table", "percent"]
