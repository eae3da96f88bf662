"""mobman plot's thesis figures from plain arrays: diag P (Figs. 54–57) and the linearization (59–64)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import mobman.viz.series
from mobman.models.twil import WHEEL_JOINTS
from mobman.models.unicycle import commanded_path
from mobman.viz import plots
from mobman.viz.series import NamedSeries, RecordingSeries

WHEELS = WHEEL_JOINTS
P0 = 1e6  # TwilIdentifier's default P0 = p0 I


def _at_rest(n: int, tau: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """N joint states 1 ms apart, wheels still, constant efforts: phi_1 = (0, τr+τl), phi_2 = (0, τr−τl)."""
    t = 0.001 * np.arange(1, n + 1)
    return t, np.zeros((n, 2)), np.tile(tau, (n, 1))


def test_p_diagonal_history_is_the_closed_form_P() -> None:
    """Diag P = (p0, p0, 1/(1/p0 + m(τr+τl)²), 1/(1/p0 + m(τr−τl)²)) after m samples (P = (P0⁻¹ + Σφφᵀ)⁻¹)."""
    t, qd, tau = _at_rest(101, (0.3, 0.1))
    t_p, p = plots.p_diagonal_history(t, WHEELS, qd, tau, radius_m=0.1, half_track_m=0.161)
    m = np.arange(len(t))  # state i gives the i-th sample (the first state none)
    np.testing.assert_allclose(t_p, t)
    np.testing.assert_allclose(p[:, 0], P0)
    np.testing.assert_allclose(p[:, 1], P0)
    np.testing.assert_allclose(p[:, 2], 1 / (1 / P0 + m * 0.4**2), rtol=1e-9)
    np.testing.assert_allclose(p[:, 3], 1 / (1 / P0 + m * 0.2**2), rtol=1e-9)


def _capture(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Record each figure's line data by file name as plots._save writes it."""
    seen: dict[str, Any] = {}
    real = plots._save

    def save(fig: Any, out_dir: Path, name: str) -> Path:
        seen[name] = {
            "title": " ".join(ax.get_title() for ax in fig.axes),
            "lines": [
                [(ln.get_label(), np.asarray(ln.get_ydata())) for ln in ax.get_lines()]
                for ax in fig.axes
            ],
        }
        return real(fig, out_dir, name)

    monkeypatch.setattr(plots, "_save", save)
    return seen


