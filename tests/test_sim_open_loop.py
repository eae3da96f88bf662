"""Thesis 5.2 over Zenoh: open-loop torque steps on Twil's wheels, driven by a remote effort player."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from mobman.msgs import BasePose, Empty, SimControlReply
from services.sim.harness import Player, SimHarness

LEFT = "twil_wheel_left_joint"
RIGHT = "twil_wheel_right_joint"
TAU = 0.2  # N·m
TICKS = 1200
CLAIMS = ["--claim", f"{LEFT}/effort=player", "--claim", f"{RIGHT}/effort=player"]

pytestmark = pytest.mark.slow


def run_profile(log_dir: Path, steps: tuple[str, ...]) -> np.ndarray:
    """Ground truth rows (t, x, y, θ, v, ω) of a lockstep run of TICKS ticks with the player's steps."""
    sim_args = [*CLAIMS, "--max-ticks", str(TICKS), "--start-paused"]
    player = Player("twil", "player", (LEFT, RIGHT), steps)
    with SimHarness(log_dir, "twil", sim_args, [player]) as h:
        assert h.bus is not None
        truth = h.bus.subscriber(h.keys.ground_truth("twil"), BasePose, mode="queue")
        time.sleep(0.2)
        assert h.call("resume", Empty(), SimControlReply).ok
        assert h.wait_sim_exit(30.0) == 0
        rows = [
            (
                r.message.stamp_ns * 1e-9,
                r.message.x_m,
                r.message.y_m,
                r.message.theta_rad,
                r.message.v_m_s,
                r.message.omega_rad_s,
            )
            for r in truth.drain()
        ]
    data = np.array(rows)
    assert len(data) == TICKS and np.all(np.diff(data[:, 0]) > 0)
    return data


def curvature(data: np.ndarray) -> np.ndarray:
    """Signed path curvature ω/v [1/m] where the base moves."""
    moving = data[:, 4] > 1e-3
    return data[moving, 5] / data[moving, 4]


def test_left_wheel_step_turns_clockwise(tmp_path: Path) -> None:
    """A torque step on the left wheel alone drives forward on a clockwise arc (curvature < 0)."""
    data = run_profile(tmp_path, (f"{LEFT}@0=0.2",))
    assert data[-1, 1] > 0.01 and data[-1, 2] < 0 and data[-1, 3] < 0
    assert np.all(curvature(data)[10:] < 0)


def test_right_wheel_step_turns_counterclockwise(tmp_path: Path) -> None:
    """A torque step on the right wheel alone drives forward on a counter-clockwise arc (curvature > 0)."""
    data = run_profile(tmp_path, (f"{RIGHT}@0=0.2",))
    assert data[-1, 1] > 0.01 and data[-1, 2] > 0 and data[-1, 3] > 0
    assert np.all(curvature(data)[10:] > 0)


def test_delayed_second_step_stops_the_turning(tmp_path: Path) -> None:
    """Right step, then the same left step 0.2 s later.

    The base turns left, then its heading rate stops changing (equal torques produce no yaw
    acceleration) and the path straightens.
    """
    data = run_profile(tmp_path, (f"{RIGHT}@0=0.2", f"{LEFT}@0.2=0.2"))
    t, omega = data[:, 0], data[:, 5]
    one = (t > 0.02) & (t < 0.19)
    equal = t > 0.3
    yaw_acc_one = np.polyfit(t[one], omega[one], 1)[0]
    yaw_acc_equal = np.polyfit(t[equal], omega[equal], 1)[0]
    assert yaw_acc_one > 0 and omega[equal].min() > 0  # it turned left
    assert abs(yaw_acc_equal) < 0.1 * yaw_acc_one  # heading rate ≈ constant once torques are equal
    kappa = curvature(data[equal])
    assert kappa[-1] < 0.5 * kappa[0]  # the path straightens as the speed grows


def test_equal_steps_drive_straight(tmp_path: Path) -> None:
    """Equal torque steps on both wheels from rest drive straight ahead: heading rate ≈ 0."""
    data = run_profile(tmp_path, (f"{RIGHT}@0=0.2", f"{LEFT}@0=0.2"))
    assert data[-1, 1] > 0.05
    assert np.abs(data[:, 5]).max() < 1e-3 and abs(data[-1, 2]) < 1e-3 * data[-1, 1] + 1e-5
