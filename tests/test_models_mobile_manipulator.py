"""Mobile manipulator kinematics (mobman.models.mobile_manipulator, eqs. 190-192)."""

from __future__ import annotations

import numpy as np

from mobman import ROBOTS_DIR
from mobman.models import wam
from mobman.models.mobile_manipulator import MobileManipulator, chassis_in_world

ROBOTS = ROBOTS_DIR


def _urdf_tool_pose(pose: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Tool (DH frame 7) pose from the URDF tree of twil_wam.urdf (independent of eq. 192)."""
    from mobman.models.twil import ARM_JOINTS, ROOT_LINK, _link_poses, _read_urdf

    _, _, joints = _read_urdf(ROBOTS / "twil_wam.urdf")
    poses, _ = _link_poses(joints, ROOT_LINK, dict(zip(ARM_JOINTS, q)))
    return chassis_in_world(pose[0], pose[1], pose[2], 0.1) @ poses["wam_tool"]


def test_pose_equals_urdf_composition() -> None:
    """0T_garra of (192) equals the tool pose through the kinematic tree of twil_wam.urdf."""
    rng = np.random.default_rng(1234)
    mm = MobileManipulator.from_urdf(ROBOTS / "twil_wam.urdf")
    for _ in range(5):
        pose, q = rng.uniform(-1, 1, 3), rng.uniform(-1.5, 1.5, 7)
        assert np.allclose(mm.tool_in_world(pose, q), _urdf_tool_pose(pose, q), atol=1e-9)


def test_pose_is_product_of_190_191_and_arm_fk() -> None:
    """0T_garra = 0T_chassi . chassi_T_base . base_T_garra."""
    mm = MobileManipulator.from_urdf(ROBOTS / "twil_wam.urdf")
    pose, q = np.array([0.5, -0.3, 1.1]), np.array(wam.INITIAL)
    expected = (
        chassis_in_world(0.5, -0.3, 1.1, mm.chassis_height_m)
        @ mm.mount_in_chassis
        @ (wam.T_SHOULDER_IN_MOUNT @ wam.forward_kinematics(q, mm.d7_m))
    )
    assert np.allclose(mm.tool_in_world(pose, q), expected)


def test_whole_body_jacobian_equals_finite_differences() -> None:
    """J(pose, q) [v, omega, q_dot] equals the finite-difference tool twist along the base motion."""
    rng = np.random.default_rng(1234)
    mm = MobileManipulator.from_urdf(ROBOTS / "twil_wam.urdf")
    for _ in range(5):
        pose, q = rng.uniform(-1, 1, 3), rng.uniform(-1.5, 1.5, 7)
        u, qd = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 7)
        twist = mm.jacobian(pose, q) @ np.r_[u, qd]
        assert np.allclose(twist, mm.tool_velocity_fd(pose, q, u, qd), atol=1e-6)
