"""`mobman control goal`'s arguments: the reference built for each controller type, and the errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobman.cli.control_goal import (
    NAMED_POSES,
    GoalArgumentError,
    build_reference,
    feedback_line,
    goal_errors,
)
from mobman.control.cartesian_goal import pose_from_position_quaternion
from mobman.control.computed_torque import WAM_JOINTS
from mobman.msgs import BaseAcceleration, BaseGoal, CartesianTarget, ControllerStatus, JointTarget


def test_backstepping_goal_is_a_base_pose_in_the_odom_frame() -> None:
    """X Y THETA (negative numbers and a 'deg' angle too) become a BaseGoal in the odom frame."""
    goal = build_reference("twil_backstepping", "nonsmooth_backstepping", ["-1", "0.5", "90deg"])
    assert goal == BaseGoal(x_m=-1.0, y_m=0.5, theta_rad=math.pi / 2, frame="odom")


@pytest.mark.parametrize("args", [["1", "1"], ["1", "1", "0", "0"], []])
def test_backstepping_goal_needs_three_numbers(args: list[str]) -> None:
    """Another count of values is refused, saying X Y THETA with units and the count received."""
    with pytest.raises(GoalArgumentError, match=rf"X Y THETA \[m, m, rad\].*got {len(args)} value"):
        build_reference("twil_backstepping", "nonsmooth_backstepping", args)


def test_a_word_where_a_number_belongs_is_named() -> None:
    """A value that is no number is refused naming the argument and the value."""
    with pytest.raises(GoalArgumentError, match=r"Y \[m\]: 'north' is not a number"):
        build_reference("twil_backstepping", "nonsmooth_backstepping", ["1", "north", "0"])


def test_linearizing_goal_is_two_accelerations() -> None:
    """V_DOT OMEGA_DOT become a BaseAcceleration; three values are refused."""
    assert build_reference("lin", "linearizing", ["0.2", "-0.1"]) == BaseAcceleration(
        v_dot_m_s2=0.2, omega_dot_rad_s2=-0.1
    )
    with pytest.raises(GoalArgumentError, match="V_DOT OMEGA_DOT"):
        build_reference("lin", "linearizing", ["0.2", "-0.1", "0"])


@pytest.mark.parametrize("type_name", ["joint_trajectory", "computed_torque"])
def test_named_pose_becomes_the_wam_joint_target(type_name: str) -> None:
    """'initial' is mobman.models.wam.INITIAL for the WAM's joints, by name."""
    from mobman.models.wam import INITIAL

    target = build_reference("arm", type_name, ["initial"], WAM_JOINTS)
    assert target == JointTarget(position=tuple(float(v) for v in INITIAL), names=WAM_JOINTS)


def test_joint_positions_must_be_one_per_joint() -> None:
    """Seven numbers are a JointTarget; six are refused naming the seven joints and the poses."""
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, 7)
    target = build_reference("arm", "joint_trajectory", [f"{v:.17g}" for v in q], WAM_JOINTS)
    assert np.allclose(target.position, q, rtol=0, atol=0) and target.names == WAM_JOINTS
    with pytest.raises(
        GoalArgumentError,
        match=r"7 joint positions \[rad\] \(wam_joint_1.*wam_joint_7\).*home.*got 6 value",
    ):
        build_reference("arm", "joint_trajectory", ["0"] * 6, WAM_JOINTS)


def test_unknown_pose_lists_the_named_poses() -> None:
    """An unknown pose name is refused with the list of named poses."""
    with pytest.raises(GoalArgumentError, match="unknown pose 'hme'") as info:
        build_reference("arm", "computed_torque", ["hme"], WAM_JOINTS)
    assert all(name in info.value.hint for name in NAMED_POSES)


def test_cartesian_goal_from_roll_pitch_yaw_matches_the_quaternion_form() -> None:
    """X Y Z ROLL PITCH YAW gives the same rotation as the quaternion of Rz Ry Rx; a quaternion is normalised."""
    target = build_reference(
        "cart", "cartesian_goal", ["0.4", "0", "0.3", "0.1", "-0.2", "0.3"], WAM_JOINTS
    )
    assert isinstance(target, CartesianTarget) and target.position_m == (0.4, 0.0, 0.3)
    r, p, y = 0.1, -0.2, 0.3
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    assert np.allclose(
        pose_from_position_quaternion(target.position_m, target.quaternion_xyzw)[:3, :3],
        rz @ ry @ rx,
    )
    scaled = build_reference(
        "cart", "cartesian_goal", ["0.4", "0", "0.3", "0", "0", "0", "2"], WAM_JOINTS
    )
    assert scaled.quaternion_xyzw == (0.0, 0.0, 0.0, 1.0)


def test_a_type_without_goals_is_refused_with_the_types_that_take_one() -> None:
    """effort_forward takes no goal: the error lists the types and their arguments."""
    with pytest.raises(
        GoalArgumentError, match="effort_forward controller, which takes no goal"
    ) as info:
        build_reference("twil_effort", "effort_forward", ["1"])
    assert (
        "nonsmooth_backstepping: X Y THETA" in info.value.hint
        and "joint_trajectory" in info.value.hint
    )


def test_feedback_reports_distance_and_heading_for_the_base_and_joint_error_for_the_arm() -> None:
    """The errors come from the status values by name, with units in the feedback line."""
    base = ControllerStatus(
        controller="bs",
        tick=1,
        stamp_ns=1,
        names=("e", "heading_error_rad", "u1"),
        values=(0.25, math.radians(-3.0), 0.1),
    )
    assert goal_errors("nonsmooth_backstepping", base) == {
        "distance_m": 0.25,
        "heading_error_rad": math.radians(-3.0),
    }
    assert "distance 0.250 m" in feedback_line("nonsmooth_backstepping", base, 1.0)
    assert "heading error -3.00°" in feedback_line("nonsmooth_backstepping", base, 1.0)
    arm = ControllerStatus(
        controller="tr", tick=1, stamp_ns=1, names=("goal_error_rad",), values=(0.0123,)
    )
    assert goal_errors("joint_trajectory", arm) == {"joint_error_max_rad": 0.0123}
    assert "joint error 0.0123 rad" in feedback_line("joint_trajectory", arm, 1.0)
