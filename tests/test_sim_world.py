"""The PyBullet world: joints, dynamics settings, ground-truth frame, efforts."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from services.sim.world import World


@pytest.fixture(scope="module")
def twil() -> World:
    world = World("twil")
    yield world
    world.close()


def test_twil_interfaces_are_the_wheels_and_states_include_the_castor(twil: World) -> None:
    """Twil has effort interfaces on its two wheels and states on all four movable joints."""
    assert set(twil.actuated_names) == {"twil_wheel_right_joint", "twil_wheel_left_joint"}
    assert set(twil.joint_names) == set(twil.actuated_names) | {
        "twil_castor_swivel_joint",
        "twil_castor_wheel_joint",
    }


def test_default_damping_is_zero(twil: World) -> None:
    """PyBullet's default linear and angular damping is removed on every link."""
    # PyBullet does not report link damping: check its effect, a wheel spinning freely keeps its speed
    twil.reset()
    mass = pb.getDynamicsInfo(twil.body, -1, physicsClientId=twil.cid)[0]
    pb.resetBasePositionAndOrientation(
        twil.body, [0, 0, 2.0], [0, 0, 0, 1], physicsClientId=twil.cid
    )
    idx = twil.actuated_indices[0]
    pb.resetJointState(twil.body, idx, 0.0, 5.0, physicsClientId=twil.cid)
    pb.changeDynamics(
        twil.body, -1, mass=0.0, physicsClientId=twil.cid
    )  # pin the chassis in the air
    for _ in range(500):
        twil.step([0.0, 0.0])
    speed = pb.getJointState(twil.body, idx, physicsClientId=twil.cid)[1]
    pb.changeDynamics(twil.body, -1, mass=mass, physicsClientId=twil.cid)
    twil.reset()
    assert speed == pytest.approx(5.0, rel=1e-6)


def test_ground_truth_is_the_axle_centre(twil: World) -> None:
    """The ground-truth position is the midpoint of the two wheel centres (twil_base_link)."""
    twil.set_initial_state(base_pose=(0.3, -0.2, 0.7))
    for _ in range(300):
        twil.step([0.5, -0.2])
    x, y, theta, v, omega = twil.base_pose()
    wheels = [
        pb.getLinkState(twil.body, i, computeForwardKinematics=True, physicsClientId=twil.cid)[4]
        for i in twil.actuated_indices
    ]
    mid = np.mean(np.array(wheels), axis=0)
    assert (x, y) == pytest.approx((mid[0], mid[1]), abs=1e-6)
    right, left = np.array(wheels[0]), np.array(wheels[1])
    axis = left - right  # points along the chassis y axis
    assert theta == pytest.approx(math.atan2(axis[1], axis[0]) - math.pi / 2, abs=1e-6)
    twil.set_initial_state(base_pose=(0.0, 0.0, 0.0))


def test_forward_speed_and_yaw_rate_match_finite_differences(twil: World) -> None:
    """V and ω of the ground truth agree with finite differences of the pose."""
    twil.reset()
    for _ in range(400):
        twil.step([0.3, 0.1])
    x0, y0, th0, v0, w0 = twil.base_pose()
    twil.step([0.3, 0.1])
    x1, y1, th1, v1, w1 = twil.base_pose()
    dt = twil.physics_dt_s
    v_fd = (
        math.hypot(x1 - x0, y1 - y0)
        / dt
        * np.sign(math.cos(th0) * (x1 - x0) + math.sin(th0) * (y1 - y0))
    )
    assert (v0 + v1) / 2 == pytest.approx(v_fd, rel=2e-2, abs=1e-4)
    assert (w0 + w1) / 2 == pytest.approx((th1 - th0) / dt, rel=2e-2, abs=1e-4)
    twil.reset()


def test_measured_effort_is_the_applied_command(twil: World) -> None:
    """Measured effort reports the applied wheel efforts and zero on the passive castor."""
    twil.reset()
    twil.step([0.25, -0.5])
    _, _, effort = twil.read_joints()
    by_name = dict(zip(twil.joint_names, effort))
    assert by_name["twil_wheel_right_joint"] == 0.25 and by_name["twil_wheel_left_joint"] == -0.5
    assert by_name["twil_castor_swivel_joint"] == 0.0
    twil.reset()


def test_wam_is_fixed_with_urdf_limits() -> None:
    """The WAM world has a fixed base, seven actuated joints and URDF effort limits."""
    world = World("wam")
    try:
        assert world.fixed_base and len(world.actuated_names) == 7
        assert world.effort_limits[1] == pytest.approx(160.6)
        world.set_initial_state({"wam_joint_2": 0.5})
        position, _, _ = world.read_joints()
        assert position[1] == pytest.approx(0.5)
    finally:
        world.close()


def test_twil_wam_splits_one_body_into_two_robots() -> None:
    """twil_wam has one body whose joints split into robots twil (4) and wam (7)."""
    world = World("twil_wam")
    try:
        assert {r: len(s) for r, s in world.robots.items()} == {"twil": 4, "wam": 7}
        assert len(world.actuated_names) == 9
    finally:
        world.close()


def test_base_state_velocity_is_the_derivative_of_its_position(twil: World) -> None:
    """The 6-DOF ground truth: its origin is the planar ground truth's, and its velocity the finite difference of its position (3D)."""
    twil.reset()
    for _ in range(300):
        twil.step([0.4, -0.1])
    p0, orn0, v0, _ = twil.base_state()
    x, y, theta, v, _ = twil.base_pose()
    assert p0[:2] == pytest.approx((x, y), abs=1e-12)
    assert 2 * math.atan2(orn0[2], orn0[3]) == pytest.approx(theta, abs=1e-3)  # nearly level
    twil.step([0.4, -0.1])
    p1, orn1, v1, _ = twil.base_state()
    # semi-implicit Euler: the position moved by the new velocity
    assert np.subtract(p1, p0) / 1e-3 == pytest.approx(np.array(v1), abs=2e-4)
    assert math.hypot(*np.array(v0)[:2]) == pytest.approx(abs(v), abs=1e-3)
    assert sum(c * c for c in orn1) == pytest.approx(1.0, abs=1e-6)  # PyBullet's float precision
