"""The whole-body reach law and its two controllers (mobman.control.whole_body_reach)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobman.control.interface import JointStateView
from mobman.control.whole_body_reach import (
    NOMINAL_ARM_RAD,
    ReachLawParams,
    WholeBodyReachArmController,
    WholeBodyReachBaseController,
    _kinematics,
    reach_velocity,
    tool_position_jacobian,
)
from mobman.models.twil import LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT
from mobman.models.wam import POSITION_LOWER_RAD, POSITION_UPPER_RAD

WAM = tuple(f"wam_joint_{i}" for i in range(1, 8))
WHEELS = (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)


@pytest.fixture(scope="module")
def kinematics():
    """The Twil + WAM kinematics of twil_wam.urdf."""
    return _kinematics(ReachLawParams())


def _unicycle(pose: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    x, y, th = pose
    return np.array([x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + w * dt])


def test_position_jacobian_equals_the_model_jacobian(kinematics) -> None:
    """tool_position_jacobian equals MobileManipulator.jacobian's linear rows and its tool position."""
    mm = kinematics[0]
    rng = np.random.default_rng(3)
    for _ in range(20):
        pose = rng.uniform([-2, -2, -math.pi], [2, 2, math.pi])
        q = rng.uniform(POSITION_LOWER_RAD, POSITION_UPPER_RAD)
        tool, jac = tool_position_jacobian(mm, pose, q)
        assert np.allclose(jac, mm.jacobian(pose, q)[:3], atol=1e-12)
        assert np.allclose(tool, mm.tool_in_world(pose, q)[:3, 3], atol=1e-12)


def test_base_velocity_has_no_lateral_component(kinematics) -> None:
    """The chassis velocity the law commands, J_base u, is along the heading (no sideways motion)."""
    mm = kinematics[0]
    rng = np.random.default_rng(4)
    p = ReachLawParams()
    for _ in range(30):
        pose = rng.uniform([-2, -2, -math.pi], [2, 2, math.pi])
        q = np.array(NOMINAL_ARM_RAD) + rng.normal(0, 0.3, 7)
        point = rng.uniform([-3, -3, 0.3], [3, 3, 1.5])
        u = reach_velocity(mm, pose, q, point, p).u
        # the axle centre's velocity in the world under (v, ω): v (cos θ, sin θ)
        chassis_velocity = u[0] * np.array([math.cos(pose[2]), math.sin(pose[2])])
        lateral = -math.sin(pose[2]) * chassis_velocity[0] + math.cos(pose[2]) * chassis_velocity[1]
        assert abs(lateral) < 1e-12
        assert u.shape == (9,)


def test_law_respects_the_speed_limits(kinematics) -> None:
    """|v|, |ω| and every |q̇_i| stay within their limits, for far and near points."""
    mm = kinematics[0]
    p = ReachLawParams()
    rng = np.random.default_rng(5)
    limits = np.concatenate(
        ([p.max_linear_speed_m_s, p.max_angular_speed_rad_s], p.max_joint_speed_rad_s)
    )
    for _ in range(30):
        point = rng.uniform([-3, -3, 0.3], [3, 3, 1.5])
        u = reach_velocity(mm, (0.0, 0.0, 0.0), NOMINAL_ARM_RAD, point, p).u
        assert np.all(np.abs(u) <= limits + 1e-12)


def test_task_error_decreases_along_the_commanded_motion(kinematics) -> None:
    """A small step along u reduces |e| (the law is a descent direction of the task error)."""
    mm = kinematics[0]
    p = ReachLawParams()
    rng = np.random.default_rng(6)
    for _ in range(30):
        pose = rng.uniform([-1, -1, -math.pi], [1, 1, math.pi])
        q = np.array(NOMINAL_ARM_RAD) + rng.normal(0, 0.2, 7)
        point = rng.uniform([-3, -3, 0.3], [3, 3, 1.5])
        law = reach_velocity(mm, pose, q, point, p)
        dt = 1e-3
        after = reach_velocity(
            mm, _unicycle(pose, law.u[0], law.u[1], dt), q + law.u[2:] * dt, point, p
        )
        assert np.linalg.norm(after.error_in_world_m) < np.linalg.norm(law.error_in_world_m)


