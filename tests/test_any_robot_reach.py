"""The whole-body reach on a robot file (the TIAGo): generated controllers, law from the context, scenario in ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mobman.control.context import ControllerContext
from mobman.control.generate import controllers_for_robot
from mobman.control.interface import JointStateView
from mobman.control.whole_body_reach import (
    WholeBodyReachArmController,
    WholeBodyReachBaseController,
    mobile_arm,
    reach_velocity,
    robot_file_groups,
)
from mobman.description import load_robot_file
from mobman.description.package_path import cmeel_share
from mobman.models.mobile_arm_kinematics import MobileArmKinematics
from mobman.models.mobile_manipulator import MobileManipulator

ROOT = Path(__file__).resolve().parent.parent
TIAGO = ROOT / "examples" / "robots" / "tiago.yaml"

needs_erd = pytest.mark.skipif(
    cmeel_share() is None or not (cmeel_share() / "example-robot-data").is_dir(),  # type: ignore[operator]
    reason="example-robot-data is not installed (pip install example-robot-data)",
)

#: 2 m ahead, 0.2 m to the left, 0.9 m high: out of the arm's reach from the start.
POINT = (2.0, 0.2, 0.9)


def _halves(point=POINT):
    rf = load_robot_file(TIAGO)
    config = controllers_for_robot(rf)
    base = WholeBodyReachBaseController("base_reach")
    base.configure(
        {**config["base_reach"]["params"], "point_in_world_m": point},
        ControllerContext(robot=rf, group="base"),
    )
    arm = WholeBodyReachArmController("arm_reach")
    arm.configure(
        {**config["arm_reach"]["params"], "point_in_world_m": point},
        ControllerContext(robot=rf, group="arm"),
    )
    return rf, base, arm


@needs_erd
def test_generated_reach_controllers_name_the_groups() -> None:
    """A base + arm robot file gets <base>_reach and <arm>_reach in its groups' hosts, with fallbacks."""
    rf = load_robot_file(TIAGO)
    config = controllers_for_robot(rf)
    base, arm = config["base_reach"], config["arm_reach"]
    assert (base["type"], base["host"], base["robot"]) == (
        "whole_body_reach_base",
        "base_ctrl",
        "base",
    )
    assert (arm["type"], arm["host"], arm["robot"]) == ("whole_body_reach_arm", "arm_ctrl", "arm")
    assert base["joints"] == list(rf.groups["base"].wheels)
    assert arm["joints"] == list(rf.groups["arm"].joints)
    assert base["fallback_controllers"] == ["base_effort"]
    assert arm["fallback_controllers"] == ["arm_hold"]


@needs_erd
def test_halves_take_robots_joints_and_models_from_the_context() -> None:
    """Each half names the other group as its auxiliary robot and runs on the robot file's kinematics."""
    rf, base, arm = _halves()
    assert base.auxiliary_robots == ("arm",) and arm.auxiliary_robots == ("base",)
    assert base.joints == rf.groups["base"].wheels and arm.joints == rf.groups["arm"].joints
    assert isinstance(base.kinematics, MobileArmKinematics)
    assert isinstance(arm.kinematics, MobileArmKinematics)
    urdf = rf.urdf
    lower = np.array([urdf.joint[j].lower for j in arm.joints])
    upper = np.array([urdf.joint[j].upper for j in arm.joints])
    assert np.allclose(arm._lower, lower + 0.025) and np.allclose(arm._upper, upper - 0.025)
    assert np.allclose(arm.mobile.law.nominal_arm_rad, 0.5 * (lower + upper))