def test_identification_plots_diag_p_not_sigma2_p(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The p_diagonal figure draws the given diag P, one panel per K; σ̂²P goes to its own, labelled, figure."""
    seen = _capture(monkeypatch)
    t = np.linspace(0.0, 1.0, 50)
    names = ("K5", "K6", "K7", "K8")
    p_diag = np.outer(1.0 / (1.0 + 100 * t), [1.0, 2.0, 3.0, 4.0])
    sigma2_p = 1e-3 * p_diag
    files = plots.plot_identification(
        tmp_path, t, np.ones((50, 4)), names, covariance=sigma2_p, p_diagonal=p_diag
    )
    assert {f.name for f in files} == {
        "identification_estimates.png",
        "identification_p_diagonal.png",
        "identification_covariance.png",
    }
    assert all(f.stat().st_size > 10_000 for f in files)
    fig = seen["identification_p_diagonal"]
    assert "Figs. 54–57" in fig["title"] and len(fig["lines"]) == 4
    for i, axis_lines in enumerate(fig["lines"]):
        ((label, y),) = axis_lines
        assert names[i] in label
        np.testing.assert_allclose(y, p_diag[:, i])
    cov = seen["identification_covariance"]
    assert "σ̂²" in cov["title"]
    np.testing.assert_allclose(cov["lines"][0][2][1], sigma2_p[:, 2])


def _series(t: np.ndarray, names: tuple[str, ...], values: np.ndarray) -> NamedSeries:
    return NamedSeries(t, names, np.asarray(values, dtype=float).reshape(len(t), len(names)))


def test_mobman_plot_identification_computes_diag_p_from_the_joint_states(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """figures_from_recording('identification') writes the diag P figure, equal to the identifier's P over the states."""
    t, qd, tau = _at_rest(200, (0.3, 0.1))
    names = ("K5", "K6", "K7", "K8")
    rec = RecordingSeries(
        velocities={"twil": _series(t, WHEELS, qd)},
        efforts={"twil": _series(t, WHEELS, tau)},
        estimates={"twil": _series(t[::10], names, np.ones((20, 4)))},
        covariances={"twil": _series(t[::10], names, np.full((20, 4), 1e-9))},
    )
    monkeypatch.setattr(mobman.viz.series, "recording_series", lambda path: rec)
    seen = _capture(monkeypatch)
    files = plots.figures_from_recording("unused.mcap", "identification", tmp_path)
    assert tmp_path / "identification_p_diagonal.png" in files
    k7 = seen["identification_p_diagonal"]["lines"][2][0][1]
    assert k7[-1] == pytest.approx(1 / (1 / P0 + 199 * 0.4**2), rel=1e-9)


def test_mobman_plot_linearization_overlays_the_analytic_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """figures_from_recording('linearization'): x(t), y(t) and x–y (Figs. 59–64) with the path of the status's a1, a2."""
    t = 0.001 * np.arange(0, 3001)
    a = np.where(t[:, None] >= 0.001, [0.075, 0.075], 0.0)
    truth = commanded_path(t, 0.075, 0.0735, t0_s=0.001)  # turning 2 % slower than commanded
    ref = commanded_path(t, 0.075, 0.075, t0_s=0.001)
    rec = RecordingSeries(
        velocities={"twil": _series(t, WHEELS, np.zeros((len(t), 2)))},
        efforts={"twil": _series(t, WHEELS, np.zeros((len(t), 2)))},
        commands={"twil_linearizing": _series(t, WHEELS, np.full((len(t), 2), 0.05))},
        poses={
            "world": _series(
                t,
                ("x", "y", "theta", "v", "omega"),
                np.column_stack(
                    [truth.x_m, truth.y_m, truth.theta_rad, truth.v_m_s, truth.omega_rad_s]
                ),
            )
        },
        status={
            "twil_linearizing": _series(
                t,
                ("u1", "u2", "a1", "a2", "saturated"),
                np.column_stack([truth.v_m_s, truth.omega_rad_s, a, np.zeros(len(t))]),
            )
        },
    )
    monkeypatch.setattr(mobman.viz.series, "recording_series", lambda path: rec)
    seen = _capture(monkeypatch)
    files = plots.figures_from_recording("unused.mcap", "linearization", tmp_path)
    assert [f.name for f in files] == [
        "linearization_velocities.png",
        "linearization_x_y.png",
        "linearization_xy.png",
    ]
    assert all(f.stat().st_size > 10_000 for f in files)
    x_y = dict(seen["linearization_x_y"]["lines"][0])
    np.testing.assert_allclose(x_y["x analytic (u̇ = a)"], ref.x_m, atol=1e-9)
    np.testing.assert_allclose(x_y["y analytic (u̇ = a)"], ref.y_m, atol=1e-9)
    assert "Figs. 60, 62, 64" in seen["linearization_xy"]["title"]
    err_mm = 1000 * float(np.hypot(truth.x_m - ref.x_m, truth.y_m - ref.y_m).max())
    assert f"{err_mm:.2g} mm" in seen["linearization_xy"]["title"]


def test_identification_scenario_plots_diag_p_per_k(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """plot_history (``mobman scenario identification --plot``): <world>_covariance_<K>.png draws diag P (Figs. 54–57)."""
    import matplotlib.figure

    from mobman.scenarios.identification import plot_history

    names = ["K5", "K6", "K7", "K8"]
    p = [[10.0 ** -(i + k) for k in range(4)] for i in range(20)]
    hist = [
        {
            "t_s": 0.1 * i,
            "values": [1.0, 2.0, 3.0, -4.0],
            "p_diagonal": p[i],
            "covariance": [1e-3 * v for v in p[i]],
        }
        for i in range(20)
    ]
    summary = {
        "world": "twil",
        "names": names,
        "model": dict(zip(names, [1.0, 2.0, 3.0, -4.0])),
        "history": hist,
    }
    drawn: dict[str, Any] = {}
    real = matplotlib.figure.Figure.savefig

    def savefig(fig: Any, fname: Any, *args: Any, **kwargs: Any) -> None:
        ax = fig.axes[0]
        drawn[Path(fname).name] = {
            "title": ax.get_title(),
            "lines": {ln.get_label(): np.asarray(ln.get_ydata()) for ln in ax.get_lines()},
        }
        real(fig, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    files = plot_history(summary, tmp_path)
    assert len(files) == 8 and all(Path(f).stat().st_size > 10_000 for f in files)
    for k, name in enumerate(names):
        fig = drawn[f"twil_covariance_{name}.png"]
        assert f"Fig. {54 + k}" in fig["title"]
        np.testing.assert_allclose(fig["lines"][f"diag P [{name}]"], [row[k] for row in p])
