"""``cartesian_goal``: moves an arm's tool to a :class:`CartesianTarget`, then holds it there.

On each target: the pose → inverse kinematics → ``joint_trajectory`` to the solution (lasting at
least ``duration_s``). An unreachable target is rejected (counted, reason in
``last_reference_error``) and the arm keeps doing what it did. Which inverse kinematics, and the
frame of the target:

- **The thesis's WAM** (no robot file arm, or one whose joints are the seven WAM joints modelled
  from the packaged ``robots/wam.urdf``, as in ``wam`` and ``twil_wam``): the target is the pose of
  DH frame 7 in the shoulder frame (DH frame 0); the analytic IK
  (:func:`mobman.models.wam_ik.inverse_kinematics`, thesis §2.3.3) at the requested arm angle φ (or
  the current one, :func:`mobman.models.wam_ik.arm_angle`), then the solution nearest the current
  joint angles.
- **Any other arm group of a robot file**: the target is the pose of the group's ``tool_frame``
  in the root frame of the URDF its model is built from (the arm's
  :class:`~mobman.models.arm_pinocchio.ArmPinocchioModel`, the other joints locked where the
  robot file holds them): the world for a fixed-base arm (UR5, Panda, kuka_iiwa), the root link of
  a mobile manipulator (the TIAGo's ``base_footprint``), i.e. relative to the base wherever it
  is. The numerical IK :func:`mobman.models.arm_ik.solve_ik` (damped least squares from the
  current joint angles, restarts from seeded random ones) within the URDF's joint limits, to
  1e-6 m and 1e-5 rad; the solution nearest the current joint angles. ``arm_angle_rad`` (the
  WAM's φ) is refused there: the solution nearest the current joint angles keeps the arm's
  redundancy where it is. The IK runs in the update that takes the target: about a millisecond
  for a target near the current pose, up to about 0.1 s when restarts run (an unreachable
  target runs them all; :mod:`mobman.models.arm_ik` gives the figures).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from mobman.control.computed_torque import WAM_JOINTS, ArmDynamics, make_arm_model
from mobman.control.interface import FloatArray, JointStateView, register_controller_type
from mobman.control.joint_trajectory import JointTrajectoryController, JointTrajectoryParams
from mobman.errors import ControllerError, ModelError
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
        d7_m: Tool offset d7 [m] used by the WAM's analytic IK (thesis 0.06; libbarrett 0.0609).
    """

    d7_m: float = 0.06


class CartesianGoalController(JointTrajectoryController):
    """IK of a :class:`CartesianTarget`, then ``joint_trajectory`` to the nearest solution.

    The IK and the target's frame: the module docstring. Status: as ``joint_trajectory``.
    """

    type_name = "cartesian_goal"
    description = (
        "tool pose goal: IK (the WAM's analytic one in its shoulder frame, else numerical in the"
        " URDF root frame) + joint trajectory + computed torque"
    )
    reference_type: ClassVar[type | None] = CartesianTarget
    params_type: ClassVar[type] = CartesianGoalParams

    def __init__(self, name: str, model: ArmDynamics | None = None) -> None:
        super().__init__(name, model)
        self._ik_model: Any = None
        self._ik_limits: Any = None

    def _thesis_wam(self) -> bool:
        """Whether the WAM's analytic IK applies (module docstring)."""
        arm = self.context.arm()
        robot = self.context.robot
        if arm is None or robot is None:
            return True
        if self.joints != WAM_JOINTS or arm.joints != WAM_JOINTS:
            return False
        from mobman.resources import robots_dir

        return robot.model_urdf(arm.name).resolve() == (Path(robots_dir()) / "wam.urdf").resolve()

    def on_configure(self, params: CartesianGoalParams) -> None:  # type: ignore[override]
        """Configure as the joint trajectory controller, and the IK of the arm.

        Raises:
            ControllerError: Without a robot file arm, joints other than seven (the WAM's); the
                arm's kinematic model cannot be built.
        """
        self._ik_model = self._ik_limits = None
        if self._thesis_wam():
            if len(self.joints) != 7:
                raise ControllerError(
                    "cartesian_goal needs the seven WAM joints",
                    hint="leave 'joints' at its default",
                    key="joints",
                )
            super().on_configure(params)
            return
        super().on_configure(params)
        from mobman.models.arm_ik import JointLimits
        from mobman.models.arm_pinocchio import ArmPinocchioModel

        model = self._base_model
        if not isinstance(model, ArmPinocchioModel):
            model = make_arm_model("pinocchio", self.context, self.joints)
        try:
            self._ik_limits = JointLimits.of_model(model)
        except ModelError as exc:
            raise ControllerError(
                f"no kinematic model of the arm for the IK: {exc}",
                hint="check the robot file's arm group (mobman robot inspect FILE.urdf)",
                key="model",
            ) from None
        self._ik_model = model

    def on_cleanup(self) -> None:
        """Drop the models built at configure."""
        super().on_cleanup()
        self._ik_model = self._ik_limits = None

    def accept_reference(  # type: ignore[override]
        self, reference: CartesianTarget, t_s: float, state: JointStateView
    ) -> None:
        """Solve the tool pose goal by the arm's IK and plan a joint trajectory to it.

        Raises:
            UnreachableError: No joint angles within the limits reach the target.
            ControllerError: ``arm_angle_rad`` given to the numerical IK; no trajectory exists.
        """
        q, _, _ = self.select(state)
        target = pose_from_position_quaternion(reference.position_m, reference.quaternion_xyzw)
        if self._ik_model is not None:
            q1 = self._numerical_ik(reference, target, q)
        else:
            from mobman.models import wam_ik

            d7 = self.params.d7_m
            phi = reference.arm_angle_rad
            if phi is None:
                phi = wam_ik.arm_angle(q, d7=d7)
            solutions = wam_ik.inverse_kinematics(target, phi=phi, d7=d7)
            q1 = nearest_solution(solutions, q)
        self.start_trajectory(t_s, state, q1, minimum_duration_s=reference.duration_s)

    def _numerical_ik(
        self, reference: CartesianTarget, target: FloatArray, q: FloatArray
    ) -> FloatArray:
        from mobman.models.arm_ik import solve_ik

        if reference.arm_angle_rad is not None:
            raise ControllerError(
                "arm_angle_rad is the WAM's analytic IK's arm angle; this arm's IK takes the "
                "solution nearest the current joint angles",
                hint="omit arm_angle_rad",
            )
        return solve_ik(self._ik_model, target, q, self._ik_limits).q


register_controller_type(CartesianGoalController.type_name, CartesianGoalController)
