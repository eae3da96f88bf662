"""Scenario ``mobile_manipulator`` (issue 8/9): base and arm driven at once on ``twil_wam`` over Zenoh.

The targets are the backstepping acceptance's (2 cm and 2° in ground truth within 30 s) and the
arm trajectory's (tracking error < 0.01 rad). Measured at 30 s: base 1.65 cm and 0.5° from its
goal, arm tracking 0.0064 rad, tool 0.03 mm from its Cartesian goal. With the bare base's K's
the base ended 25 cm off; with the arm at the fixed-base WAM's speed, 18 cm (wheel slip); with
the fixed-base arm gains the arm lagged 0.063 rad.

Gain scheduling (issue 18): the module's run is :func:`mobile_manipulator.compare`, constant K's
(arm's initial pose) then K(q_arm) refreshed every 10 ms. Measured at 30 s: the base's deviation
from its designed path (the same law on the ideal u̇ = a) ∫ 2.91 → 0.43 m·s (×0.149), at most
44.3 → 8.2 cm; ∫e dt to the goal 11.57 → 8.93 m·s (×0.77); the final error 4.6 mm / 0.12° →
14.8 mm / 0.48° (both inside 2 cm / 2°: the last centimetres are a creep against rolling friction
at γ1·e, not the model). The K's held 10 ms stay within 0.66 % of K(q_arm(t)) (1.4 % at 20 ms).
"""

from __future__ import annotations

import math

import pytest

from mobman.scenarios import mobile_manipulator
from mobman.scenarios.adaptive import true_parameters

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def summary(tmp_path_factory: pytest.TempPathFactory) -> dict:
    s, _ = mobile_manipulator.compare(log_dir=tmp_path_factory.mktemp("mobile_manipulator"))
    return s


def test_constant_run_uses_the_whole_body_k_of_the_initial_pose(summary: dict) -> None:
    """The constant-K run's K5...K8 are twil_wam's at the arm's initial pose, not the bare base's."""
    constant = summary["constant_k"]
    assert not constant["base_gain_schedule"] and summary["base_gain_schedule"]
    assert constant["base_controller_k"] == pytest.approx(true_parameters("twil_wam"), rel=1e-12)


def test_scheduled_k_keep_the_base_on_its_designed_path(summary: dict) -> None:
    """With K(q_arm) the base's ∫ deviation from its designed path is under 0.3× the constant K's (measured 0.15×)."""
    assert summary["base_path_deviation_integral_scheduled_over_constant"] < 0.3, summary


def test_scheduled_k_bring_the_base_to_its_goal_sooner_on_average(summary: dict) -> None:
    """With K(q_arm) the base's ∫e dt to the goal is under 0.9× the constant K's (measured 0.77×)."""
    assert summary["base_error_integral_scheduled_over_constant"] < 0.9, summary


def test_the_refresh_period_holds_k_within_one_percent(summary: dict) -> None:
    """K's held for the default refresh period stay within 1 % of K(q_arm(t)) along the run's arm motion."""
    period = str(summary["base_schedule_period_s"])
    assert summary["k_hold_error_max_relative"][period] < 0.01, summary["k_hold_error_max_relative"]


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
