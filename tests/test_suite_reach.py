"""The main job's ``reach`` entry (mobman.scenarios.suite)."""

from __future__ import annotations

from mobman.scenarios import suite


def _summary(*errors: float) -> dict:
    points = [
        {
            "point_in_world_m": [float(i), 0.0, 1.0],
            "tool_error_world_m": e,
            "time_to_converge_s": 12.0,
        }
        for i, e in enumerate(errors)
    ]
    return {"tool_error_world_m": max(errors), "points": points}


def test_main_job_runs_reach_on_three_points() -> None:
    """The full job list has a ``reach`` job over the scenario's three job points; quick has one."""
    from mobman.scenarios.reach import JOB_POINTS

    assert len(JOB_POINTS) == 3
    assert "reach" in [j.name for j in suite.jobs()]
    assert "reach" in [j.name for j in suite.jobs(quick=True)]


def test_reach_rows_fail_above_5_mm() -> None:
    """A point whose ground-truth tool error is 5 mm or more fails its row; below passes."""
    job = next(j for j in suite.jobs() if j.name == "reach")
    rows = [r for r in job.check(_summary(0.001, 0.006)) if r.ok is not None]
    assert [r.ok for r in rows] == [True, False]
    assert rows[1].missed_by
