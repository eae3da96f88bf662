"""Thesis 5.6 over Zenoh: WAM computed torque (wam_ctrl) — step, trajectory home → initial, Cartesian goals."""

from __future__ import annotations

import numpy as np
import pytest

from mobman.scenarios import wam_cartesian, wam_step, wam_trajectory

pytestmark = pytest.mark.slow


def test_step_reaches_every_joint_within_limits(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """0.05 rad step on every joint from zero: each within 1e-3 rad after 2 s, no effort over the limits, none clamped."""
    summary, _ = wam_step.run(log_dir=tmp_path)
    assert summary["duration_s"] >= 2.0
    assert np.all(np.abs(summary["final_joint_error_rad"]) < 1e-3)
    assert np.all(np.array(summary["max_abs_effort_nm"]) <= np.array(summary["effort_limit_nm"]))
    assert summary["saturated_updates"] == 0 and summary["status_ok"]


def test_trajectory_home_to_initial_tracks_within_limits(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Home → initial along the trajectory: tracking error < 0.01 rad throughout, no effort over the limits, arrives."""
    summary, _ = wam_trajectory.run("home", "initial", log_dir=tmp_path)
    assert summary["max_tracking_error_rad"] < 0.01
    assert np.all(np.array(summary["max_abs_effort_nm"]) <= np.array(summary["effort_limit_nm"]))
    assert summary["saturated_updates"] == 0
    assert np.all(np.abs(summary["final_joint_error_rad"]) < 1e-3)


def test_cartesian_goals_are_reached(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Five reachable tool poses (seeded), one after the other: each tool position within 2 mm (FK of the measured q)."""
    summary, _ = wam_cartesian.run(count=5, seed=1234, log_dir=tmp_path)
    assert len(summary["position_error_m"]) == 5
    assert max(summary["position_error_m"]) < 0.002
    assert summary["saturated_updates"] == 0
