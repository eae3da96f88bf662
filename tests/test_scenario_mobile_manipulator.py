"""Scenario ``mobile_manipulator`` (issue 8/9): base and arm driven at once on ``twil_wam`` over Zenoh.

Measured on this machine (25 s of simulated time): base 3.0 cm and 1.0° from its goal in ground
truth (its odometry 7 mm: the rest is wheel slip while the arm moves), tool 0.03 mm from its
Cartesian goal, arm tracking error 0.063 rad along the trajectory (the arm's computed torque
does not model the base's motion). With the bare base's K's the base ended 25 cm off.
"""

from __future__ import annotations

import pytest

from mobman.scenarios import mobile_manipulator

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def summary(tmp_path_factory: pytest.TempPathFactory) -> dict:
    s, _ = mobile_manipulator.run(log_dir=tmp_path_factory.mktemp("mobile_manipulator"))
    return s


def test_base_controller_runs_with_the_whole_body_k(summary: dict) -> None:
    """The base controller's K5...K8 are twil_wam's at the arm's initial pose, not the bare base's."""
    assert summary["base_controller_k"] == pytest.approx(mobile_manipulator.whole_body_k(), rel=1e-12)


def test_base_ends_near_its_goal_while_the_arm_moves(summary: dict) -> None:
    """The base ends within 5 cm and 3° of its goal in ground truth (bare-base K's: 25 cm)."""
    assert summary["base_position_error_m"] < 0.05, summary
    assert summary["base_heading_error_rad"] < 0.0524, summary


def test_both_move_together_and_the_tool_reaches_its_goal(summary: dict) -> None:
    """Base and arm move at the same time for seconds, and the tool ends within 2 mm of its Cartesian goal."""
    assert summary["simultaneous_motion_s"] > 3.0, summary
    assert summary["tool_position_error_m"] < 0.002, summary
    assert summary["arm_effort_within_limits"] and summary["status_ok"], summary
