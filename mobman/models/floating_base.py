"""The WAM's inverse dynamics on a base that moves in all six directions (extension, #18).

On ``twil_wam`` the arm is mounted on a chassis that stands on two wheels and a castor. When the
arm swings, the chassis does not only drive and turn (the planar motion of
:mod:`mobman.models.whole_body_dynamics`): it also pitches and rolls on its contacts and its
height changes. A fixed-base model of the arm (``robots/wam.urdf``) does not see any of that.
Measured on a 4 kg payload identification (#18): the fixed-base model's joint-torque residual
with the true payload was 0.3 to 0.9 N·m rms on joints 1 to 3, and it biased the payload's centre
of mass by 0.43-0.47 mm on line (0.69 mm in a batch fit of one recorded excitation). The planar
whole-body model did not remove it (0.3 to 0.9 N·m as well, 0.66 mm).

Model. Pinocchio builds ``robots/twil_wam.urdf`` on a free-flyer root joint at ``twil_base_link``
(the axle centre; PyBullet's base link). The wheels and the castor are locked. They are not in
the arm's subtree, so with the chassis's motion given they do not change the arm's joint torques.
With the chassis's measured motion (pose, twist and acceleration; :class:`mobman.msgs.BaseState`)
the arm rows of the recursive Newton-Euler algorithm give the arm's joint torques exactly,
whatever the contact forces on the chassis:

    τ_arm = RNEA(q, ν, ν̇)[arm rows],  q = (p, quat, q_arm),  ν = (v_b, ω_b, q̇_arm)

with ν the free flyer's body-frame twist (Pinocchio's convention). From world-frame velocities
v_w (of the frame's origin) and ω_w, and the rotation R of the chassis to the world:

    v_b = Rᵀ v_w,   ω_b = Rᵀ ω_w,   a_lin = Rᵀ v̇_w − ω_b × v_b,   a_ang = Rᵀ ω̇_w

(Pinocchio's spatial acceleration in body coordinates: the classical acceleration of the origin is
a_lin + ω_b × v_b). The joint-torque regressor's arm rows, and among its columns the 10 of joint
7's body, give the payload's regressor on the moving base (:mod:`mobman.ident.payload`).

Pure numpy + Pinocchio; no simulator.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mobman.models.twil import ARM_JOINTS
from mobman.models.urdf_kinematics import pose_from_position_quaternion
from mobman.models.whole_body_dynamics import WHOLE_BODY_URDF_PATH, load_on_root_joint

__all__ = ["FloatingBaseArm", "base_twist", "base_acceleration"]

FloatArray = NDArray[np.float64]
#: Parameters per body in Pinocchio's joint-torque regressor (m, m·c, I).
_PARAMS_PER_BODY = 10


def _rotation(orientation_xyzw: Sequence[float]) -> FloatArray:
    return pose_from_position_quaternion((0.0, 0.0, 0.0), orientation_xyzw)[:3, :3]


def base_twist(
    orientation_xyzw: Sequence[float],
    linear_velocity_world_m_s: ArrayLike,
    angular_velocity_world_rad_s: ArrayLike,
) -> FloatArray:
    """The free flyer's body-frame twist (v_b [m/s], ω_b [rad/s]) (6,) (module docstring).

    Args:
        orientation_xyzw: Rotation of the chassis frame to the world (x, y, z, w).
        linear_velocity_world_m_s: Velocity of the frame's origin in world axes (3,).
        angular_velocity_world_rad_s: Angular velocity in world axes (3,).
    """
    rt = _rotation(orientation_xyzw).T
    return np.concatenate(
        [
            rt @ np.asarray(linear_velocity_world_m_s, dtype=float),
            rt @ np.asarray(angular_velocity_world_rad_s, dtype=float),
        ]
    )


def base_acceleration(
    orientation_xyzw: Sequence[float],
    linear_velocity_world_m_s: ArrayLike,
    angular_velocity_world_rad_s: ArrayLike,
    linear_acceleration_world_m_s2: ArrayLike,
    angular_acceleration_world_rad_s2: ArrayLike,
) -> FloatArray:
    """The free flyer's body-frame acceleration (a_lin [m/s²], a_ang [rad/s²]) (6,).

    a_lin = Rᵀ v̇_w − ω_b × v_b and a_ang = Rᵀ ω̇_w (module docstring), from the world-frame
    velocities and their time derivatives at the same instant.
    """
    rt = _rotation(orientation_xyzw).T
    v_b = rt @ np.asarray(linear_velocity_world_m_s, dtype=float)
    w_b = rt @ np.asarray(angular_velocity_world_rad_s, dtype=float)
    return np.concatenate(
        [
            rt @ np.asarray(linear_acceleration_world_m_s2, dtype=float) - np.cross(w_b, v_b),
            rt @ np.asarray(angular_acceleration_world_rad_s2, dtype=float),
        ]
    )


class FloatingBaseArm:
    """The WAM's joint torques on a chassis with a given 6-DOF motion (module docstring).

    Args:
        urdf_path: ``robots/twil_wam.urdf`` (default) or another URDF whose root link carries the
            arm joints ``wam_joint_1..7`` (every other joint is locked at 0).

    Raises:
        ModelError: The URDF cannot be loaded or lacks an arm joint.
    """

    def __init__(self, urdf_path: str | Path = WHOLE_BODY_URDF_PATH) -> None:
        full = load_on_root_joint(urdf_path, pin.JointModelFreeFlyer(), (), "floating-base")
        keep = {"universe", "root_joint", *ARM_JOINTS}
        locked = [full.getJointId(name) for name in full.names if name not in keep]
        model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        joints = [model.joints[model.getJointId(name)] for name in ARM_JOINTS]
        #: Indices of the arm joints in q and in ν.
        self.arm_q = np.array([j.idx_q for j in joints])
        self.arm_v = np.array([j.idx_v for j in joints])
        tool = model.getJointId(ARM_JOINTS[-1])
        #: Joint 7's 10 columns of the joint-torque regressor.
        self.tool_columns = slice(_PARAMS_PER_BODY * (tool - 1), _PARAMS_PER_BODY * tool)
        #: π: every body's 10 inertial parameters, in the regressor's column order.
        self._parameters = np.concatenate(
            [model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)]
        )
        self._q = pin.neutral(model)
        self._nu = np.zeros(model.nv)
        self._a = np.zeros(model.nv)

    def _fill(
        self,
        position_m: Sequence[float],
        orientation_xyzw: Sequence[float],
        q_arm: ArrayLike,
        twist: ArrayLike,
        qd_arm: ArrayLike,
        acceleration: ArrayLike,
        qdd_arm: ArrayLike,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        q, nu, a = self._q, self._nu, self._a
        q[:3] = position_m
        x, y, z, w = (float(v) for v in orientation_xyzw)
        norm = float(np.sqrt(x * x + y * y + z * z + w * w))
        q[3:7] = (x / norm, y / norm, z / norm, w / norm)  # Pinocchio's free flyer: (x, y, z, w)
        q[self.arm_q] = q_arm
        nu[:6] = twist
        nu[self.arm_v] = qd_arm
        a[:6] = acceleration
        a[self.arm_v] = qdd_arm
        return q, nu, a

    def arm_torques(
        self,
        position_m: Sequence[float],
        orientation_xyzw: Sequence[float],
        q_arm: ArrayLike,
        twist: ArrayLike,
        qd_arm: ArrayLike,
        acceleration: ArrayLike,
        qdd_arm: ArrayLike,
    ) -> FloatArray:
        """The arm's joint torques [N·m] (7,) for the chassis's and the arm's motion.

        Args:
            position_m: The chassis frame's origin in the world (3,) [m].
            orientation_xyzw: Its rotation to the world (x, y, z, w).
            q_arm: Arm angles [rad] (7,).
            twist: The chassis's body-frame twist (6,) (:func:`base_twist`).
            qd_arm: Arm rates [rad/s] (7,).
            acceleration: The chassis's body-frame acceleration (6,) (:func:`base_acceleration`).
            qdd_arm: Arm accelerations [rad/s²] (7,).
        """
        q, nu, a = self._fill(
            position_m, orientation_xyzw, q_arm, twist, qd_arm, acceleration, qdd_arm
        )
        return cast("FloatArray", pin.rnea(self.model, self.data, q, nu, a)[self.arm_v].copy())

    def arm_rows(
        self,
        position_m: Sequence[float],
        orientation_xyzw: Sequence[float],
        q_arm: ArrayLike,
        twist: ArrayLike,
        qd_arm: ArrayLike,
        acceleration: ArrayLike,
        qdd_arm: ArrayLike,
    ) -> tuple[FloatArray, FloatArray]:
        """(τ_arm (7,) [N·m], Y_7 (7, 10)) from one joint-torque regressor, arguments as :meth:`arm_torques`.

        Y is Pinocchio's joint-torque regressor (τ = Y π, π the bodies' inertial parameters): its
        arm rows times the model's π are :meth:`arm_torques`, and among them joint 7's 10 columns
        are Y_7: τ_arm changes by Y_7 θ when joint 7's body gains the inertial parameters θ
        (Pinocchio's order m, m·c, I about joint 7's origin).
        """
        q, nu, a = self._fill(
            position_m, orientation_xyzw, q_arm, twist, qd_arm, acceleration, qdd_arm
        )
        y = pin.computeJointTorqueRegressor(self.model, self.data, q, nu, a)[self.arm_v]
        return y @ self._parameters, y[:, self.tool_columns].copy()
