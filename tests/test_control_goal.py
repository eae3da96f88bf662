"""The goal-reached flag: the settle rule (mobman.control.goal) and the controllers that raise it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mobman.control.backstepping import NonSmoothBacksteppingController, goal_frame_coordinates
from mobman.control.computed_torque import ComputedTorqueController
from mobman.control.goal import GoalMonitor
from mobman.control.interface import JointStateView
from mobman.errors import ControllerError
from mobman.msgs.types import BaseGoal, JointTarget
from tests.test_control_backstepping import DT_S, TwilPlant
from tests.test_control_computed_torque import JOINTS, TwoLink


def test_monitor_raises_the_flag_only_after_the_settle_time() -> None:
    """Within from t = 1 s: not reached before 1.25 s, reached from 1.25 s on (settle 0.25 s)."""
    m = GoalMonitor()
    flags = {round(t, 3): m.update(t, t >= 1.0, 0.25) for t in np.arange(0.0, 2.0, 0.01)}
    assert not any(v for t, v in flags.items() if t < 1.25)
    assert all(v for t, v in flags.items() if t >= 1.25)


def test_monitor_drops_the_flag_at_once_and_restarts_the_settle_time() -> None:
    """Leaving the region lowers the flag on that update; back inside it waits the whole settle time again."""
    m = GoalMonitor()
    assert m.update(0.0, True, 0.1) is False and m.update(0.2, True, 0.1) is True
    assert m.update(0.21, False, 0.1) is False
    assert m.update(0.22, True, 0.1) is False and m.update(0.30, True, 0.1) is False
    assert m.update(0.32, True, 0.1) is True


def _backstepping_run(
    goal: tuple[float, float, float], t_end_s: float
) -> tuple[
    NonSmoothBacksteppingController, TwilPlant, list[tuple[float, float, float, float, bool]]
]:
    """Closed loop on the pure model; per update (t, e, |x̄3|, |v|, goal_reached)."""
    c = NonSmoothBacksteppingController("bs")
    c.configure({})
    plant = TwilPlant(c)
    c.activate(plant.state(0.0))
    reference = BaseGoal(x_m=goal[0], y_m=goal[1], theta_rad=goal[2])
    log = []
    t = 0.0
    for tick in range(int(round(t_end_s / DT_S))):
        result = c.update(tick, t, DT_S, plant.state(t), reference if tick == 0 else None)
        assert result.ok, result.error
        s = c.status()
        log.append((t, s["e"], abs(s["heading_error_rad"]), abs(s["u1"]), result.goal_reached))
        plant.step(result.efforts, DT_S)
        t += DT_S
    return c, plant, log


def test_backstepping_flag_goes_true_within_tolerance_and_only_then() -> None:
    """To (1, 1, π/2): the flag rises within 30 s, never while e > 1.5 cm or the heading error > 1.5°, and only after 0.25 s without a break inside that region at under 2 cm/s (the defaults)."""
    c, plant, log = _backstepping_run((1.0, 1.0, math.pi / 2), 30.0)
    p = c.params
    assert p.reached_tolerance_m == 0.015 and p.reached_tolerance_rad == pytest.approx(
        math.radians(1.5)
    )
    first = next(i for i, row in enumerate(log) if row[4])
    tol_m, tol_rad = p.reached_tolerance_m, p.reached_tolerance_rad
    for _, e, heading, speed, reached in log:
        if reached:
            assert e <= tol_m and heading <= tol_rad and speed <= p.reached_speed_m_s
    inside = [
        row[1] <= tol_m and row[2] <= tol_rad and row[3] <= p.reached_speed_m_s for row in log
    ]
    run_start = first
    while run_start > 0 and inside[run_start - 1]:
        run_start -= 1
    assert log[first][0] - log[run_start][0] >= p.settle_time_s - 1e-9
    assert all(row[4] for row in log[first:])  # and stays reached while the law converges
    xb1, xb2, xb3 = goal_frame_coordinates(
        plant.s[0], plant.s[1], plant.s[2], 1.0, 1.0, math.pi / 2
    )
    assert math.hypot(xb1, xb2) < 0.02 and abs(xb3) < math.radians(2.0)


def _at_the_held_goal() -> tuple[NonSmoothBacksteppingController, TwilPlant, Any]:
    """A backstepping controller 0.4 s after activation at rest (its held goal), and its last result."""
    c = NonSmoothBacksteppingController("bs")
    c.configure({})
    plant = TwilPlant(c)
    c.activate(plant.state(0.0))
    for tick in range(400):
        result = c.update(tick, tick * DT_S, DT_S, plant.state(tick * DT_S))
    return c, plant, result


def test_backstepping_new_goal_lowers_the_flag_on_its_update() -> None:
    """Reached at the activation pose (the held goal); a new goal 1 m away clears the flag at once."""
    c, plant, result = _at_the_held_goal()
    assert result.goal_reached
    moved = c.update(400, 0.4, DT_S, plant.state(0.4), BaseGoal(x_m=1.0, y_m=0.0, theta_rad=0.0))
    assert not moved.goal_reached and c.accepted_references == 1


def test_failed_update_clears_the_flag() -> None:
    """A non-finite state gives the safe command with goal_reached False, even at the goal."""
    c, plant, result = _at_the_held_goal()
    assert result.ok and result.goal_reached
    bad = JointStateView(c.joints, np.array([math.nan, 0.0]), np.zeros(2), np.zeros(2))
    result = c.update(400, 0.4, DT_S, bad)
    assert not result.ok and not result.goal_reached


def test_computed_torque_flag_needs_the_joint_error_within_tolerance() -> None:
    """A 0.3 rad step on a two-link arm.

    The flag rises, and never while a joint is over 0.01 rad off or moving faster than 0.05 rad/s.
    """
    model = TwoLink()
    c = ComputedTorqueController("ct", model=model)
    c.configure({"joints": list(JOINTS)})
    q, qd, dt = np.array([0.1, 0.2]), np.zeros(2), 1e-3
    c.activate(JointStateView(JOINTS, q, qd, np.zeros(2)))
    goal = q + 0.3
    reached_at = None
    for tick in range(3000):
        res = c.update(
            tick,
            tick * dt,
            dt,
            JointStateView(JOINTS, q, qd, np.zeros(2)),
            JointTarget(position=tuple(goal)) if tick == 0 else None,
        )
        assert res.ok, res.error
        if res.goal_reached:
            assert np.abs(goal - q).max() <= 0.01 and np.abs(qd).max() <= 0.05
            reached_at = reached_at if reached_at is not None else tick * dt
        qdd = model.forward(q, qd, res.efforts)
        qd = qd + dt * qdd
        q = q + dt * qd
    assert reached_at is not None and reached_at < 2.5
    assert c.status()["goal_error_rad"] == pytest.approx(np.abs(goal - q).max(), abs=1e-3)


def test_joint_trajectory_flag_is_about_the_trajectory_end() -> None:
    """Home → initial: the flag stays down along the trajectory (tracking error small, target far) and rises after its end with the arm within 0.01 rad of the target."""
    import pinocchio as pin

    from mobman.control.joint_trajectory import JointTrajectoryController
    from mobman.models.wam import HOME, INITIAL
    from mobman.models.wam_pinocchio import WamPinocchioModel

    plant = WamPinocchioModel()
    c = JointTrajectoryController("traj", model=plant)
    c.configure({})
    q, qd, dt = HOME.copy(), np.zeros(7), 1e-3
    c.activate(JointStateView(c.joints, q, qd, np.zeros(7)))
    reached_at = None
    for k in range(4500):
        res = c.update(
            k,
            k * dt,
            dt,
            JointStateView(c.joints, q, qd, np.zeros(7)),
            JointTarget(position=tuple(INITIAL)) if k == 0 else None,
        )
        assert res.ok, res.error
        if res.goal_reached and reached_at is None:
            reached_at = k * dt
            assert np.abs(INITIAL - q).max() <= 0.01
        qd = qd + dt * pin.aba(plant.model, plant.data, q, qd, res.efforts)
        q = q + dt * qd
    assert c.trajectory is not None and reached_at is not None
    assert reached_at >= c.trajectory.duration


@pytest.mark.parametrize(
    ("key", "value"),
    [("reached_tolerance_m", 0.0), ("reached_tolerance_rad", -0.1), ("settle_time_s", -1.0)],
)
def test_bad_goal_tolerances_are_refused_by_name(key: str, value: float) -> None:
    """A tolerance <= 0 or a negative settle time is a configuration error naming the parameter."""
    with pytest.raises(ControllerError, match=key):
        NonSmoothBacksteppingController("bs").configure({key: value})
