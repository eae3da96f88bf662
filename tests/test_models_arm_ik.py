"""Numerical IK of any arm group (mobman.models.arm_ik) on third-party arms: UR5, Panda, kuka_iiwa."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet_data
import pytest
import yaml

from mobman.control.computed_torque import make_arm_model
from mobman.control.context import ControllerContext
from mobman.description import RobotFile, load_robot_file
from mobman.description.package_path import cmeel_share
from mobman.errors import UnreachableError
from mobman.models.arm_ik import IkOptions, JointLimits, solve_ik

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "robots"
KUKA_JOINTS = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
POSITION_TOL_M = 1e-6
ORIENTATION_TOL_RAD = 1e-5
N_TARGETS = 50


def has_example_robot_data() -> bool:
    """Whether PyPI's example-robot-data is installed (the UR5 and the Panda)."""
    share = cmeel_share()
    return share is not None and (share / "example-robot-data").is_dir()


def kuka_robot_file(folder: Path) -> Path:
    """A robot file of pybullet_data's kuka_iiwa: one arm group, joints 1-7, tool at link 7."""
    path = folder / "kuka_iiwa.yaml"
    urdf = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    body = {
        "name": "kuka_iiwa",
        "urdf": str(urdf),
        "groups": {"arm": {"kind": "arm", "joints": KUKA_JOINTS, "tool_frame": "lbr_iiwa_link_7"}},
    }
    path.write_text(yaml.safe_dump(body))
    return path


def robot_path(name: str, folder: Path) -> Path:
    """The robot file of ``name`` (skips the example-robot-data arms when it is missing)."""
    if name == "kuka_iiwa":
        return kuka_robot_file(folder)
    if not has_example_robot_data():
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return EXAMPLES / f"{name}.yaml"


ARMS = ("ur5", "panda", "kuka_iiwa")


@pytest.fixture(scope="module", params=ARMS)
def arm(request, tmp_path_factory):  # type: ignore[no-untyped-def]
    """(robot file, its arm's ArmPinocchioModel, joint limits) of each arm."""
    robot: RobotFile = load_robot_file(robot_path(request.param, tmp_path_factory.mktemp("r")))
    model = make_arm_model("pinocchio", ControllerContext(robot=robot, group="arm"))
    return robot, model, JointLimits.of_model(model)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle of the rotation between two 3×3 rotation matrices [rad]."""
    return float(np.linalg.norm(pin.log3(a.T @ b)))


def test_ik_of_fk_reaches_the_pose_within_the_limits(arm) -> None:  # type: ignore[no-untyped-def]
    """For 50 seeded random q within the limits, IK(FK(q)) from the initial pose reaches FK(q) within 1e-6 m and 1e-5 rad, within the limits."""
    robot, model, limits = arm
    rng = np.random.default_rng(20240611)
    q_start = np.array(robot.initial_pose("arm"))
    for _ in range(N_TARGETS):
        target = model.tool_pose_in_root(rng.uniform(limits.lower, limits.upper))
        sol = solve_ik(model, target, q_start, limits)
        reached = model.tool_pose_in_root(sol.q)
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) <= POSITION_TOL_M
        assert rotation_angle(reached[:3, :3], target[:3, :3]) <= ORIENTATION_TOL_RAD
        assert np.all(sol.q >= limits.lower) and np.all(sol.q <= limits.upper)


def test_a_nearby_target_is_solved_from_the_current_pose_without_restarts(arm) -> None:  # type: ignore[no-untyped-def]
    """A target 0.2 rad per joint from the current pose converges on the first attempt, within 20 iterations."""
    robot, model, limits = arm
    rng = np.random.default_rng(7)
    q_now = np.array(robot.initial_pose("arm"))
    for _ in range(10):
        q_goal = np.clip(q_now + rng.uniform(-0.2, 0.2, len(q_now)), limits.lower, limits.upper)
        sol = solve_ik(model, model.tool_pose_in_root(q_goal), q_now, limits)
        assert sol.attempts == 1 and sol.iterations <= 20


def test_a_target_two_metres_away_raises_with_the_residuals(arm) -> None:  # type: ignore[no-untyped-def]
    """A pose 2 m beyond the tool raises UnreachableError giving how far the best attempt got."""
    robot, model, limits = arm
    q_now = np.array(robot.initial_pose("arm"))
    target = model.tool_pose_in_root(q_now)
    target[:3, 3] += (2.0, 0.0, 0.0)
    with pytest.raises(UnreachableError, match=r"ended .* m and .* rad from it") as info:
        solve_ik(model, target, q_now, limits)
    assert info.value.data["position_error_m"] > 0.5
    assert info.value.data["attempts"] == 1 + IkOptions().restarts


def test_the_solve_is_deterministic(arm) -> None:  # type: ignore[no-untyped-def]
    """Solving the same far target twice gives the same joint angles bit for bit (seeded restarts)."""
    robot, model, limits = arm
    rng = np.random.default_rng(11)
    q_now = np.array(robot.initial_pose("arm"))
    target = model.tool_pose_in_root(rng.uniform(limits.lower, limits.upper))
    a = solve_ik(model, target, q_now, limits)
    b = solve_ik(model, target, q_now, limits)
    assert np.array_equal(a.q, b.q) and a.total_iterations == b.total_iterations


def test_the_ur5s_whole_turn_joints_end_nearest_the_current_angles(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A UR5 target whose FK configuration is a turn away in its ±2π joints is solved a turn nearer the current angles."""
    robot = load_robot_file(robot_path("ur5", tmp_path))
    model = make_arm_model("pinocchio", ControllerContext(robot=robot, group="arm"))
    limits = JointLimits.of_model(model)
    q_now = np.array(robot.initial_pose("arm"))
    q_goal = q_now + np.array([0.1, -0.1, 0.1, 0.1, -0.1, 0.1])
    q_far = q_goal + 2.0 * np.pi * np.array([-1, 0, 0, 0, 1, -1])
    sol = solve_ik(model, model.tool_pose_in_root(q_far), q_now, limits)
    np.testing.assert_allclose(sol.q, q_goal, atol=1e-5)
