"""joint_trajectory and cartesian_goal on the WAM (Pinocchio plant)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mobman.control.interface import JointStateView
from mobman.control.joint_trajectory import (
    WAM_ACCELERATION_LIMITS_RAD_S2,
    WAM_VELOCITY_LIMITS_RAD_S,
    JointTrajectoryController,
)
from mobman.msgs.types import JointTarget


def test_joint_trajectory_respects_limits_and_ends_at_target() -> None:
    """The reference from home to initial stays within the velocity/acceleration limits, and the arm (Pinocchio ABA plant, 1 ms) ends at the target."""
    from mobman.models.wam import HOME, INITIAL
    from mobman.models.wam_pinocchio import WamPinocchioModel

    plant = WamPinocchioModel()
    c = JointTrajectoryController("traj", model=plant)
    c.configure({})
    q, qd, dt = HOME.copy(), np.zeros(7), 1e-3
    c.activate(JointStateView(c.joints, q, qd, np.zeros(7)))
    ref = JointTarget(position=tuple(INITIAL))
    vmax, amax = np.array(WAM_VELOCITY_LIMITS_RAD_S), np.array(WAM_ACCELERATION_LIMITS_RAD_S2)
    peak_v = np.zeros(7)
    peak_a = np.zeros(7)
    steps = 4000
    for k in range(steps):
        res = c.update(
            k, k * dt, dt, JointStateView(c.joints, q, qd, np.zeros(7)), ref if k == 0 else None
        )
        assert res.ok, res.error
        q_r, qd_r, qdd_r = c.reference_at(k * dt, q, qd)
        peak_v = np.maximum(peak_v, np.abs(qd_r))
        peak_a = np.maximum(peak_a, np.abs(qdd_r))
        qdd = pin.aba(plant.model, plant.data, q, qd, res.efforts)
        qd = qd + dt * qdd  # semi-implicit Euler
        q = q + dt * qd
    assert c.trajectory is not None and c.trajectory.duration < steps * dt - 0.5
    assert np.all(peak_v <= vmax * (1 + 1e-9)) and np.all(peak_a <= amax * (1 + 1e-9))
    assert np.abs(q - INITIAL).max() < 1e-3 and np.abs(qd).max() < 1e-2


def test_cartesian_goal_reaches_the_tool_pose() -> None:
    """cartesian_goal brings the tool to a reachable pose (FK of a random in-limits configuration)."""
    from mobman.control.cartesian_goal import CartesianGoalController
    from mobman.models.wam import INITIAL, forward_kinematics
    from mobman.models.wam_pinocchio import WamPinocchioModel
    from mobman.msgs.types import CartesianTarget

    rng = np.random.default_rng(1234)
    plant = WamPinocchioModel()
    q_goal = INITIAL + rng.uniform(-0.3, 0.3, 7)
    pose = forward_kinematics(q_goal)
    r = pose[:3, :3]
    w = np.sqrt(max(0.0, 1 + np.trace(r))) / 2
    quat = np.array(
        [
            (r[2, 1] - r[1, 2]) / (4 * w),
            (r[0, 2] - r[2, 0]) / (4 * w),
            (r[1, 0] - r[0, 1]) / (4 * w),
            w,
        ]
    )
    ref = CartesianTarget(
        position_m=tuple(pose[:3, 3]), quaternion_xyzw=tuple(quat / np.linalg.norm(quat))
    )
    c = CartesianGoalController("cart", model=plant)
    c.configure({})
    q, qd, dt = INITIAL.copy(), np.zeros(7), 1e-3
    c.activate(JointStateView(c.joints, q, qd, np.zeros(7)))
    for k in range(3000):
        res = c.update(
            k, k * dt, dt, JointStateView(c.joints, q, qd, np.zeros(7)), ref if k == 0 else None
        )
        assert res.ok, res.error
        qd = qd + dt * pin.aba(plant.model, plant.data, q, qd, res.efforts)
        q = q + dt * qd
    assert c.rejected_references == 0, c.last_reference_error
    reached = forward_kinematics(q)
    assert np.linalg.norm(reached[:3, 3] - pose[:3, 3]) < 2e-3
    assert np.abs(reached[:3, :3] - pose[:3, :3]).max() < 5e-3
