"""``mobman main [--quick] [--out DIR] [--only NAME …]``: the thesis end to end.

Runs every scenario of :mod:`mobman.scenarios.suite` against its stack over Zenoh (simulator,
controller hosts … as separate processes) with the recorder service beside it
(``out/<scenario>.mcap``), writes each summary (``out/<scenario>.json``), the figures
(``out/figures/<scenario>/*.png``) and ``out/report.md`` (metrics, targets, thesis values, and a list of
the targets missed and by how much). A scenario that fails is reported and the others still run.
Exit code (:func:`exit_code`): 1 if a scenario failed or missed one of its targets (with
``--allow-misses`` only if one failed), else 0; the last line printed says which missed what.
"""

from __future__ import annotations

import json
import time
import traceback
from pathlib import Path
from typing import Any

import typer


def _jsonable(value: Any) -> Any:
    import numpy as np

    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def misses(results: list[dict[str, Any]]) -> list[tuple[str, Any]]:
    """The missed targets of ``results`` (as :func:`run_main` returns them): (scenario name, row)."""
    return [(r["name"], row) for r in results for row in r["rows"] if row.ok is False]


def exit_code(results: list[dict[str, Any]], *, allow_misses: bool = False) -> int:
    """1 if a scenario failed (raised) or, unless ``allow_misses``, missed a target; else 0."""
    if any(r["error"] for r in results):
        return 1
    return 1 if misses(results) and not allow_misses else 0


def outcome_line(results: list[dict[str, Any]]) -> str:
    """One line for the terminal.

    The failed scenarios and every missed target with by how much, or that all met their targets.
    """
    failed = [r["name"] for r in results if r["error"]]
    missed = misses(results)
    parts = [f"failed: {', '.join(failed)}"] if failed else []
    if missed:
        scenarios = sorted({name for name, _ in missed})
        items = "; ".join(
            f"{name}: {row.metric} {row.measured} vs target {row.target}"
            + (f": {row.missed_by}" if row.missed_by else "")
            for name, row in missed
        )
        parts.append(f"{len(missed)} target(s) missed in {len(scenarios)} scenario(s): {items}")
    if not parts:
        return f"all {len(results)} scenario(s) met their targets"
    return " | ".join(parts)


def run_main(
    out_dir: Path, *, quick: bool = False, only: list[str] | None = None, echo: Any = None
) -> tuple[Path, list[dict[str, Any]]]:
    """Run the suite into ``out_dir``; returns (report path, per-scenario results)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from mobman.errors import MobmanError
    from mobman.report import write_report
    from mobman.scenarios.recording import record_stacks
    from mobman.scenarios.suite import jobs

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    available = jobs(quick)
    unknown = sorted(set(only or ()) - {j.name for j in available})
    if unknown:
        raise MobmanError(
            f"no scenario {', '.join(map(repr, unknown))} in the {'quick ' if quick else ''}suite",
            hint=f"--only one of {', '.join(j.name for j in available)}",
        )
    selected = [j for j in available if not only or j.name in only]
    results: list[dict[str, Any]] = []
    start = time.monotonic()
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
    ) as progress:
        task = progress.add_task("mobman main", total=len(selected))
        for job in selected:
            progress.update(task, description=f"{job.name:<26}")
            t0 = time.monotonic()
            plot_dir = out_dir / "figures" / job.name
            result: dict[str, Any] = {
                "name": job.name,
                "title": job.title,
                "thesis": job.thesis,
                "rows": [],
                "plots": [],
                "recordings": [],
                "error": None,
                "summary_file": None,
            }
            with record_stacks(out_dir / job.name) as recordings:
                try:
                    summary, plots = job.run(out_dir / "logs" / job.name, plot_dir)
                    result["plots"] = [Path(p) for p in plots]
                    summary_file = out_dir / f"{job.name}.json"
                    summary_file.write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
                    result["summary_file"] = summary_file
                    result["rows"] = job.check(summary)
                except Exception:  # one failing scenario must not stop the others
                    result["error"] = traceback.format_exc()
            result["recordings"] = [p for p in recordings if p.exists()]
            result["wall_s"] = time.monotonic() - t0
            results.append(result)
            bad = [
                f"{r.metric} ({r.missed_by})" if r.missed_by else r.metric
                for r in result["rows"]
                if r.ok is False
            ]
            state = (
                "[red]error[/]"
                if result["error"]
                else ("[yellow]missed: " + ", ".join(bad) + "[/]" if bad else "[green]ok[/]")
            )
            progress.console.print(f"{job.name:<26} {state} ({result['wall_s']:.0f} s)")
            progress.advance(task)
    report = write_report(out_dir, results, quick=quick, wall_s=time.monotonic() - start)
    return report, results


def register(app: typer.Typer) -> None:
    """Add ``mobman main`` (and the ``mobile_manipulator`` / ``fault`` scenarios to ``mobman scenario``)."""

    @app.command("main")
    def main(
        quick: bool = typer.Option(
            False, "--quick", help="A short version for CI (fewer, shorter scenarios)."
        ),
        out: Path = typer.Option(
            Path("out"), "--out", help="Output directory (recordings, figures, report.md)."
        ),
        only: list[str] | None = typer.Option(
            None, "--only", help="Run only this scenario (repeatable), e.g. backstepping_thesis."
        ),
        allow_misses: bool = typer.Option(
            False,
            "--allow-misses",
            help="Exit 0 when scenarios only miss targets (1 still when one fails).",
        ),
    ) -> None:
        """Run every thesis experiment against the stack, record each, write out/report.md; exit 1 if one missed a target."""
        report, results = run_main(out, quick=quick, only=only)
        typer.echo(f"report: {report}")
        code = exit_code(results, allow_misses=allow_misses)
        typer.secho(
            outcome_line(results), fg="red" if code else ("yellow" if misses(results) else "green")
        )
        raise typer.Exit(code)

    from mobman.cli.scenario import scenario_app
    from mobman.cli.system_scenarios import register_scenarios

    register_scenarios(scenario_app)


__all__ = ["register", "run_main", "exit_code", "misses", "outcome_line"]