@needs_erd
def test_both_halves_compute_the_same_law_on_the_tiago() -> None:
    """Given the same states, the base half's (v, ω) and the arm half's q̇ are one evaluation of the law."""
    rf, base, arm = _halves()
    arm_group, base_group = rf.groups["arm"], rf.groups["base"]
    q = np.array(rf.initial_pose("arm"))

    def arm_state(tick: int) -> JointStateView:
        return JointStateView.from_arrays(
            arm_group.joints, q, np.zeros(len(q)), tick=tick, stamp_ns=tick * 1_000_000
        )

    def base_state(tick: int) -> JointStateView:
        return JointStateView.from_arrays(
            base_group.wheels, (0.0, 0.0), (0.0, 0.0), tick=tick, stamp_ns=tick * 1_000_000
        )

    base.activate(base_state(0))
    arm.activate(arm_state(0))
    base.accept_auxiliary_state("arm", arm_state(0))
    arm.accept_auxiliary_state("base", base_state(0))
    for tick in range(1, 100):
        rb = base.update(tick, tick * 1e-3, 1e-3, base_state(tick))
        ra = arm.update(tick, tick * 1e-3, 1e-3, arm_state(tick))
        assert rb.ok and ra.ok, (rb.error, ra.error)
    m = base.mobile
    expect = reach_velocity(m.kinematics, (0.0, 0.0, 0.0), q, POINT, m.law, 98 / 1000, m.law_bounds)
    assert np.allclose(base.last.u, expect.u, atol=1e-9)
    assert np.allclose(arm.last.u, expect.u, atol=1e-9)
    assert float(base.last.task_velocity_m_s @ base.last.error_in_world_m) > 0.0


@needs_erd
def test_a_joint_at_its_bound_leaves_the_task_and_the_rest_makes_up() -> None:
    """A joint at its bound moving outward gets q̇ = 0; the base and the other joints still give ẋ_d."""
    from mobman.control.whole_body_reach import ReachLawParams

    rf = load_robot_file(TIAGO)
    m = mobile_arm(ControllerContext(robot=rf, group="arm"), ReachLawParams(null_gain_1_s=0.0))
    lower, upper = m.law_bounds
    cases = 0
    for i in range(m.kinematics.n):
        for side, bound in ((-1.0, lower), (1.0, upper)):
            q = np.array(m.law.nominal_arm_rad)
            q[i] = bound[i]
            for point in ((0.9, -0.5, 0.3), (0.2, 0.9, 1.4), (1.2, 0.3, 0.9)):
                free = reach_velocity(m.kinematics, (0.0, 0.0, 0.0), q, point, m.law)
                if side * free.u[2 + i] <= 0.0:
                    continue  # the unbounded law moves it inward: nothing to stop
                law = reach_velocity(
                    m.kinematics, (0.0, 0.0, 0.0), q, point, m.law, 1.0, m.law_bounds
                )
                assert law.u[2 + i] == 0.0
                _, jac = m.kinematics.tool_position_jacobian((0.0, 0.0, 0.0), q)
                xd = law.task_velocity_m_s * law.scale
                # within the damping's share (λ = 2 cm): measured at most 1.1 %
                assert np.linalg.norm(jac @ law.u - xd) < 0.05 * np.linalg.norm(xd)
                cases += 1
    assert cases >= 5


def test_the_thesis_robot_file_keeps_the_thesis_law() -> None:
    """twil_wam (the Twil's wheels, the WAM's joints) keeps MobileManipulator and the robots twil and wam."""
    rf = load_robot_file("twil_wam")
    assert robot_file_groups(ControllerContext(robot=rf, group="wam")) is None
    arm = WholeBodyReachArmController("wam_reach")
    arm.configure({}, ControllerContext(robot=rf, group="wam"))
    assert isinstance(arm.kinematics, MobileManipulator)
    assert arm.auxiliary_robots == ("twil",)
    assert arm.mobile.law_bounds is None


@needs_erd
@pytest.mark.slow
def test_tiago_tool_reaches_a_world_point_within_5_mm_in_ground_truth(tmp_path: Path) -> None:
    """The reach scenario on tiago.yaml: ground-truth tool error < 5 mm, base moved, no sideways slip."""
    from mobman.scenarios import reach

    summary, _ = reach.run(POINT, duration_s=30.0, robot=str(TIAGO), log_dir=tmp_path / "logs")
    assert summary["initial_distance_m"] > 1.0  # the arm alone cannot reach it
    assert summary["tool_error_world_m"] < 0.005, summary
    assert summary["goal_reached"] and summary["status_ok"], summary
    assert summary["time_to_converge_s"] is not None
    assert summary["base_travel_m"] > 1.0
    assert summary["max_lateral_speed_ground_truth_m_s"] < 0.005
    assert summary["arm_effort_within_limits"]
