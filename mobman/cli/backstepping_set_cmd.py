"""``mobman scenario backstepping_set``: the seeded set of random backstepping goals (issue 18)."""

from __future__ import annotations

from pathlib import Path

import typer


def register_scenario(scenario_app: typer.Typer) -> None:
    """Add ``backstepping_set`` to the ``mobman scenario`` group."""
    from mobman.cli.scenario import JsonOpt, LogOpt, PlacementOpt, PlotOpt, _finish, _place
    from mobman.scenarios.backstepping_set import DEFAULT_COUNT, DEFAULT_SEED

    @scenario_app.command("backstepping_set")
    def backstepping_set(
        seed: int = typer.Option(
            DEFAULT_SEED, "--seed", help="Seed of the goal set (numpy default_rng)."
        ),
        count: int = typer.Option(
            DEFAULT_COUNT,
            "--count",
            help="Goals in the set (>= 9: 3 near, 3 behind, 3 beside, the rest uniform).",
        ),
        only: list[int] | None = typer.Option(
            None, "--only", help="Run only this goal of the set (repeatable, by index)."
        ),
        json_file: Path | None = JsonOpt,
        plot_dir: Path | None = PlotOpt,
        log_dir: Path | None = LogOpt,
        placement: str | None = PlacementOpt,
    ) -> None:
        """Backstepping from (0, 0, 0) to each of a seeded set of random goals, lockstep.

        Goals within 3 m, any heading, behind, beside, a few cm away with a large turn; final errors
        in ground truth.
        """
        _place(placement)
        from mobman.scenarios import backstepping_set as m

        try:
            summary, data = m.run(seed=seed, count=count, indices=only or None, log_dir=log_dir)
        except ValueError as exc:
            typer.secho(f"error: {exc}", fg="red", err=True)
            raise typer.Exit(2) from None
        _finish(summary, data, m.plot, json_file, plot_dir)


__all__ = ["register_scenario"]
