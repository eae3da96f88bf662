"""Whole-body kinematics of any arm on a differential-drive base: the tool in the world.

The generic counterpart of :class:`mobman.models.mobile_manipulator.MobileManipulator`
(eqs. 190–192 of the Twil + WAM), for a robot file with a ``diff_drive`` group and an ``arm``
group. Frames:

* world {0}, z up, the floor at z = 0;
* base {B}: the floor point below the centre of the drive wheels' axle, x forward (the heading),
  z up. Its planar pose (x [m], y [m], θ [rad]) in the world is what the base's odometry
  integrates and what the unicycle model (90) moves: the thesis's chassis frame of (191), at the
  floor instead of at the axle height;
* root {R}: the URDF's root link, rigid on the base. B_T_R is a translation: the root's axes are
  the base's (x forward, y along the axle, z up, as
  :func:`mobman.models.twil.diff_drive_parameters_from_urdf` requires) and the axle centre is
  the midpoint of the wheel joints' origins in the root, at the wheel radius r above the floor;
* tool: the arm group's tool frame. R_T_tool(q) and the arm's Jacobian come from
  :class:`mobman.models.arm_pinocchio.ArmPinocchioModel` on the robot's URDF (not the arm's
  ``model_urdf``: its root need not be the robot's), every joint outside the arm locked where the
  robot file holds or starts it.

Forward kinematics and the linear rows of the whole-body Jacobian with respect to
u = (v, ω, q̇_1..n), the base moving by the unicycle (90) (ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω)::

    0T_tool = 0T_B(x, y, θ) · B_T_R · R_T_tool(q)
    ṗ = v (cos θ, sin θ, 0) + ω ẑ × (p − p_B) + R_z(θ) · J_arm(q)[:3] · q̇

(J_arm the tool's LOCAL_WORLD_ALIGNED Jacobian in the root frame, p_B the base origin). On the
Twil + WAM (``twil_wam``: root ``twil_base_link`` at the axle centre, so B_T_R = (0, 0, r)) this
is (190)–(192) with the URDF's links instead of the WAM's DH table and d7: the tool frame
``wam_tool`` of ``twil_wam.urdf`` is DH frame 7 with d7 = 0.06 m, and the two agree to rounding
(tests/test_models_mobile_arm_kinematics.py); the thesis's controllers keep
:class:`MobileManipulator` there all the same.

Pure numpy and Pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError
from mobman.models.arm_pinocchio import ArmPinocchioModel

if TYPE_CHECKING:
    from mobman.description import RobotFile

__all__ = ["MobileArmKinematics", "axle_centre_in_root"]

_G = TypeVar("_G")


def axle_centre_in_root(
    urdf_path: str | Path,
    wheels: tuple[str, str],
    joint_positions: Mapping[str, float] | None = None,
) -> NDArray[np.float64]:
    """The midpoint of the two wheel joints' origins in the URDF's root frame (3,) [m].

    Args:
        urdf_path: The URDF.
        wheels: The (right, left) drive wheel joints.
        joint_positions: Positions of the other movable joints (0 when not given): only joints
            between the root and the wheels move them.

    Raises:
        ModelError: The URDF cannot be built or lacks a wheel joint.
    """
    try:
        model = pin.buildModelFromUrdf(str(urdf_path))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(
            f"cannot build a Pinocchio model of {urdf_path}: {exc}",
            hint="check the URDF (mobman robot inspect FILE.urdf)",
        ) from exc
    missing = [w for w in wheels if not model.existJointName(w)]
    if missing:
        raise ModelError(
            f"URDF {urdf_path} has no wheel joints {missing}",
            hint="name the base's wheels as the URDF does",
        )
    q = pin.neutral(model)
    for name, value in (joint_positions or {}).items():
        if not model.existJointName(name):
            continue
        j = model.joints[model.getJointId(name)]
        if j.nq == 2 and j.nv == 1:  # unbounded revolute: (cos, sin)
            q[j.idx_q], q[j.idx_q + 1] = math.cos(value), math.sin(value)
        elif j.nq == 1:
            q[j.idx_q] = value
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    right, left = (data.oMi[model.getJointId(w)].translation for w in wheels)
    return cast("NDArray[np.float64]", 0.5 * (np.asarray(right) + np.asarray(left)))


def _planar(x: float, y: float, theta: float) -> NDArray[np.float64]:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


class MobileArmKinematics:
    """An arm on a differential-drive base (module docstring).

    Args:
        arm: The arm's model on the robot's URDF (its root the robot's root link).
        root_in_base: B_T_R, the root link's pose in the base frame, 4×4.
    """

    def __init__(self, arm: ArmPinocchioModel, root_in_base: ArrayLike) -> None:
        t = np.array(root_in_base, dtype=np.float64)
        if t.shape != (4, 4) or not np.all(np.isfinite(t)):
            raise ModelError(
                "root_in_base must be a finite 4x4 transform", hint="B_T_R of the module docstring"
            )
        self.arm = arm
        self.root_in_base: NDArray[np.float64] = t
        self.joints: tuple[str, ...] = arm.joints
        self.n: int = arm.n

    @classmethod
    def from_robot_file(
        cls,
        robot: RobotFile,
        base: str | None = None,
        arm: str | None = None,
        *,
        wheel_radius_m: float | None = None,
    ) -> MobileArmKinematics:
        """The kinematics of an arm group on a base group of a robot file.

        Args:
            robot: The robot file.
            base: The ``diff_drive`` group (default: its only one).
            arm: The ``arm`` group (default: its only one).
            wheel_radius_m: r [m] (default: the URDF's, as the base's models read it).

        Raises:
            ModelError: No such groups, or the URDF does not give the model.
        """
        base_group = _one(robot, base, "diff_drive", robot.bases)
        arm_group = _one(robot, arm, "arm", robot.arms)
        locked = robot.locked_positions()
        model = ArmPinocchioModel(robot.urdf_path, arm_group.joints, arm_group.tool_frame, locked)
        if wheel_radius_m is None:
            from mobman.models.twil import diff_drive_parameters_from_urdf

            wheel_radius_m = diff_drive_parameters_from_urdf(
                robot.urdf_path, base_group.wheels, robot.rest_positions()
            ).radius_m
        axle = axle_centre_in_root(robot.urdf_path, base_group.wheels, locked)
        t = np.eye(4)
        t[:3, 3] = (-axle[0], -axle[1], float(wheel_radius_m) - axle[2])
        return cls(model, t)

    # ------------------------------------------------------------------ frames
    def base_in_world(self, pose: Sequence[float] | ArrayLike) -> NDArray[np.float64]:
        """0T_B of the base pose (x [m], y [m], θ [rad]), 4×4."""
        p = np.asarray(pose, dtype=np.float64)
        return _planar(float(p[0]), float(p[1]), float(p[2]))

    def root_in_world(self, pose: Sequence[float] | ArrayLike) -> NDArray[np.float64]:
        """0T_R = 0T_B · B_T_R at the base pose (x, y, θ), 4×4."""
        return self.base_in_world(pose) @ self.root_in_base

    def base_pose_of_root(
        self, root_pose: Sequence[float] | ArrayLike
    ) -> tuple[float, float, float]:
        """The base pose (x, y, θ) whose root link has the planar pose ``root_pose`` (x, y, θ).

        What converts a simulator's planar ground truth of the root link to the odometry's point.
        """
        r = np.asarray(root_pose, dtype=np.float64)
        t = _planar(float(r[0]), float(r[1]), float(r[2])) @ np.linalg.inv(self.root_in_base)
        return float(t[0, 3]), float(t[1, 3]), float(math.atan2(t[1, 0], t[0, 0]))

    def tool_in_world(
        self, pose: Sequence[float] | ArrayLike, q: Sequence[float] | ArrayLike
    ) -> NDArray[np.float64]:
        """0T_tool = 0T_B · B_T_R · R_T_tool(q), 4×4.

        Args:
            pose: The base pose (x [m], y [m], θ [rad]) in the world.
            q: The arm's joint positions (n,), the group's order.
        """
        return self.root_in_world(pose) @ self.arm.tool_pose_in_root(q)

    def tool_in_world_6dof(
        self,
        root_position_m: Sequence[float],
        root_orientation_xyzw: Sequence[float],
        q: Sequence[float] | ArrayLike,
    ) -> NDArray[np.float64]:
        """0T_tool from the root link's 6-DOF pose (a simulator's ground truth), 4×4.

        Keeps the height, pitch and roll that the planar base pose drops.

        Args:
            root_position_m: The root link frame's origin in the world (3,) [m].
            root_orientation_xyzw: Its orientation, unit quaternion (x, y, z, w).
            q: The arm's joint positions (n,).
        """
        from mobman.models.urdf_kinematics import pose_from_position_quaternion

        root = pose_from_position_quaternion(root_position_m, root_orientation_xyzw)
        return root @ self.arm.tool_pose_in_root(q)

    # ------------------------------------------------------------------ velocities
    def tool_position_jacobian(
        self, pose: Sequence[float] | ArrayLike, q: Sequence[float] | ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The tool position p (3,) [m] and the linear rows (3 × (2 + n)) of the Jacobian.

        Columns: v, ω, then the arm's joints (module docstring).
        """
        pz = np.asarray(pose, dtype=np.float64)
        x, y, theta = float(pz[0]), float(pz[1]), float(pz[2])
        t_root = _planar(x, y, theta) @ self.root_in_base
        tool = t_root[:3, :3] @ self.arm.tool_pose_in_root(q)[:3, 3] + t_root[:3, 3]
        jac = np.empty((3, 2 + self.n))
        jac[:, 0] = (math.cos(theta), math.sin(theta), 0.0)
        jac[:, 1] = (-(tool[1] - y), tool[0] - x, 0.0)  # ẑ × (p − p_B)
        jac[:, 2:] = t_root[:3, :3] @ self.arm.tool_jacobian(q)[:3]
        return tool, jac


def _one(robot: RobotFile, name: str | None, kind: str, groups: Sequence[_G]) -> _G:
    """The group ``name`` of ``kind`` (its only one when None)."""
    if name is None:
        if len(groups) != 1:
            raise ModelError(
                f"robot {robot.name} has {len(groups)} {kind} groups",
                hint=f"name the {kind} group",
            )
        return groups[0]
    for g in groups:
        if getattr(g, "name", None) == name:
            return g
    raise ModelError(f"robot {robot.name} has no {kind} group {name!r}", hint="check its groups")
