"""Scenario ``mobile_manipulator`` (issue 8/9): base and arm driven at once on ``twil_wam`` over Zenoh.

The targets are the backstepping acceptance's (2 cm and 2° in ground truth within 30 s) and the
arm trajectory's (tracking error < 0.01 rad). Measured at 30 s: base 1.65 cm and 0.5° from its
goal, arm tracking 0.0064 rad, tool 0.03 mm from its Cartesian goal. With the bare base's K's
the base ended 25 cm off; with the arm at the fixed-base WAM's speed, 18 cm (wheel slip); with
the fixed-base arm gains the arm lagged 0.063 rad.
"""

from __future__ import annotations

import math

import pytest

from mobman.scenarios import mobile_manipulator
from mobman.scenarios.adaptive import true_parameters

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def summary(tmp_path_factory: pytest.TempPathFactory) -> dict:
    s, _ = mobile_manipulator.run(log_dir=tmp_path_factory.mktemp("mobile_manipulator"))
    return s


def test_base_controller_runs_with_the_whole_body_k(summary: dict) -> None:
    """The base controller's K5...K8 are twil_wam's at the arm's initial pose, not the bare base's."""
    assert summary["base_controller_k"] == pytest.approx(true_parameters("twil_wam"), rel=1e-12)


def test_base_reaches_its_goal_while_the_arm_moves(summary: dict) -> None:
    """The base ends within 2 cm and 2° of its goal in ground truth within 30 s."""
    assert summary["base_position_error_m"] < 0.02, summary
    assert summary["base_heading_error_rad"] < math.radians(2.0), summary


def test_arm_tracks_its_trajectory_while_the_base_drives(summary: dict) -> None:
    """The arm's tracking error along home → initial stays below 0.01 rad while the base drives."""
    assert summary["arm_max_tracking_error_rad"] < 0.01, summary


def test_both_move_together_and_the_tool_reaches_its_goal(summary: dict) -> None:
    """Base and arm move at the same time for seconds, and the tool ends within 2 mm of its Cartesian goal."""
    assert summary["simultaneous_motion_s"] > 3.0, summary
    assert summary["tool_position_error_m"] < 0.002, summary
    assert summary["arm_effort_within_limits"] and summary["status_ok"], summary
