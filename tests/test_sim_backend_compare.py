"""The model backend runs the open-loop and backstepping scenarios, and agrees with PyBullet.

Each scenario runs twice through the real processes (simulator, colocated host), once per
backend, selected as a user would: ``MOBMAN_SIM_BACKEND``, which the scenario's simulator
inherits. Tolerances, from the model backend's assumptions (services/sim/model_backend.py):
PyBullet's castor swivels and rolls on its own contact while the model locks it trailing and
lumps it, and PyBullet's wheel contacts are a rigid-contact solver where the model's constraints
are exact (no slip, no skid). Measured here (0.2 N·m steps, 3 s): final positions 2.6-7.4 mm
apart, headings 0.009-0.019 rad, final ω 0.5-2.8 % of its range; backstepping to (1, 0.5, 30°):
final poses 1 mm apart, both within 2 cm / 2°.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobman.scenarios import backstepping, open_loop

pytestmark = pytest.mark.slow

BACKENDS = ("pybullet", "model")
#: open loop: final positions [m], headings [rad], final (v, ω) as a share of their range
OPEN_LOOP_POSITION_M = 0.02
OPEN_LOOP_HEADING_RAD = 0.05
OPEN_LOOP_VELOCITY_SHARE = 0.05
GOAL = (1.0, 0.5, math.radians(30.0))
#: backstepping: each within the scenario's 2 cm / 2°, and the two final poses this close
GOAL_TOLERANCE_M = 0.02
GOAL_TOLERANCE_RAD = math.radians(2.0)
BACKSTEPPING_AGREEMENT_M = 0.01


def _open_loop(monkeypatch: pytest.MonkeyPatch, backend: str) -> dict:
    monkeypatch.setenv("MOBMAN_SIM_BACKEND", backend)
    summary, data = open_loop.run()
    return {"summary": summary, "data": data}


def test_open_loop_agrees_with_pybullet(monkeypatch: pytest.MonkeyPatch) -> None:
    """Open-loop torque steps end at the same pose and speeds on both backends (tolerances above)."""
    runs = {b: _open_loop(monkeypatch, b) for b in BACKENDS}
    for case in ("left", "right", "both"):
        pb, model = (runs[b]["summary"][case] for b in BACKENDS)
        gt = runs["pybullet"]["data"][case]["ground_truth"]
        position = math.dist(
            pb["final_pose_ground_truth"][:2], model["final_pose_ground_truth"][:2]
        )
        heading = abs(pb["final_pose_ground_truth"][2] - model["final_pose_ground_truth"][2])
        v_range = float(np.abs(gt[:, 4]).max())
        w_range = float(np.abs(gt[:, 5]).max())
        dv = abs(pb["final_u"][0] - model["final_u"][0]) / v_range
        dw = abs(pb["final_u"][1] - model["final_u"][1]) / w_range
        print(
            f"{case}: position {position * 1000:.1f} mm, heading {heading:.4f} rad, "
            f"v {dv * 100:.2f} %, ω {dw * 100:.2f} % of range"
        )
        assert position < OPEN_LOOP_POSITION_M
        assert heading < OPEN_LOOP_HEADING_RAD
        assert dv < OPEN_LOOP_VELOCITY_SHARE and dw < OPEN_LOOP_VELOCITY_SHARE


def test_backstepping_reaches_the_goal_on_both_backends(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Backstepping reaches the goal within 2 cm / 2° on both backends, 1 cm from each other."""
    finals = {}
    for backend in BACKENDS:
        monkeypatch.setenv("MOBMAN_SIM_BACKEND", backend)
        summary, _ = backstepping.run(GOAL, duration_s=25.0)
        print(
            f"{backend}: error {summary['position_error_m'] * 1000:.1f} mm, "
            f"{math.degrees(summary['heading_error_rad']):.2f} deg, time {summary['time_s']} s"
        )
        assert summary["position_error_m"] <= GOAL_TOLERANCE_M
        assert summary["heading_error_rad"] <= GOAL_TOLERANCE_RAD
        finals[backend] = summary["final_pose_ground_truth"]
    apart = math.dist(finals["pybullet"][:2], finals["model"][:2])
    print(f"final poses {apart * 1000:.1f} mm apart")
    assert apart < BACKSTEPPING_AGREEMENT_M
