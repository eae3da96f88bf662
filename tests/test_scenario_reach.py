"""Scenario ``reach`` (issue 18): the tool to a world point beside and behind the robot, over Zenoh.

The target is the issue's: the final tool error < 5 mm in ground truth (the simulator's base
pose composed with the arm's FK at the measured joints), for a point the arm alone cannot reach.
Measured (lockstep, colocated): (2.5, 0.5, 0.8) 0.56 mm, (0, 2, 1.2) 1.11 mm, (-2, -1, 0.6)
0.89 mm, converged within 5 mm after 12-15 s; odometry drift at the end 0.5-0.9 mm.
"""

from __future__ import annotations

import pytest

from mobman.scenarios import reach

pytestmark = pytest.mark.slow

POINT = (-1.5, 1.5, 1.0)  # behind and to the left, 2 m from the tool's start


@pytest.fixture(scope="module")
def summary(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """One run to POINT."""
    s, _ = reach.run(POINT, duration_s=30.0, log_dir=tmp_path_factory.mktemp("reach"))
    return s


def test_point_is_out_of_the_arms_reach(summary: dict) -> None:
    """The tool starts more than 1.5 m from the point (the arm alone reaches about 1 m)."""
    assert summary["initial_distance_m"] > 1.5


def test_tool_ends_within_5_mm_in_ground_truth(summary: dict) -> None:
    """The final tool error in the world, in ground truth, is below 5 mm."""
    assert summary["tool_error_world_m"] < 0.005, summary


def test_both_halves_report_the_goal_and_stay_ok(summary: dict) -> None:
    """Both controllers reached their goal (on the odometry) and never failed an update."""
    assert summary["goal_reached"] and summary["status_ok"]
    assert summary["time_to_converge_s"] is not None


def test_base_moved_without_sliding_sideways(summary: dict) -> None:
    """The base travelled over a metre and its ground-truth lateral speed stayed below 5 mm/s."""
    assert summary["base_travel_m"] > 1.0
    assert summary["max_lateral_speed_ground_truth_m_s"] < 0.005


def test_summary_carries_the_issue_keys(summary: dict) -> None:
    """The JSON has the point, the final base pose, the time to converge and tool_error_world_m."""
    for key in (
        "tool_error_world_m",
        "point_in_world_m",
        "final_base_pose_ground_truth",
        "time_to_converge_s",
    ):
        assert key in summary
