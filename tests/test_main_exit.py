"""``mobman main`` says when it failed: exit code, one-line summary and report of missed targets.

From scenario results, without running the suite.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from mobman.cli import app, main_cmd
from mobman.report import write_report
from mobman.scenarios.suite import Row, _lt


def result(name: str, rows: list[Row], error: str | None = None) -> dict[str, Any]:
    """One scenario's result as run_main returns it."""
    return {
        "name": name,
        "title": f"Title of {name}",
        "thesis": "",
        "rows": rows,
        "plots": [],
        "recordings": [],
        "error": error,
        "summary_file": None,
        "wall_s": 1.0,
    }


MET = result(
    "wam_step",
    [_lt("final joint error [rad]", 1e-4, 1e-3, "rad"), Row("final u − η", "0.1", "→ 0", None)],
)
MISSED = result(
    "backstepping_thesis",
    [_lt("position error [m]", 0.031, 0.02, "m"), _lt("heading error [rad]", 0.01, 0.035, "rad")],
)
FAILED = result("fault", [], error="Traceback …\nRuntimeError: boom")


def test_all_targets_met_exits_0() -> None:
    """Scenarios that meet every target (qualitative rows aside) give exit code 0."""
    assert main_cmd.exit_code([MET, MET]) == 0


def test_a_missed_target_exits_1() -> None:
    """One missed target among met ones gives exit code 1."""
    assert main_cmd.exit_code([MET, MISSED]) == 1


def test_allow_misses_keeps_a_failure_at_1() -> None:
    """--allow-misses turns misses into exit 0 but a scenario that raised still exits 1."""
    assert main_cmd.exit_code([MET, MISSED], allow_misses=True) == 0
    assert main_cmd.exit_code([MET, MISSED, FAILED], allow_misses=True) == 1


def test_missed_row_says_by_how_much() -> None:
    """A missed numeric bound carries how far it was missed; a met one carries nothing."""
    assert MISSED["rows"][0].missed_by == "0.011 m over (1.55×)"
    assert MISSED["rows"][1].missed_by == "" and MET["rows"][0].missed_by == ""


def test_outcome_line_names_scenario_metric_and_amount() -> None:
    """The terminal summary is one line naming the failed scenario, the missed one, its metric and amount."""
    line = main_cmd.outcome_line([MET, MISSED, FAILED])
    assert "\n" not in line
    assert (
        "failed: fault" in line
        and "backstepping_thesis: position error [m] 0.031" in line
        and "0.011 m over" in line
    )
    assert "heading error" not in line and "wam_step" not in line


def test_report_lists_missed_targets(tmp_path: Path) -> None:
    """report.md has a 'Targets missed' section with the scenario, metric, measured, target and amount."""
    text = write_report(tmp_path, [MET, MISSED], quick=True, wall_s=2.0).read_text()
    section = text.split("## Targets missed", 1)[1].split("\n## ", 1)[0]
    assert (
        "| Title of backstepping_thesis | position error [m] | 0.031 | < 0.02 m | 0.011 m over (1.55×) |"
        in section
    )
    assert "wam_step" not in section and "heading error" not in section


def test_report_without_misses_has_no_missed_section(tmp_path: Path) -> None:
    """When every target is met the report has no 'Targets missed' section."""
    assert (
        "## Targets missed" not in write_report(tmp_path, [MET], quick=True, wall_s=1.0).read_text()
    )


@pytest.mark.parametrize(
    ("results", "args", "code"),
    [([MET], [], 0), ([MET, MISSED], [], 1), ([MISSED], ["--allow-misses"], 0)],
)
def test_cli_exit_code_and_summary(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, results: list, args: list, code: int
) -> None:
    """`mobman main` exits with exit_code of its results and ends with the one-line summary."""
    monkeypatch.setattr(main_cmd, "run_main", lambda out, **kw: (Path(out) / "report.md", results))
    done = CliRunner().invoke(app, ["main", "--out", str(tmp_path), *args])
    assert done.exit_code == code, done.output
    assert done.output.strip().splitlines()[-1] == main_cmd.outcome_line(results)


def test_only_an_unknown_scenario_is_an_error(tmp_path: Path) -> None:
    """--only with a name not in the suite raises before running anything, naming the choices."""
    from mobman.errors import MobmanError

    with pytest.raises(MobmanError, match="no scenario 'nope'.*backstepping_thesis"):
        main_cmd.run_main(tmp_path, quick=True, only=["nope"])
