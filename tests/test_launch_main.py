"""``mobman main --quick`` (the CI version of the README's main command) into a temporary directory."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """One quick run of the suite."""
    from mobman.cli.main_cmd import run_main

    out = tmp_path_factory.mktemp("main")
    report, results = run_main(out, quick=True)
    return out, results


def test_report_lists_every_scenario(quick) -> None:  # type: ignore[no-untyped-def]
    """out/report.md exists and has a section for every scenario of the quick suite."""
    from mobman.scenarios.suite import jobs

    out, _ = quick
    text = (out / "report.md").read_text()
    for job in jobs(quick=True):
        assert f"## {job.title}" in text


def test_every_scenario_ran_and_was_recorded(quick) -> None:  # type: ignore[no-untyped-def]
    """Every scenario produced a summary, PNG figures and a non-empty MCAP recording."""
    from mcap.reader import make_reader

    out, results = quick
    for r in results:
        assert r["error"] is None, (r["name"], r["error"])
        assert json.loads((out / f"{r['name']}.json").read_text())
        assert r["plots"] and all(Path(p).read_bytes()[:4] == b"\x89PNG" for p in r["plots"])
        with open(out / f"{r['name']}.mcap", "rb") as f:
            summary = make_reader(f).get_summary()
        assert summary is not None and summary.statistics.message_count > 0, r["name"]


def test_report_shows_the_expected_metrics(quick) -> None:  # type: ignore[no-untyped-def]
    """The report carries each scenario's key metrics (measured values, not placeholders)."""
    out, results = quick
    text = (out / "report.md").read_text()
    for metric in (
        "position error [m]",
        "final joint error [rad]",
        "K7 identified",
        "acceleration rel. error",
        "tool position error [m]",
    ):
        assert metric in text
    for r in results:
        assert r["rows"], r["name"]
