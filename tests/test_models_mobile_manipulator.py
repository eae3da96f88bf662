"""Mobile manipulator kinematics (mobman.models.mobile_manipulator, eqs. 190-192)."""

from __future__ import annotations

import numpy as np

from mobman import ROBOTS_DIR
from mobman.models import wam
from mobman.models.mobile_manipulator import MobileManipulator, chassis_in_world
from mobman.models.twil import ARM_JOINTS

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


def test_tool_from_the_6dof_base_state_is_pybullets_tool_link() -> None:
    """On the simulated twil_wam with the chassis rocking, (192) with the 6-DOF base state puts the tool on PyBullet's wam_tool link within 1e-5 m (measured 8e-8 m); the level (191) misses it by the tilt (3.7 mm)."""
    import pybullet as pb

    from mobman.models.payload import TOOL_IN_LINK7_M, TOOL_LINK
    from mobman.models.wam_pinocchio import WamPinocchioModel
    from services.sim.world import World

    mm = MobileManipulator.from_urdf(ROBOTS_DIR / "twil_wam.urdf", TOOL_IN_LINK7_M[2])
    arm = WamPinocchioModel()
    world = World("twil_wam", payload=None)
    try:
        q0 = np.array([0.3, 0.5, -0.2, 1.6, 0.4, 0.7, -0.3])
        world.set_initial_state(dict(zip(ARM_JOINTS, q0)))
        names, actuated = list(world.joint_names), list(world.actuated_names)
        j_arm = [names.index(n) for n in ARM_JOINTS]
        slots = [actuated.index(n) for n in ARM_JOINTS]
        tool = next(
            i
            for i in range(pb.getNumJoints(world.body, physicsClientId=world.cid))
            if pb.getJointInfo(world.body, i, physicsClientId=world.cid)[12].decode() == TOOL_LINK
        )
        worst_6dof = worst_level = 0.0
        for k in range(800):
            pos, vel, _ = world.read_joints()
            q, qd = np.array(pos)[j_arm], np.array(vel)[j_arm]
            if k % 50 == 0:
                p, orn, _, _ = world.base_state()
                x, y, theta, _, _ = world.base_pose()
                link = pb.getLinkState(
                    world.body, tool, computeForwardKinematics=True, physicsClientId=world.cid
                )
                truth = np.array(link[4])
                worst_6dof = max(
                    worst_6dof,
                    float(np.linalg.norm(mm.tool_in_world_6dof(p, orn, q)[:3, 3] - truth)),
                )
                worst_level = max(
                    worst_level,
                    float(np.linalg.norm(mm.tool_in_world((x, y, theta), q)[:3, 3] - truth)),
                )
            ref = q0 + 0.4 * np.sin(2 * np.pi * 0.8 * k * 1e-3)
            efforts = np.zeros(len(actuated))
            efforts[slots] = arm.rnea(q, qd, 200.0 * (ref - q) - 30.0 * qd)
            world.step(
                np.clip(
                    efforts, -np.array(world.effort_limits), np.array(world.effort_limits)
                ).tolist()
            )
    finally:
        world.close()
    assert worst_6dof < 1e-5
    assert worst_level > 1e-3  # the tilt the level composition drops (measured 3.7 mm)
