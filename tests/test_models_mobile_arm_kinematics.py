"""Whole-body kinematics of any arm on a differential drive (mobman.models.mobile_arm_kinematics)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mobman import ROBOTS_DIR
from mobman.description import load_robot_file
from mobman.description.package_path import cmeel_share
from mobman.models.mobile_arm_kinematics import MobileArmKinematics
from mobman.models.mobile_manipulator import MobileManipulator
from mobman.models.urdf_kinematics import quaternion_xyzw
from mobman.models.wam import POSITION_LOWER_RAD, POSITION_UPPER_RAD

ROOT = Path(__file__).resolve().parent.parent
TIAGO = ROOT / "examples" / "robots" / "tiago.yaml"

needs_erd = pytest.mark.skipif(
    cmeel_share() is None or not (cmeel_share() / "example-robot-data").is_dir(),  # type: ignore[operator]
    reason="example-robot-data is not installed (pip install example-robot-data)",
)

#: A base whose root link is 0.1 m behind and 0.05 m below its axle, with a two-joint arm.
OFFSET_URDF = """<robot name="offset">
  <link name="base_link"><inertial><mass value="10"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wheel_r"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.08" length="0.03"/></geometry></collision></link>
  <link name="wheel_l"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.08" length="0.03"/></geometry></collision></link>
  <joint name="wheel_r_joint" type="continuous"><parent link="base_link"/><child link="wheel_r"/>
    <origin xyz="0.1 -0.2 0.05"/><axis xyz="0 1 0"/><limit effort="5" velocity="10"/></joint>
  <joint name="wheel_l_joint" type="continuous"><parent link="base_link"/><child link="wheel_l"/>
    <origin xyz="0.1 0.2 0.05"/><axis xyz="0 1 0"/><limit effort="5" velocity="10"/></joint>
  <link name="upper"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="lower"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"/>
  <joint name="shoulder" type="revolute"><parent link="base_link"/><child link="upper"/>
    <origin xyz="0.2 -0.1 0.6" rpy="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="lower"/><child link="tool"/><origin xyz="0.3 0 0.05"/></joint>
</robot>
"""


def _offset_robot(tmp_path: Path):
    (tmp_path / "offset.urdf").write_text(OFFSET_URDF)
    (tmp_path / "offset.yaml").write_text(
        "urdf: offset.urdf\n"
        "groups:\n"
        "  base: {kind: diff_drive, wheels: [wheel_r_joint, wheel_l_joint]}\n"
        "  arm: {kind: arm, joints: [shoulder, elbow], tool_frame: tool}\n"
    )
    return load_robot_file(tmp_path / "offset.yaml")


def _unicycle(pose, v: float, w: float, dt: float) -> np.ndarray:
    """The exact unicycle motion over dt from pose (arc of a circle)."""
    x, y, th = pose
    if abs(w) < 1e-12:
        return np.array([x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th])
    return np.array(
        [
            x + v / w * (math.sin(th + w * dt) - math.sin(th)),
            y - v / w * (math.cos(th + w * dt) - math.cos(th)),
            th + w * dt,
        ]
    )


def _check_finite_differences(k: MobileArmKinematics, lower, upper, seed: int) -> None:
    rng = np.random.default_rng(seed)
    h = 1e-6
    for _ in range(20):
        pose = rng.uniform([-2, -2, -math.pi], [2, 2, math.pi])
        q = rng.uniform(lower, upper)
        u = rng.normal(0.0, 1.0, 2 + k.n)
        tool, jac = k.tool_position_jacobian(pose, q)
        assert np.allclose(tool, k.tool_in_world(pose, q)[:3, 3], atol=1e-12)
        a = k.tool_in_world(_unicycle(pose, u[0], u[1], -h), q - h * u[2:])[:3, 3]
        b = k.tool_in_world(_unicycle(pose, u[0], u[1], h), q + h * u[2:])[:3, 3]
        assert np.allclose(jac @ u, (b - a) / (2 * h), atol=1e-7)


def test_twil_wam_equals_the_thesis_model() -> None:
    """On twil_wam, tool pose and Jacobian equal MobileManipulator's (eqs. 190-192, d7 = 0.06) to 1e-12."""
    k = MobileArmKinematics.from_robot_file(load_robot_file("twil_wam"))
    mm = MobileManipulator.from_urdf(ROBOTS_DIR / "twil_wam.urdf", 0.06)
    assert np.allclose(k.root_in_base[:3, 3], (0.0, 0.0, mm.chassis_height_m), atol=1e-12)
    rng = np.random.default_rng(1)
    for _ in range(30):
        pose = rng.uniform([-2, -2, -math.pi], [2, 2, math.pi])
        q = rng.uniform(POSITION_LOWER_RAD, POSITION_UPPER_RAD)
        assert np.allclose(k.tool_in_world(pose, q), mm.tool_in_world(pose, q), atol=1e-12)
        _, jac = k.tool_position_jacobian(pose, q)
        assert np.allclose(jac, mm.jacobian(pose, q)[:3], atol=1e-12)


def test_twil_wam_jacobian_matches_finite_differences() -> None:
    """J u equals the tool's velocity by central differences along the unicycle motion and q̇."""
    k = MobileArmKinematics.from_robot_file(load_robot_file("twil_wam"))
    _check_finite_differences(k, POSITION_LOWER_RAD, POSITION_UPPER_RAD, 2)


def test_a_root_off_the_axle_is_placed_about_the_axle_centre(tmp_path: Path) -> None:
    """A root 0.1 m behind and 0.05 m below the axle: B_T_R from the wheels, ω turns about the axle."""
    k = MobileArmKinematics.from_robot_file(_offset_robot(tmp_path))
    assert np.allclose(k.root_in_base[:3, 3], (-0.1, 0.0, 0.08 - 0.05), atol=1e-12)
    assert np.allclose(k.root_in_base[:3, :3], np.eye(3))
    _check_finite_differences(k, (-2.0, -2.0), (2.0, 2.0), 3)
    # the base frame's pose from the root's planar pose, and back
    root = (0.7, -0.4, 1.1)
    base = k.base_pose_of_root(root)
    t = k.root_in_world(base)
    assert np.allclose((t[0, 3], t[1, 3], math.atan2(t[1, 0], t[0, 0])), root, atol=1e-12)


def test_six_dof_root_pose_of_a_level_base_gives_the_planar_result(tmp_path: Path) -> None:
    """The 6-DOF form at the root's level pose equals the planar tool_in_world."""
    k = MobileArmKinematics.from_robot_file(_offset_robot(tmp_path))
    pose, q = (0.3, 0.2, -0.8), np.array([0.4, -0.7])
    root = k.root_in_world(pose)
    six = k.tool_in_world_6dof(root[:3, 3], quaternion_xyzw(root[:3, :3]), q)
    assert np.allclose(six, k.tool_in_world(pose, q), atol=1e-12)


@needs_erd
def test_tiago_root_is_below_the_axle_and_the_jacobian_matches_finite_differences() -> None:
    """The TIAGo's base_footprint is on the floor right below the axle centre; J u matches differences."""
    rf = load_robot_file(TIAGO)
    k = MobileArmKinematics.from_robot_file(rf)
    assert np.allclose(k.root_in_base, np.eye(4), atol=1e-9)
    urdf = rf.urdf
    lower = [urdf.joint[j].lower for j in k.joints]
    upper = [urdf.joint[j].upper for j in k.joints]
    _check_finite_differences(k, lower, upper, 4)
