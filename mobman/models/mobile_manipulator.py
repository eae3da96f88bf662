"""Kinematics of the Twil + WAM mobile manipulator (thesis §2.5, eqs. 190-192).

Beyond the thesis, the whole-body end-effector Jacobian with respect to (v, omega, q_dot_1..7).

Frames: world {0}; chassis = ``twil_base_link`` ({Xc, Yc}, centre of the wheel axle; placed at
the axle height ``chassis_height_m`` above the floor, where (191) puts z = 0 — the constant
height only shifts z); base = the WAM mounting corner ``wam_mount`` (chassis_T_base, eq. 190);
garra = the WAM tool, DH frame 7 (base_T_garra = T_SHOULDER_IN_MOUNT · 0T_7, eqs. 130-131).

Pure numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
from numpy.typing import NDArray

from mobman.errors import ModelError
from mobman.models import wam
from mobman.models.twil import ROOT_LINK, _link_poses, _read_urdf
from mobman.models.urdf_kinematics import pose_from_position_quaternion

#: A vector argument: a sequence of floats or a float array.
Vector = Sequence[float] | NDArray[np.float64]

MOUNT_LINK = "wam_mount"


def chassis_in_world(x_m: float, y_m: float, theta_rad: float, z_m: float = 0.0) -> np.ndarray:
    """0T_chassi of eq. (191) (z = ``z_m`` instead of 0)."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array(
        [[c, -s, 0.0, x_m], [s, c, 0.0, y_m], [0.0, 0.0, 1.0, z_m], [0.0, 0.0, 0.0, 1.0]]
    )


def base_in_chassis(
    x_base_m: float, y_base_m: float, z_base_m: float, theta_base_rad: float = 0.0
) -> np.ndarray:
    """chassi_T_base of eq. (190)."""
    return chassis_in_world(x_base_m, y_base_m, theta_base_rad, z_base_m)


def mount_in_chassis_from_urdf(path: str | Path) -> np.ndarray:
    """chassi_T_base read from a URDF: pose of ``wam_mount`` in ``twil_base_link``."""
    _, _, joints = _read_urdf(path)
    poses, _ = _link_poses(joints, ROOT_LINK, {})
    if MOUNT_LINK not in poses:
        raise ModelError(
            f"URDF {path} has no link {MOUNT_LINK}", hint="use robots/twil.urdf or twil_wam.urdf"
        )
    return poses[MOUNT_LINK]


def _rotation_log(r: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (for small-angle finite differences and errors)."""
    cos = max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))
    angle = math.acos(cos)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-9:
        return 0.5 * w
    return angle / (2.0 * math.sin(angle)) * w


@dataclass(frozen=True)
class MobileManipulator:
    """The Twil + WAM kinematic chain.

    Attributes:
        mount_in_chassis: chassi_T_base (eq. 190), 4x4.
        chassis_height_m: Height of the chassis frame above the floor (the axle height).
        d7_m: WAM tool offset d7 (0.06 thesis, 0.0609 libbarrett).
    """

    mount_in_chassis: np.ndarray
    chassis_height_m: float = 0.0
    d7_m: float = wam.D7_THESIS_M

    @classmethod
    def from_urdf(cls, path: str | Path, d7_m: float = wam.D7_THESIS_M) -> MobileManipulator:
        """Mount transform from the URDF, chassis height = drive-wheel radius."""
        from mobman.models.twil import twil_parameters_from_urdf

        p = twil_parameters_from_urdf(path)
        return cls(mount_in_chassis_from_urdf(path), p.radius_m, d7_m)

    def tool_in_world(self, pose: Vector, q: Vector) -> np.ndarray:
        """0T_garra = 0T_chassi · chassi_T_base · base_T_garra (192).

        Args:
            pose: Base pose (x [m], y [m], theta [rad]) of the chassis frame in the world.
            q: WAM joint angles (7,) [rad].
        """
        t_c = chassis_in_world(
            float(pose[0]), float(pose[1]), float(pose[2]), self.chassis_height_m
        )
        return cast(
            "np.ndarray",
            t_c @ self.mount_in_chassis @ wam.forward_kinematics_in_mount(q, self.d7_m),
        )

    def tool_in_world_6dof(
        self, position_m: Sequence[float], orientation_xyzw: Sequence[float], q: Vector
    ) -> np.ndarray:
        """0T_garra with the chassis's 6-DOF pose instead of (191)'s level one (extension, #18).

        (192) with 0T_chassi from the chassis frame's measured position and orientation
        (``mobman.msgs.BaseState``): it keeps the height, pitch and roll that (191) drops.

        Args:
            position_m: Origin of the chassis frame (``twil_base_link``) in the world (3,) [m].
            orientation_xyzw: Its rotation to the world, unit quaternion (x, y, z, w).
            q: WAM joint angles (7,) [rad].
        """
        t_c = pose_from_position_quaternion(position_m, orientation_xyzw)
        return cast(
            "np.ndarray",
            t_c @ self.mount_in_chassis @ wam.forward_kinematics_in_mount(q, self.d7_m),
        )

    def jacobian(self, pose: Vector, q: Vector) -> np.ndarray:
        """Whole-body geometric Jacobian (6 x 9) of the tool.

        [linear velocity; angular velocity] in the world frame as a function of (v, omega,
        q_dot_1..7), with the base moving by the pose kinematic model (90).
        """
        theta = float(pose[2])
        t_c = chassis_in_world(float(pose[0]), float(pose[1]), theta, self.chassis_height_m)
        t_sh = t_c @ self.mount_in_chassis @ wam.T_SHOULDER_IN_MOUNT
        frames = wam.joint_frames(q, self.d7_m)
        world = np.einsum("ij,njk->nik", t_sh, frames)
        p_tool = world[-1][:3, 3]
        jac = np.zeros((6, 9))
        jac[:3, 0] = [math.cos(theta), math.sin(theta), 0.0]
        z = np.array([0.0, 0.0, 1.0])
        jac[:3, 1] = np.cross(z, p_tool - t_c[:3, 3])
        jac[3:, 1] = z
        for i in range(7):
            zi = world[i][:3, 2]
            jac[:3, 2 + i] = np.cross(zi, p_tool - world[i][:3, 3])
            jac[3:, 2 + i] = zi
        return jac

    def tool_velocity_fd(
        self,
        pose: Vector,
        q: Vector,
        u: Vector,
        q_dot: Vector,
        dt: float = 1e-6,
    ) -> np.ndarray:
        """Tool twist by central finite differences of :meth:`tool_in_world` along the exact base motion (for tests)."""
        from mobman.models.differential_drive import integrate_pose

        pose_0 = np.asarray(pose, dtype=float)
        q_0 = np.asarray(q, dtype=float)
        q_dot_0 = np.asarray(q_dot, dtype=float)
        a = self.tool_in_world(integrate_pose(pose_0, u[0], u[1], -dt), q_0 - dt * q_dot_0)
        b = self.tool_in_world(integrate_pose(pose_0, u[0], u[1], dt), q_0 + dt * q_dot_0)
        lin = (b[:3, 3] - a[:3, 3]) / (2 * dt)
        ang = _rotation_log(b[:3, :3] @ a[:3, :3].T) / (2 * dt)
        return np.concatenate([lin, ang])


__all__ = ["MobileManipulator", "chassis_in_world", "base_in_chassis", "mount_in_chassis_from_urdf"]
