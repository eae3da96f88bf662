"""Chapter-5 figures from plain arrays: PNG files are written (matplotlib Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mobman.viz import plots

PNG = b"\x89PNG\r\n\x1a\n"


def test_every_plot_function_writes_pngs(tmp_path: Path) -> None:
    """Each plotting function writes non-empty PNG files from seeded synthetic arrays."""
    rng = np.random.default_rng(1234)
    t = np.linspace(0, 2, 200)
    files = []
    files += plots.plot_open_loop(
        tmp_path,
        t,
        rng.normal(size=(200, 2)),
        ["l", "r"],
        np.cumsum(rng.normal(size=200)),
        np.cumsum(rng.normal(size=200)),
        rng.normal(size=(200, 2)),
        ["l", "r"],
    )
    files += plots.plot_linearization(
        tmp_path, t, t, -t, rng.normal(size=(200, 2)), ["l", "r"], v_ref=t, omega_ref=-t
    )
    files += plots.plot_backstepping(
        tmp_path,
        t,
        np.cos(t),
        np.sin(t),
        t,
        t,
        rng.normal(size=(200, 4)),
        ["e", "psi", "alpha", "eta_v"],
        goal=(1.0, 0.0, 0.0),
    )
    files += plots.plot_identification(
        tmp_path,
        t,
        rng.normal(size=(200, 2)),
        ["K5", "K7"],
        np.abs(rng.normal(size=(200, 2))),
        {"K5": 0.1},
    )
    files += plots.plot_wam_step(
        tmp_path,
        t,
        rng.normal(size=(200, 7)),
        [f"j{i}" for i in range(7)],
        q_ref=rng.normal(size=(200, 7)),
        efforts=rng.normal(size=(200, 7)),
    )
    assert len(files) == len(set(files)) >= 10
    for f in files:
        assert f.read_bytes()[:8] == PNG


def test_backstepping_plot_has_the_wheel_torques_of_fig_65(tmp_path: Path) -> None:
    """Given the wheel torques, plot_backstepping writes backstepping_torques.png (thesis Fig. 65); without them, none."""
    rng = np.random.default_rng(65)
    t = np.linspace(0, 2, 200)
    args = (t, np.cos(t), np.sin(t), t, t, rng.normal(size=(200, 2)), ["e", "psi"])
    without = plots.plot_backstepping(tmp_path / "a", *args)
    with_torques = plots.plot_backstepping(
        tmp_path / "b", *args, torques=(t, rng.normal(size=(200, 2)), ["r", "l"])
    )
    assert not any(f.name == "backstepping_torques.png" for f in without)
    torques = [f for f in with_torques if f.name == "backstepping_torques.png"]
    assert (
        len(torques) == 1
        and torques[0].read_bytes()[:8] == PNG
        and torques[0].stat().st_size > 10_000
    )
