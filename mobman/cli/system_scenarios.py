"""``mobman scenario mobile_manipulator`` and ``mobman scenario fault``: the stack-level scenarios.

Both controllers at once; a controller host killed mid-motion.
"""

from __future__ import annotations

import math
from pathlib import Path

import typer


def register_scenarios(scenario_app: typer.Typer) -> None:
    """Add ``mobile_manipulator`` and ``fault`` to the ``mobman scenario`` group."""
    from mobman.cli.scenario import JsonOpt, LogOpt, PlacementOpt, PlotOpt, _finish, _place

    @scenario_app.command("mobile_manipulator")
    def mobile_manipulator(
        goal: tuple[float, float, float] = typer.Option(
            (1.0, 1.0, math.pi / 2), "--goal", help="Base goal X Y THETA [m, m, rad]."
        ),
        duration: float = typer.Option(
            30.0, "--duration", help="Simulated time [s] (the backstepping acceptance's 30 s)."
        ),
        seed: int = typer.Option(1234, "--seed", help="Seed of the reachable Cartesian tool goal."),
        json_file: Path | None = JsonOpt,
        plot_dir: Path | None = PlotOpt,
        log_dir: Path | None = LogOpt,
        placement: str | None = PlacementOpt,
        gain_schedule: bool = typer.Option(
            True,
            "--gain-schedule/--constant-k",
            help="The base's K's scheduled on the arm (default) or the constant K's of the arm's initial pose.",
        ),
        compare_k: bool = typer.Option(
            False,
            "--compare-k",
            help="Run with constant and with scheduled K's; the summary adds constant_k and the *_scheduled_over_constant ratios.",
        ),
    ) -> None:
        """Base to a goal pose (backstepping) while the arm goes home → initial, then to a Cartesian goal."""
        _place(placement)
        from mobman.scenarios import mobile_manipulator as m

        kwargs = {"duration_s": duration, "seed": seed, "log_dir": log_dir}
        if compare_k:
            summary, data = m.compare(base_goal=(goal[0], goal[1], goal[2]), **kwargs)
        else:
            summary, data = m.run(
                (goal[0], goal[1], goal[2]), gain_schedule=gain_schedule, **kwargs
            )
        _finish(summary, data, m.plot, json_file, plot_dir)

    @scenario_app.command("fault")
    def fault(
        kill_at: float = typer.Option(
            1.0, "--kill-at", help="Sim time at which the WAM host is killed [s]."
        ),
        duration: float = typer.Option(4.0, "--duration", help="Simulated time [s]."),
        json_file: Path | None = JsonOpt,
        plot_dir: Path | None = PlotOpt,
        log_dir: Path | None = LogOpt,
    ) -> None:
        """Kill the WAM controller host mid-motion: detection time, safe-command latency, fallback, final state."""
        try:
            from mobman.scenarios import fault as m
        except ImportError:
            typer.secho(
                "error: the fault scenario needs the supervisor's fallback mechanism (services/supervisor)",
                fg="red",
                err=True,
            )
            raise typer.Exit(2) from None
        summary, data = m.run(kill_at_s=kill_at, duration_s=duration, log_dir=log_dir)
        _finish(summary, data, m.plot, json_file, plot_dir)


__all__ = ["register_scenarios"]