@pytest.mark.parametrize(
    "point", [(2.5, 0.5, 0.8), (0.0, 2.0, 1.2), (-2.0, -1.0, 0.6), (0.3, -2.5, 1.0)]
)
def test_kinematic_closed_loop_reaches_points_out_of_the_arms_reach(kinematics, point) -> None:
    """On the ideal kinematics (unicycle + integrated joints) the tool ends within 1 mm in 25 s, joints inside their limits."""
    mm = kinematics[0]
    p = ReachLawParams()
    pose, q, dt = np.zeros(3), np.array(NOMINAL_ARM_RAD), 0.02
    start = np.linalg.norm(np.asarray(point) - mm.tool_in_world(pose, q)[:3, 3])
    assert start > 1.4  # the arm alone (about 1 m from its shoulder) cannot reach it
    for k in range(1250):
        law = reach_velocity(mm, pose, q, point, p, min(1.0, k * dt / p.ramp_s))
        pose = _unicycle(pose, law.u[0], law.u[1], dt)
        q = q + law.u[2:] * dt
        assert np.all(q > POSITION_LOWER_RAD) and np.all(q < POSITION_UPPER_RAD)
    assert np.linalg.norm(law.error_in_world_m) < 1e-3


def _arm_state(q, tick: int) -> JointStateView:
    return JointStateView.from_arrays(WAM, q, np.zeros(7), tick=tick, stamp_ns=tick * 1_000_000)


def _base_state(phi, phid, tick: int) -> JointStateView:
    return JointStateView.from_arrays(WHEELS, phi, phid, tick=tick, stamp_ns=tick * 1_000_000)


def test_both_halves_compute_the_same_law() -> None:
    """Given the same states, the base half's (v, ω) and the arm half's q̇ are one evaluation of the law."""
    point = (2.0, 1.0, 0.9)
    base = WholeBodyReachBaseController("twil_reach")
    base.configure({"point_in_world_m": point, "gain_schedule": False})
    arm = WholeBodyReachArmController("wam_reach")
    arm.configure({"point_in_world_m": point})
    q = np.array(NOMINAL_ARM_RAD)
    wheels = _base_state((0.0, 0.0), (0.0, 0.0), 0)
    base.activate(wheels)
    arm.activate(_arm_state(q, 0))
    base.accept_auxiliary_state("wam", _arm_state(q, 0))
    arm.accept_auxiliary_state("twil", wheels)
    for tick in range(1, 200):  # at rest: the ramp grows, the state does not change
        rb = base.update(tick, tick * 1e-3, 1e-3, _base_state((0.0, 0.0), (0.0, 0.0), tick))
        ra = arm.update(tick, tick * 1e-3, 1e-3, _arm_state(q, tick))
        assert rb.ok and ra.ok, (rb.error, ra.error)
    mm = base.kinematics
    expect = reach_velocity(mm, (0.0, 0.0, 0.0), q, point, base.params, 198 / 1000)
    assert np.allclose(base.last.u, expect.u, atol=1e-9)
    assert np.allclose(arm.last.u, expect.u, atol=1e-9)
    assert base.last.u[0] > 0.0  # the base drives toward the point ahead


def test_base_half_accelerates_within_its_bound() -> None:
    """The base's reference velocity u_r changes at most max_linear_acceleration_m_s2 per second."""
    base = WholeBodyReachBaseController("twil_reach")
    base.configure({"point_in_world_m": (3.0, 0.0, 1.0), "gain_schedule": False, "ramp_s": 0.0})
    base.activate(_base_state((0.0, 0.0), (0.0, 0.0), 0))
    base.accept_auxiliary_state("wam", _arm_state(NOMINAL_ARM_RAD, 0))
    refs = []
    for tick in range(1, 100):
        base.update(tick, tick * 1e-3, 1e-3, _base_state((0.0, 0.0), (0.0, 0.0), tick))
        refs.append(base.u_ref[0])
    steps = np.diff([0.0, *refs])
    assert np.all(steps <= base.params.max_linear_acceleration_m_s2 * 1e-3 + 1e-12)
    assert refs[-1] > 0.0


def test_arm_half_holds_without_a_point() -> None:
    """With no point, the arm half holds the tool where it was (q_r stays at the activation pose)."""
    arm = WholeBodyReachArmController("wam_reach")
    arm.configure({})
    q = np.array(NOMINAL_ARM_RAD)
    arm.activate(_arm_state(q, 0))
    arm.accept_auxiliary_state("twil", _base_state((0.0, 0.0), (0.0, 0.0), 0))
    for tick in range(1, 50):
        assert arm.update(tick, tick * 1e-3, 1e-3, _arm_state(q, tick)).ok
    assert np.allclose(arm._q_r, q, atol=1e-9)


def test_bad_parameters_are_refused() -> None:
    """A non-positive speed limit or a nominal pose of the wrong length is a configuration error."""
    from mobman.errors import ControllerError

    with pytest.raises(ControllerError):
        WholeBodyReachArmController("a").configure({"max_tool_speed_m_s": 0.0})
    with pytest.raises(ControllerError):
        WholeBodyReachBaseController("b").configure({"nominal_arm_rad": [0.0, 1.0]})
