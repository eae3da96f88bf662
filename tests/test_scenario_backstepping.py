"""Thesis 5.5 over Zenoh: the non-smooth backstepping controller (twil_ctrl) drives the simulated base to goal poses."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mobman.scenarios import backstepping

pytestmark = pytest.mark.slow

GOALS = [(1.0, 1.0, math.pi / 2), (-1.0, 0.5, 0.0), (0.0, 0.0, math.pi), (0.0, 1.0, 0.0)]


@pytest.mark.parametrize("goal", GOALS, ids=["1_1_half_pi", "minus1_half_0", "turn_pi", "sideways"])
def test_reaches_goal_in_ground_truth(goal: tuple[float, float, float], tmp_path) -> None:  # type: ignore[no-untyped-def]
    """From (0, 0, 0): ground-truth error < 2 cm and < 2° within 30 s of sim time, and u converges to η."""
    summary, data = backstepping.run(goal, duration_s=30.0, log_dir=tmp_path)
    assert summary["status_ok"]
    assert summary["time_s"] is not None and summary["time_s"] <= 30.0, summary
    assert summary["position_error_m"] < 0.02 and summary["heading_error_rad"] < math.radians(
        2.0
    ), summary
    st = data["status"]
    e = np.hypot(st["u1"] - st["eta1"], st["u2"] - st["eta2"])
    assert e[-1] < 0.01 * max(e[: max(1, len(e) // 10)].max(), 1e-9) + 5e-3


def test_readme_goal_with_negative_values_in_ground_truth(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The README's goal (−0.5, −1.2, −2.0) is reached within 2 cm and 2° in ground truth, the castor kept on the floor."""
    summary, data = backstepping.run((-0.5, -1.2, -2.0), duration_s=30.0, log_dir=tmp_path)
    assert summary["time_s"] is not None, summary
    assert summary["position_error_m"] < 0.02 and summary["heading_error_rad"] < math.radians(
        2.0
    ), summary
    assert data["status"]["v1_bounded"].max() == 1.0, (
        "the start asks for more than the castor allows: the bound must act"
    )


@pytest.mark.parametrize("placement", ["isolated", "colocated"])
def test_realtime_whole_stack_reaches_the_goal(placement: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """`mobman scenario backstepping --goal 1 1 1.5708 --mode realtime --placement P --json F`, with the recorder, ident and supervisor running (the compose stack, switched through the supervisor): the goal is reached within 2 cm and 2° in ground truth, and the owner-ticks are accounted for (fresh + held + safe = 100 %)."""
    out = tmp_path / "rt.json"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobman.cli",
            "scenario",
            "backstepping",
            "--goal",
            "1",
            "1",
            "1.5708",
            "--mode",
            "realtime",
            "--placement",
            placement,
            "--duration",
            "40",
            "--json",
            str(out),
            "--log-dir",
            str(tmp_path / "logs"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(out.read_text())
    assert summary["mode"] == "realtime" and summary["placement"] == placement
    tmp_path = tmp_path / "logs"
    assert {"recorder", "ident", "supervisor", "sim"} <= set(summary["services"])
    assert ("twil_ctrl" in summary["services"]) == (placement == "isolated")
    assert summary["time_s"] is not None, summary
    assert summary["position_error_m"] < 0.02 and summary["heading_error_rad"] < math.radians(
        2.0
    ), summary
    assert abs(summary["fresh_pct"] + summary["stale_pct"] + summary["safe_pct"] - 100.0) < 1e-6
    assert (tmp_path / "stack.mcap").stat().st_size > 0
