"""Thesis 5.2 figures without the simulator: open_loop.plot writes the torque steps (Figs. 37, 41, 45)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mobman.scenarios import open_loop


def _case(delay_s: float) -> dict[str, np.ndarray]:
    t = np.arange(0.0, 1.0, 0.001)
    tau = np.column_stack([np.where(t > 0.001, 0.2, 0.0), np.where(t > delay_s, 0.2, 0.0)])
    theta = 0.5 * t**2
    gt = np.column_stack([t, 0.1 * np.sin(theta), 0.1 * (1 - np.cos(theta)), theta, t, t])
    return {
        "ground_truth": gt,
        "t": t,
        "wheel_speeds": np.column_stack([t, 2 * t]),
        "wheel_efforts": tau,
    }


def test_plot_writes_the_torque_steps_with_their_figure_numbers(tmp_path: Path) -> None:
    """Per case a non-trivial torque PNG among the four figures; without efforts the other three only."""
    data = {"left": _case(0.0), "right": _case(2.0), "both": _case(0.5)}
    files = open_loop.plot(data, tmp_path)
    names = [f.name for f in files]
    assert len(files) == 12
    for case in data:
        for kind in ("torques", "xy", "x_y", "wheel_speeds"):
            f = tmp_path / f"open_loop_{case}_{kind}.png"
            assert (
                f.name in names and f.stat().st_size > 10_000 and f.read_bytes()[:4] == b"\x89PNG"
            )
    assert [open_loop.FIGURES[c][0] for c in data] == [37, 41, 45]
    bare = {k: v for k, v in _case(0.5).items() if k != "wheel_efforts"}
    assert [f.name for f in open_loop.plot({"both": bare}, tmp_path / "bare")] == [
        "open_loop_both_xy.png",
        "open_loop_both_x_y.png",
        "open_loop_both_wheel_speeds.png",
    ]
