"""Thesis 5.4 without the simulator: the linearization summary's analytic-path keys and Figs. 59–64."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mobman.models.unicycle import commanded_path
from mobman.scenarios import linearization

T_S = np.arange(0.0, 5.0005, 0.001)


def _rows(a1: float, a2: float) -> tuple[np.ndarray, np.ndarray]:
    """Ground truth rows of a base that follows (a1, a2) exactly from t = 1 ms, and constant command rows."""
    p = commanded_path(T_S, a1, a2, t0_s=linearization.COMMAND_START_S)
    gt = np.column_stack([T_S, p.x_m, p.y_m, p.theta_rad, p.v_m_s, p.omega_rad_s])
    return gt, np.column_stack([T_S, np.full_like(T_S, 0.05), np.full_like(T_S, 0.04)])


def test_exact_motion_has_no_path_error_and_the_analytic_radius() -> None:
    """A base on the analytic path: path error ~0, measured radius and curvature = a1/a2 and a2/a1."""
    gt, cmd = _rows(0.075, 0.075)
    s = linearization.summarize("both", 0.075, 0.075, gt, cmd)
    assert s["path_error_max_m"] < 1e-9 and s["heading_error_max_rad"] < 1e-9
    assert s["radius_analytic_m"] == pytest.approx(1.0) and s["radius_measured_m"] == pytest.approx(
        1.0, rel=1e-9
    )
    assert s["curvature_analytic_1_m"] == pytest.approx(1.0) and s[
        "curvature_measured_1_m"
    ] == pytest.approx(1.0, rel=1e-9)
    np.testing.assert_allclose(s["final_pose_analytic"], s["final_pose_ground_truth"], atol=1e-9)


def test_a_slower_turn_shows_as_path_error_and_radius() -> None:
    """Ground truth turning at 0.9·a2: the path error is the distance between the two paths, the radius a1/(0.9·a2)."""
    gt, cmd = _rows(0.075, 0.9 * 0.075)
    s = linearization.summarize("both", 0.075, 0.075, gt, cmd)
    ref = commanded_path(T_S, 0.075, 0.075, t0_s=linearization.COMMAND_START_S)
    expected = float(np.hypot(gt[:, 1] - ref.x_m, gt[:, 2] - ref.y_m).max())
    assert s["path_error_max_m"] == pytest.approx(expected) and expected > 0.02
    assert s["radius_measured_m"] == pytest.approx(1 / 0.9, rel=1e-6)
    assert s["radius_analytic_m"] == pytest.approx(1.0)


def test_undefined_radius_and_curvature_are_null() -> None:
    """Straight line: no radius (curvature 0); turn in place: radius 0, no curvature."""
    line = linearization.summarize("linear", 0.075, 0.0, *_rows(0.075, 0.0))
    assert (
        line["radius_analytic_m"] is None
        and line["radius_measured_m"] is None
        and line["curvature_analytic_1_m"] == 0.0
    )
    assert abs(line["curvature_measured_1_m"]) < 1e-9
    turn = linearization.summarize("angular", 0.0, 0.075, *_rows(0.0, 0.075))
    assert (
        turn["radius_analytic_m"] == 0.0
        and abs(turn["radius_measured_m"]) < 1e-9
        and turn["curvature_measured_1_m"] is None
    )


@pytest.mark.parametrize("case", ["linear", "angular", "both"])
def test_plot_overlays_the_analytic_path(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """plot() writes the x–y (Figs. 60/62/64) and x(t), y(t) (59/61/63) PNGs with the analytic curves."""
    a1, a2 = (0.075 * c for c in linearization.CASES[case])
    gt, cmd = _rows(a1 * 1.02, a2 * 0.98)
    data = {"ground_truth": gt, "commands": cmd, "commanded_acceleration": np.array([a1, a2])}
    drawn: dict[str, dict[str, Any]] = {}
    real = linearization.line_plot

    def spy(path: Path, x: Any, series: Any, **kw: Any) -> Path:
        drawn[path.name] = {
            "series": dict(series),
            "xs": dict(kw.get("xs") or {}),
            "title": kw["title"],
        }
        return real(path, x, series, **kw)

    monkeypatch.setattr(linearization, "line_plot", spy)
    files = linearization.plot(data, tmp_path, case=case)
    names = {f.name for f in files}
    xy, x_y = f"linearization_{case}_xy.png", f"linearization_{case}_x_y.png"
    assert {xy, x_y} <= names
    for f in files:
        assert f.exists() and f.stat().st_size > 10_000 and f.read_bytes()[:4] == b"\x89PNG"
    ref = commanded_path(T_S, a1, a2, t0_s=linearization.COMMAND_START_S)
    fig_t, fig_xy = linearization.FIGURES[case]
    assert f"Fig. {fig_xy}" in drawn[xy]["title"] and f"Fig. {fig_t}" in drawn[x_y]["title"]
    scale = drawn[xy]["xs"]["analytic path"][-1] / ref.x_m[-1] if ref.x_m[-1] else 1.0
    np.testing.assert_allclose(drawn[xy]["xs"]["analytic path"], scale * ref.x_m, atol=1e-9)
    np.testing.assert_allclose(drawn[x_y]["series"]["x analytic"], ref.x_m, atol=1e-12)
    np.testing.assert_allclose(drawn[x_y]["series"]["y analytic"], ref.y_m, atol=1e-12)
