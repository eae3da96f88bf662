"""``cartesian_goal``: moves the WAM tool to a :class:`CartesianTarget` (pose in the shoulder frame).

On each target: the pose → analytic IK (:func:`mobman.models.wam_ik.inverse_kinematics`, thesis
§2.3.3) at the requested arm angle φ (or the current one, :func:`mobman.models.wam_ik.arm_angle`)
→ the solution nearest the current joint angles → ``joint_trajectory`` to it (lasting at least
``duration_s``). An unreachable target is rejected (counted, reason in
``last_reference_error``) and the arm keeps doing what it did.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mobman.control.computed_torque import ArmDynamics
from mobman.control.interface import FloatArray, JointStateView, register_controller_type
from mobman.control.joint_trajectory import JointTrajectoryController, JointTrajectoryParams
from mobman.errors import ControllerError
from mobman.models.urdf_kinematics import pose_from_position_quaternion
from mobman.msgs.types import CartesianTarget

__all__ = [
    "CartesianGoalParams",
    "CartesianGoalController",
    "pose_from_position_quaternion",
    "nearest_solution",
]


def nearest_solution(solutions: list[FloatArray], q: FloatArray) -> FloatArray:
    """The IK solution with the smallest Euclidean joint distance to ``q``."""
    return min(solutions, key=lambda s: float(np.sum((s - q) ** 2)))


@dataclass(frozen=True)
class CartesianGoalParams(JointTrajectoryParams):
    """Parameters of ``cartesian_goal`` (plus :class:`JointTrajectoryParams`).

    Attributes:
        d7_m: Tool offset d7 [m] used by the IK (thesis 0.06; libbarrett 0.0609).
    """

    d7_m: float = 0.06


class CartesianGoalController(JointTrajectoryController):
    """IK of a :class:`CartesianTarget`, then ``joint_trajectory`` to the nearest solution.

    Status: as ``joint_trajectory``.
    """

    type_name = "cartesian_goal"
    description = (
        "WAM tool pose goal (shoulder frame): analytic IK + joint trajectory + computed torque"
    )
    reference_type: ClassVar[type | None] = CartesianTarget
    params_type: ClassVar[type] = CartesianGoalParams

    def __init__(self, name: str, model: ArmDynamics | None = None) -> None:
        super().__init__(name, model)

    def on_configure(self, params: CartesianGoalParams) -> None:  # type: ignore[override]
        """Configure as the joint trajectory controller; only the seven WAM joints are accepted."""
        if len(self.joints) != 7:
            raise ControllerError(
                "cartesian_goal needs the seven WAM joints",
                hint="leave 'joints' at its default",
                key="joints",
            )
        super().on_configure(params)

    def accept_reference(  # type: ignore[override]
        self, reference: CartesianTarget, t_s: float, state: JointStateView
    ) -> None:
        """Solve the tool pose goal by the analytic IK and plan a joint trajectory to it."""
        from mobman.models import wam_ik

        q, _, _ = self.select(state)
        target = pose_from_position_quaternion(reference.position_m, reference.quaternion_xyzw)
        d7 = self.params.d7_m
        phi = reference.arm_angle_rad
        if phi is None:
            phi = wam_ik.arm_angle(q, d7=d7)
        solutions = wam_ik.inverse_kinematics(target, phi=phi, d7=d7)
        q1 = nearest_solution(solutions, q)
        self.start_trajectory(t_s, state, q1, minimum_duration_s=reference.duration_s)


register_controller_type(CartesianGoalController.type_name, CartesianGoalController)
