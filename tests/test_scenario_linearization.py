"""Thesis 5.4 over Zenoh: the linearized base (twil_linearizing in twil_ctrl) under constant accelerations."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mobman.scenarios import linearization

pytestmark = pytest.mark.slow
_RUNS: dict[str, tuple[dict[str, Any], dict[str, np.ndarray]]] = {}


def result(
    case: str, tmp_path_factory: pytest.TempPathFactory
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    if case not in _RUNS:
        _RUNS[case] = linearization.run(case, log_dir=tmp_path_factory.mktemp(f"lin_{case}"))
    return _RUNS[case]


def test_linear_case_stays_on_a_straight_line(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Linear acceleration only: within 2 cm of the straight line through the start over 5 s, while moving > 0.5 m."""
    summary, _ = result("linear", tmp_path_factory)
    assert summary["duration_s"] >= 5.0 - 1e-9
    assert summary["max_distance_from_straight_line_m"] < 0.02
    assert summary["max_distance_from_start_m"] > 0.5


def test_angular_case_turns_in_place(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Angular acceleration only: the heading grows as ½·a·t² while the axle centre stays within 1 cm of the start."""
    summary, _ = result("angular", tmp_path_factory)
    assert summary["max_distance_from_start_m"] < 0.01
    theta = summary["final_pose_ground_truth"][2]
    expected = 0.5 * 0.075 * summary["duration_s"] ** 2
    assert abs(theta - expected) < 0.05 * expected


def test_both_case_moves_away_on_a_left_curving_path(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    """Both accelerations: the distance from the start keeps growing while the path curves left (the thesis's spiral)."""
    summary, data = result("both", tmp_path_factory)
    assert summary["distance_from_start_monotonic"]
    gt = data["ground_truth"]
    moving = gt[:, 4] > 1e-2
    assert np.all(gt[moving, 5] > 0) and summary["final_pose_ground_truth"][1] > 0.1


@pytest.mark.parametrize("case", ["linear", "angular", "both"])
def test_measured_acceleration_follows_the_command(
    case: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """The measured u̇ (ground-truth slope) is within 5 % of the commanded acceleration (non-zero components)."""
    summary, _ = result(case, tmp_path_factory)
    for commanded, error in zip(summary["commanded_acceleration"], summary["relative_error"]):
        if commanded != 0:
            assert error < 0.05, summary["measured_acceleration"]


def test_plots_are_written(tmp_path: Path, tmp_path_factory: pytest.TempPathFactory) -> None:
    """The scenario writes one non-empty PNG per plot."""
    _, data = result("linear", tmp_path_factory)
    files = linearization.plot(data, tmp_path, case="linear")
    assert files and all(
        f.stat().st_size > 1000 and f.read_bytes()[:4] == b"\x89PNG" for f in files
    )


@pytest.mark.parametrize("case", ["linear", "angular", "both"])
def test_ground_truth_follows_the_analytic_path(
    case: str, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """Within 1 cm of the path of the commanded accelerations over 5 s (measured 0.7 / 0.4 / 1.8 mm); ``both``: the path radius v/ω within 5 % of a1/a2 = 1 m (measured 0.7 %)."""
    summary, _ = result(case, tmp_path_factory)
    assert summary["path_error_max_m"] < 0.01
    if case == "both":
        assert summary["radius_analytic_m"] == pytest.approx(1.0)
        assert summary["radius_measured_m"] == pytest.approx(1.0, rel=0.05)
        assert summary["curvature_measured_1_m"] == pytest.approx(1.0, rel=0.05)
