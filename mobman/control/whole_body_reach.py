"""``whole_body_reach_base`` / ``whole_body_reach_arm``: an arm's tool to a world-frame point.

Base and arm move together on the whole-body Jacobian (extension, thesis chapter 6).

**The law** (:func:`reach_velocity`, resolved rate on the whole-body Jacobian). With the base
pose (x, y, θ) in the world, the arm's joints q and the tool position p(x, y, θ, q) of (192), the
task error is e = p* − p [m]. The tool's velocity is ṗ = J u (:meth:`MobileManipulator.jacobian`,
rows 1–3), u = (v, ω, q̇_1..n): the base enters only through the unicycle velocity (v, ω) of the
pose kinematic model (90), so the base's nonholonomic constraint holds by construction (the
commanded base motion never has a lateral component; the wheels get (v ± bω)/r). The law is

    ẋ_d = s(t) · v_max · tanh(K |e| / v_max) · e / |e|          (task velocity, saturated)
    u = J_λ⁺ ẋ_d + (I − J⁺ J) u_0,  J_λ⁺ = W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹

(weighted damped least squares; W = diag(w_v, w_ω, w_arm); J⁺ = J_0⁺ the undamped one, so the
null-space term leaves no steady-state error), u_0 = (0, 0, k_0 (q_nom − q)) pulls
the arm toward a nominal pose in the null space of the task, so that the base carries the long
motion and the arm stays away from its singularities and limits. u is then scaled by one factor
so that |v| ≤ v_max, |ω| ≤ ω_max, |q̇_i| ≤ q̇_max,i (its direction, hence ṗ's, kept). s(t) ramps
from 0 to 1 over ``ramp_s`` after each new point (no velocity step). With the tool ahead of the
axle the base alone is a look-ahead point of a unicycle, controllable in the plane; the arm
adds the height and the last millimetres.

**Two controllers, one law.** A controller host runs the controllers of one robot and publishes
their commands on ``<robot>/effort_command/<controller>`` (one robot per host), so no single
controller can claim both the wheels and the arm's joints. The law is therefore computed by two
controllers from the same state and the same parameters, each applying its half:

* ``whole_body_reach_base`` (robot ``twil``): the base pose from the wheel odometry (the host's
  integrator, as ``nonsmooth_backstepping``), q from the arm's joint states (auxiliary robot
  ``wam``); tracks (v, ω) of the law through the feedback linearization (195) with K5…K8 scheduled
  on the arm (:mod:`mobman.control.linearization`): the reference velocity u_r moves toward (v, ω)
  with bounded acceleration (``max_linear_acceleration_m_s2``, ``max_angular_acceleration_rad_s2``)
  and a = u̇_r + k_u (u_r − u).
* ``whole_body_reach_arm`` (robot ``wam``): q measured, the base pose from its own odometry of the
  Twil's wheel angles (auxiliary robot ``twil``); integrates q̇ of the law into a reference
  q_r (clamped to the joint limits) and tracks (q_r, q̇, 0) with computed torque (257).

Each sees the other robot's state of the previous tick (the host's auxiliary states), so the two
evaluations differ by one tick of motion (1 ms), and the loop closes on the measured state: q_r
keeps integrating until the error on the measured state is zero (integral action on e).

**Which robot.** Without a robot file, or on the thesis's Twil + WAM (a robot file whose base has
the Twil's wheels and whose arm the seven WAM joints, as ``twil_wam``), the halves are the
thesis's: robots ``twil`` and ``wam``, the kinematics (190)–(192) of
:class:`~mobman.models.mobile_manipulator.MobileManipulator` on ``urdf`` (``twil_wam.urdf``), the
WAM's position limits, K's scheduled on the arm. On any other robot file with one ``diff_drive``
group and one ``arm`` group, each half takes everything from its
:class:`~mobman.control.context.ControllerContext`: the base half commands the base group's wheels
and reads the arm group's joints (its auxiliary robot), the arm half commands the arm group's
joints and integrates an odometry of the base group's wheels (its auxiliary robot); the
kinematics are :class:`~mobman.models.mobile_arm_kinematics.MobileArmKinematics` of the robot file
(its URDF, the base pose that of the floor point below the axle centre), the position limits the
URDF's, the base's K's the URDF's at the robot file's rest pose (the schedule K(q_arm) needs the
Twil + WAM's whole-body model: ``gain_schedule`` is not applied there). Parameters left at the
WAM's defaults become the arm's: ``nominal_arm_rad`` the middle of each joint's range (the
classic joint-limit avoidance; a joint without limits: its initial position; a robot file's
``initial`` is often a tucked transport pose near the limits, the TIAGo's is), and
``max_joint_speed_rad_s`` half the URDF's velocity limits.

**Joint limits** (a robot file's arm). The thesis's law does not know the WAM's limits: its
nominal pose keeps the joints away from them, and q_r is clamped ``joint_limit_margin_rad``
inside. An arm whose start or nominal pose is near its limits (the TIAGo's tucked arm) drives
a joint onto q_r's clamp while the law still counts on its motion, and the base, given no share
of it, stops short (measured: 37 mm from the point, still). So on a robot file's arm the law
keeps every joint ``joint_limit_margin_rad`` inside its limits: a joint at such a bound (on the
measured q, the state both halves share) whose velocity points outward leaves the task (its
column of J, its weight and its pull zeroed) and u is solved again, until no joint is left
pushing outward; the base and the other joints make up its share. q_r is clamped half the
margin inside the limits, so that the tracking error cannot hold the measured q short of the
law's bound while q_r sits on its clamp. Without such a joint the law is the one above, to the
bit.

Frames: the point ``point_in_world_m`` is in the world; the odometry starts at the pose
``odom_in_world`` (x [m], y [m], θ [rad]) of the odom frame's origin in the world (where the
base was when its odometry started; (0, 0, 0) when the base starts at the world's origin).
The pose the controllers use is the odometry's, so the tool's error in the world is the
law's error plus the odometry's drift (measured in the ``reach`` scenario).

Pure numpy (and Pinocchio for the kinematics of a robot file).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from mobman.control.computed_torque import (
    WAM_JOINTS,
    ComputedTorqueController,
    ComputedTorqueParams,
    computed_torque,
)
from mobman.control.interface import FloatArray, JointStateView, register_controller_type
from mobman.control.linearization import (
    LinearizingController,
    TwilBaseParams,
    linearizing_torque,
    urdf_path,
)
from mobman.control.odometry import Odometry
from mobman.errors import ControllerError
from mobman.models.differential_drive import wheel_speeds_to_u
from mobman.models.twil import LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT

if TYPE_CHECKING:
    from mobman.control.context import ControllerContext
    from mobman.description import ArmGroup, DiffDriveGroup, RobotFile

__all__ = [
    "ReachLawParams",
    "ReachVelocity",
    "reach_velocity",
    "task_error",
    "tool_position_jacobian",
    "ReachBaseParams",
    "ReachArmParams",
    "WholeBodyReachBaseController",
    "WholeBodyReachArmController",
    "NOMINAL_ARM_RAD",
    "BASE_ROBOT",
    "ARM_ROBOT",
    "THESIS_URDF",
    "MobileArm",
    "mobile_arm",
]

BASE_ROBOT = "twil"
ARM_ROBOT = "wam"
#: The URDF of the thesis's kinematics when ``urdf`` is empty and there is no robot file's.
THESIS_URDF = "twil_wam.urdf"
#: The arm's nominal pose of the null-space term [rad] (``initial`` of the scenarios: the tool
#: 0.53 m ahead of the axle, 1.10 m high).
NOMINAL_ARM_RAD: tuple[float, ...] = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)
#: Regularization [m²] of the null-space projector's J W⁻¹ Jᵀ (numerical only).
_RANK_FLOOR = 1e-9
_WAM_VELOCITY_LIMITS_RAD_S = (1.57, 1.05, 2.09, 2.09, 4.19, 4.19, 1.05)
#: The default joint speed limits of the law (half the WAM's velocity limits) [rad/s].
_WAM_JOINT_SPEEDS_RAD_S: tuple[float, ...] = tuple(0.5 * v for v in _WAM_VELOCITY_LIMITS_RAD_S)


@dataclass(frozen=True)
class ReachLawParams:
    """Parameters of the whole-body law (both halves must be given the same ones).

    Attributes:
        point_in_world_m: The tool's goal (x, y, z) in the world [m]; ``None``: hold the tool
            where it is at activation.
        odom_in_world: Pose (x [m], y [m], θ [rad]) of the odom frame's origin in the world.
        task_gain_1_s: K [1/s] of the task velocity K e (below saturation).
        max_tool_speed_m_s: v_max of the task velocity [m/s].
        ramp_s: Time [s] over which the task velocity ramps in after a new point.
        damping_m: λ of the damped least squares [m].
        weight_linear: w_v, weight of v in W [(m/s)⁻²-ish; relative].
        weight_angular: w_ω, weight of ω in W.
        weight_arm: w_arm, weight of each arm joint in W (one number or one per joint).
        null_gain_1_s: k_0 [1/s] of the pull toward ``nominal_arm_rad`` in the null space.
        nominal_arm_rad: The arm's nominal pose [rad], one per joint (its length is the arm's
            number of joints n). Default the WAM's; on another arm of a robot file, the middle of
            each joint's range (its initial position if it has none).
        max_linear_speed_m_s: |v| limit [m/s].
        max_angular_speed_rad_s: |ω| limit [rad/s].
        max_joint_speed_rad_s: |q̇_i| limits [rad/s] (one number or n). Default half the WAM's
            velocity limits; on another arm of a robot file, half its URDF's.
        urdf: The thesis's mobile manipulator's URDF (``robots/`` name or path): the mount and
            the wheels; empty: ``twil_wam.urdf``. On another robot file the kinematics are the
            robot file's (module docstring).
        d7_m: The tool offset d7 [m] of the arm's forward kinematics.
        reached_tolerance_m: |e| [m] within which the tool counts as at the point.
        reached_speed_m_s: |ṗ| [m/s] (of the law) at most for it to count as settled.
        settle_time_s: How long [s, sim time] both must hold for ``goal_reached``.
        joint_limit_margin_rad: [rad] On the WAM, q_r stays this far inside the joint limits;
            on a robot file's arm the law stops each joint this far inside them and q_r stays
            half of it inside (module docstring, "Joint limits").
    """

    point_in_world_m: tuple[float, float, float] | None = None
    odom_in_world: tuple[float, float, float] = (0.0, 0.0, 0.0)
    task_gain_1_s: float = 1.0
    max_tool_speed_m_s: float = 0.25
    ramp_s: float = 1.0
    damping_m: float = 0.02
    weight_linear: float = 1.0
    weight_angular: float = 1.0
    weight_arm: float | tuple[float, ...] = 2.0
    null_gain_1_s: float = 1.0
    nominal_arm_rad: tuple[float, ...] = NOMINAL_ARM_RAD
    max_linear_speed_m_s: float = 0.3
    max_angular_speed_rad_s: float = 0.6
    max_joint_speed_rad_s: float | tuple[float, ...] = _WAM_JOINT_SPEEDS_RAD_S
    urdf: str = ""
    d7_m: float = 0.06
    reached_tolerance_m: float = 0.001
    reached_speed_m_s: float = 0.002
    settle_time_s: float = 0.25
    joint_limit_margin_rad: float = 0.05

    def check_law(self) -> None:
        """Validate the law's parameters.

        Raises:
            ValueError: A gain, speed or weight out of range.
        """
        positive = (
            "task_gain_1_s",
            "max_tool_speed_m_s",
            "weight_linear",
            "weight_angular",
            "max_linear_speed_m_s",
            "max_angular_speed_rad_s",
            "reached_tolerance_m",
            "reached_speed_m_s",
        )
        for key in positive:
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{key} must be a finite number > 0, got {value}")
        for key in (
            "ramp_s",
            "damping_m",
            "null_gain_1_s",
            "settle_time_s",
            "joint_limit_margin_rad",
        ):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{key} must be a finite number >= 0, got {value}")
        nominal = np.asarray(self.nominal_arm_rad, dtype=float)
        if nominal.ndim != 1 or not len(nominal) or not np.isfinite(nominal).all():
            raise ValueError("nominal_arm_rad needs one finite joint angle [rad] per arm joint")
        for key in ("weight_arm", "max_joint_speed_rad_s"):
            values = np.asarray(getattr(self, key), dtype=float)
            if values.ndim > 1 or not (np.isfinite(values).all() and np.all(values > 0.0)):
                raise ValueError(f"{key} must be > 0 (one number or one per joint)")
        points = (self.point_in_world_m or (0.0, 0.0, 0.0), self.odom_in_world)
        if not all(math.isfinite(v) for p in points for v in p):
            raise ValueError("point_in_world_m and odom_in_world must be finite")

    def check_arm(self, n: int) -> None:
        """Check the per-joint parameters against an arm of ``n`` joints.

        Raises:
            ControllerError: ``nominal_arm_rad`` does not have n angles, or ``weight_arm``,
                ``max_joint_speed_rad_s`` neither one number nor n.
        """
        if len(self.nominal_arm_rad) != n:
            raise ControllerError(
                f"nominal_arm_rad has {len(self.nominal_arm_rad)} angles for an arm of {n} joints",
                hint=f"give {n} joint angles [rad]",
                key="nominal_arm_rad",
            )
        for key in ("weight_arm", "max_joint_speed_rad_s"):
            size = np.asarray(getattr(self, key), dtype=float).size
            if size not in (1, n):
                raise ControllerError(
                    f"{key} has {size} values for an arm of {n} joints",
                    hint=f"give one number or {n}",
                    key=key,
                )

    def for_arm(
        self, nominal_arm_rad: tuple[float, ...], max_joint_speed_rad_s: tuple[float, ...]
    ) -> ReachLawParams:
        """These parameters with the WAM's defaults replaced by another arm's (module docstring)."""
        changes: dict[str, Any] = {}
        if tuple(self.nominal_arm_rad) == NOMINAL_ARM_RAD:
            changes["nominal_arm_rad"] = tuple(float(v) for v in nominal_arm_rad)
        if self.max_joint_speed_rad_s == _WAM_JOINT_SPEEDS_RAD_S:
            changes["max_joint_speed_rad_s"] = tuple(float(v) for v in max_joint_speed_rad_s)
        return dataclasses.replace(self, **changes) if changes else self


@dataclass(frozen=True)
class ReachVelocity:
    """One evaluation of the law.

    Attributes:
        u: (v [m/s], ω [rad/s], q̇_1..n [rad/s]) commanded, shape (2 + n,).
        error_in_world_m: e = p* − p in the world [m], shape (3,).
        tool_in_world_m: p, the tool position in the world [m], shape (3,).
        task_velocity_m_s: ẋ_d [m/s], shape (3,).
        scale: The factor the speed limits applied to u (1: none).
    """

    u: FloatArray
    error_in_world_m: FloatArray
    tool_in_world_m: FloatArray
    task_velocity_m_s: FloatArray
    scale: float


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (n, 3) arrays (cheaper than ``np.cross`` on this size)."""
    return np.stack(
        (
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ),
        axis=1,
    )


def tool_position_jacobian(
    kinematics: Any, pose_in_world: Any, q_arm_rad: Any
) -> tuple[FloatArray, FloatArray]:
    """The tool position and the linear rows of the whole-body Jacobian.

    p (3,) [m] of (192) and the rows 1-3 (3 x 9) of :meth:`MobileManipulator.jacobian` with
    respect to (v, ω, q̇_1..7), from one evaluation of the arm's DH frames; for kinematics with
    their own ``tool_position_jacobian`` (:class:`~mobman.models.mobile_arm_kinematics.
    MobileArmKinematics`: any arm on a differential drive), theirs, 3 x (2 + n).
    """
    own = getattr(kinematics, "tool_position_jacobian", None)
    if own is not None:
        return own(pose_in_world, q_arm_rad)  # type: ignore[no-any-return]
    from mobman.models import wam
    from mobman.models.mobile_manipulator import chassis_in_world

    x, y, theta = (float(v) for v in pose_in_world)
    t_c = chassis_in_world(x, y, theta, kinematics.chassis_height_m)
    t_sh = t_c @ kinematics.mount_in_chassis @ wam.T_SHOULDER_IN_MOUNT
    frames = wam.joint_frames(q_arm_rad, kinematics.d7_m)  # (8, 4, 4) in the shoulder frame
    rot, origin = t_sh[:3, :3], t_sh[:3, 3]
    axes = frames[:7, :3, 2] @ rot.T  # z_i in the world, (7, 3)
    origins = frames[:7, :3, 3] @ rot.T + origin
    tool = rot @ frames[7, :3, 3] + origin
    jac = np.empty((3, 9))
    jac[:, 0] = (math.cos(theta), math.sin(theta), 0.0)
    lever = tool - t_c[:3, 3]
    jac[:, 1] = (-lever[1], lever[0], 0.0)  # z × (p − p_chassis)
    jac[:, 2:] = _cross(axes, tool - origins).T
    return tool, jac


def task_error(
    kinematics: Any, pose_in_world: Any, q_arm_rad: Any, point_in_world_m: Any
) -> tuple[FloatArray, FloatArray]:
    """(e = p* − p, p) [m] of the tool of ``kinematics`` (``tool_in_world``) at a base pose."""
    p = kinematics.tool_in_world(pose_in_world, q_arm_rad)[:3, 3]
    return np.asarray(point_in_world_m, dtype=np.float64) - p, p


@functools.lru_cache(maxsize=64)
def _law_arrays(p: ReachLawParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(W⁻¹ diagonal (2 + n,), the speed limits (2 + n,), q_nom (n,)) of the parameters (cached).

    n = len(``nominal_arm_rad``), the arm's joints.
    """
    n = len(p.nominal_arm_rad)
    w_inv = 1.0 / np.concatenate(
        (
            [p.weight_linear, p.weight_angular],
            np.broadcast_to(np.asarray(p.weight_arm, dtype=np.float64), (n,)),
        )
    )
    limits = np.concatenate(
        (
            [p.max_linear_speed_m_s, p.max_angular_speed_rad_s],
            np.broadcast_to(np.asarray(p.max_joint_speed_rad_s, dtype=np.float64), (n,)),
        )
    )
    return w_inv, limits, np.asarray(p.nominal_arm_rad, dtype=np.float64)


def reach_velocity(
    kinematics: Any,
    pose_in_world: Any,
    q_arm_rad: Any,
    point_in_world_m: Any,
    p: ReachLawParams,
    ramp: float = 1.0,
    joint_bounds: tuple[FloatArray, FloatArray] | None = None,
) -> ReachVelocity:
    """The law of the module docstring at one state.

    Args:
        kinematics: A :class:`mobman.models.mobile_manipulator.MobileManipulator` (eqs. 190–192)
            or a :class:`mobman.models.mobile_arm_kinematics.MobileArmKinematics`.
        pose_in_world: Base pose (x [m], y [m], θ [rad]) in the world.
        q_arm_rad: Arm joint angles (n,) [rad].
        point_in_world_m: The goal p* (3,) [m].
        p: The law's parameters (n = len(``nominal_arm_rad``)).
        ramp: s(t) in [0, 1].
        joint_bounds: (lower, upper) (n,) [rad] the law keeps the joints within (module
            docstring, "Joint limits"); None: none (the thesis's law).

    Returns:
        The commanded u = (v, ω, q̇) (2 + n,) and the task's terms.
    """
    q = np.asarray(q_arm_rad, dtype=np.float64)
    tool, jac = tool_position_jacobian(kinematics, pose_in_world, q)
    e = np.asarray(point_in_world_m, dtype=np.float64) - tool
    dist = float(np.linalg.norm(e))
    vmax = p.max_tool_speed_m_s
    if dist > 0.0:
        xd = (ramp * vmax * math.tanh(p.task_gain_1_s * dist / vmax) / dist) * e
    else:
        xd = np.zeros(3)
    w_inv, limits, nominal = _law_arrays(p)
    u0 = np.zeros(2 + len(nominal))
    u0[2:] = p.null_gain_1_s * (nominal - q)
    u = _resolved_rate(jac, w_inv, xd, u0, p.damping_m)
    if joint_bounds is not None:
        # a joint at a bound whose velocity points outward leaves the task (its column, weight
        # and pull zeroed) and the rest is solved again: the base and the other joints make up
        lower, upper = joint_bounds
        free = np.ones(len(u), dtype=bool)
        for _ in range(len(nominal)):
            out = np.zeros(len(u), dtype=bool)
            out[2:] = ((q <= lower) & (u[2:] < 0.0)) | ((q >= upper) & (u[2:] > 0.0))
            if not out.any():
                break
            free &= ~out
            u = _resolved_rate(jac * free, w_inv * free, xd, u0 * free, p.damping_m)
    ratio = float(np.max(np.abs(u) / limits))
    scale = 1.0 / ratio if ratio > 1.0 else 1.0
    return ReachVelocity(u * scale, e, tool, xd, scale)


def _resolved_rate(
    jac: FloatArray, w_inv: FloatArray, xd: FloatArray, u0: FloatArray, damping_m: float
) -> FloatArray:
    """The resolved rate u = J_λ⁺ ẋ_d + (I − J⁺ J) u_0 of the module docstring (W⁻¹ = ``w_inv``)."""
    jw = jac * w_inv  # J W⁻¹
    gram = jw @ jac.T
    pinv = np.linalg.solve(gram + (damping_m**2) * np.eye(3), jw).T  # W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹
    # the null-space projector with the undamped J_W⁺ (J has full rank 3 while the tool is off
    # the axle's vertical: the base spans the plane, the arm the height), so that the secondary
    # task leaves no steady-state error; damped only near a rank loss
    exact = np.linalg.solve(gram + _RANK_FLOOR * np.eye(3), jw).T
    return pinv @ xd + u0 - exact @ (jac @ u0)


def _kinematics(p: ReachLawParams) -> tuple[Any, float, float]:
    """(MobileManipulator, wheel radius [m], half track [m]) of the law's URDF.

    Raises:
        ControllerError: The URDF is not the Twil with the WAM.
    """
    from mobman.errors import ModelError
    from mobman.models.mobile_manipulator import MobileManipulator
    from mobman.models.twil import twil_parameters_from_urdf

    path = urdf_path(p.urdf or THESIS_URDF)
    try:
        mm = MobileManipulator.from_urdf(path, p.d7_m)
        twil = twil_parameters_from_urdf(path)
    except (ModelError, OSError) as exc:
        raise ControllerError(
            f"cannot build the mobile manipulator from {path}: {exc}",
            hint="set 'urdf' to the Twil carrying the WAM (twil_wam.urdf)",
            key="urdf",
        ) from None
    return mm, float(twil.radius_m), float(twil.half_track_m)


#: |q̇| limit [rad/s] of the law for a joint whose URDF gives no velocity limit (half of it).
_UNKNOWN_VELOCITY_LIMIT_RAD_S = 2.0


@dataclass(frozen=True)
class MobileArm:
    """What both halves of the law work on (module docstring, "Which robot").

    Attributes:
        base_robot: The base's bus robot (the arm half's auxiliary robot).
        arm_robot: The arm's bus robot (the base half's auxiliary robot).
        wheels: The base's (right, left) wheel joints.
        arm_joints: The arm's joints, the order of q.
        kinematics: ``tool_in_world`` and the Jacobian: a MobileManipulator or a
            MobileArmKinematics.
        radius_m: r [m] of the odometry.
        half_track_m: b [m] of the odometry.
        lower_rad: The arm's lower position limits (n,) [rad].
        upper_rad: The arm's upper position limits (n,) [rad].
        law: The law's parameters for this arm (the WAM's defaults replaced, checked for n).
        robot: The robot file the kinematics come from (None: the thesis's).
        law_bounds: The joints' bounds of the law (``joint_bounds`` of :func:`reach_velocity`;
            None on the thesis's WAM).
        reference_bounds: The bounds of the arm half's q_r.
    """

    base_robot: str
    arm_robot: str
    wheels: tuple[str, str]
    arm_joints: tuple[str, ...]
    kinematics: Any
    radius_m: float
    half_track_m: float
    lower_rad: FloatArray
    upper_rad: FloatArray
    law: ReachLawParams
    robot: RobotFile | None = None
    law_bounds: tuple[FloatArray, FloatArray] | None = None
    reference_bounds: tuple[FloatArray, FloatArray] = (np.zeros(0), np.zeros(0))

    def with_law(self, p: ReachLawParams) -> MobileArm:
        """The same robot with the law's parameters ``p`` (resolved and checked)."""
        law = _law_for(p, self)
        m = law.joint_limit_margin_rad
        lo, hi = self.lower_rad, self.upper_rad
        if self.robot is None:
            return dataclasses.replace(self, law=law, reference_bounds=(lo + m, hi - m))
        return dataclasses.replace(
            self,
            law=law,
            law_bounds=(lo + m, hi - m),
            reference_bounds=(lo + 0.5 * m, hi - 0.5 * m),
        )


def robot_file_groups(
    context: ControllerContext,
) -> tuple[RobotFile, DiffDriveGroup, ArmGroup] | None:
    """The robot file and its base and arm groups when the law takes them from the context.

    A robot file with one ``diff_drive`` and one ``arm`` group that is not the thesis's Twil + WAM
    (the Twil's wheels and the seven WAM joints); else None (the thesis's defaults).
    """
    robot = context.robot
    if robot is None or len(robot.bases) != 1 or len(robot.arms) != 1:
        return None
    base, arm = robot.bases[0], robot.arms[0]
    if base.wheels == (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT) and arm.joints == WAM_JOINTS:
        return None
    return robot, base, arm


def _law_for(p: ReachLawParams, arm: MobileArm) -> ReachLawParams:
    if arm.robot is None:
        law = p
    else:
        urdf = arm.robot.urdf
        speeds = tuple(
            0.5 * (urdf.joint[j].velocity or _UNKNOWN_VELOCITY_LIMIT_RAD_S) for j in arm.arm_joints
        )
        initial = arm.robot.initial_pose(arm.arm_robot)
        nominal = tuple(
            0.5 * (lo + hi) if math.isfinite(lo) and math.isfinite(hi) else float(q0)
            for lo, hi, q0 in zip(arm.lower_rad, arm.upper_rad, initial, strict=True)
        )
        law = p.for_arm(nominal, speeds)
    law.check_arm(len(arm.arm_joints))
    return law


def mobile_arm(
    context: ControllerContext, p: ReachLawParams, previous: MobileArm | None = None
) -> MobileArm:
    """The robot of a half of the law (module docstring, "Which robot").

    Args:
        context: The controller's context.
        p: The law's parameters.
        previous: The last one of this controller: its kinematics are kept when the robot file
            is the same.

    Raises:
        ControllerError: The URDF does not give the kinematics, or a per-joint parameter does not
            fit the arm.
    """
    from mobman.errors import ModelError
    from mobman.models.wam import POSITION_LOWER_RAD, POSITION_UPPER_RAD

    groups = robot_file_groups(context)
    if groups is None:
        mm, r, b = _kinematics(p)
        thesis = MobileArm(
            BASE_ROBOT,
            ARM_ROBOT,
            (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT),
            WAM_JOINTS,
            mm,
            r,
            b,
            POSITION_LOWER_RAD,
            POSITION_UPPER_RAD,
            p,
        )
        return thesis.with_law(p)
    robot, base, arm = groups
    if previous is not None and previous.robot is robot:
        return previous.with_law(p)
    from mobman.models.mobile_arm_kinematics import MobileArmKinematics
    from mobman.models.twil import diff_drive_parameters_from_urdf

    try:
        dd = diff_drive_parameters_from_urdf(robot.urdf_path, base.wheels, robot.rest_positions())
        kinematics = MobileArmKinematics.from_robot_file(
            robot, base.name, arm.name, wheel_radius_m=dd.radius_m
        )
    except (ModelError, OSError) as exc:
        raise ControllerError(
            f"cannot build the kinematics of {arm.name} on {base.name} of robot {robot.name}: {exc}",
            hint="check the robot file's groups (mobman robot inspect FILE.urdf)",
        ) from None
    urdf = robot.urdf
    out = MobileArm(
        base.name,
        arm.name,
        base.wheels,
        arm.joints,
        kinematics,
        float(dd.radius_m),
        float(dd.half_track_m),
        np.array([urdf.joint[j].lower for j in arm.joints], dtype=np.float64),
        np.array([urdf.joint[j].upper for j in arm.joints], dtype=np.float64),
        p,
        robot,
    )
    return out.with_law(p)


def _odom_to_world(
    odom_in_world: Any, pose_in_odom: tuple[float, float, float]
) -> tuple[float, float, float]:
    """The base pose in the world from its pose in the odom frame."""
    ox, oy, oth = (float(v) for v in odom_in_world)
    x, y, th = pose_in_odom
    c, s = math.cos(oth), math.sin(oth)
    return ox + c * x - s * y, oy + s * x + c * y, oth + th


class _ReachGoal:
    """The point and the ramp, shared by both halves (sim time of the last new point)."""

    def __init__(self) -> None:
        self.point: FloatArray | None = None
        self.since_s: float | None = None
        self._param_point: tuple[float, ...] | None = None

    def from_params(self, p: ReachLawParams) -> None:
        """Take the parameters' point if it changed (the ramp restarts at the next update)."""
        if p.point_in_world_m is not None and tuple(p.point_in_world_m) != self._param_point:
            self._param_point = tuple(float(v) for v in p.point_in_world_m)
            self.point = np.array(self._param_point)
            self.since_s = None

    def hold(self, point: FloatArray) -> None:
        """Hold ``point`` (no ramp)."""
        self.point = np.array(point, dtype=np.float64)
        self.since_s = -math.inf

    def ramp(self, t_s: float, ramp_s: float) -> float:
        """s(t) of the module docstring."""
        if self.since_s is None:
            self.since_s = t_s
        if ramp_s <= 0.0:
            return 1.0
        return min(1.0, max(0.0, (t_s - self.since_s) / ramp_s))


# --------------------------------------------------------------------------- base half


@dataclass(frozen=True)
class ReachBaseParams(TwilBaseParams, ReachLawParams):
    """Parameters of ``whole_body_reach_base`` (plus :class:`ReachLawParams`, :class:`TwilBaseParams`).

    Attributes:
        velocity_gain_1_s: k_u [1/s] of the velocity tracking a = u̇_r + k_u (u_r − u).
        max_linear_acceleration_m_s2: |v̇_r| bound [m/s²] (the castor unloads at −1.04).
        max_angular_acceleration_rad_s2: |ω̇_r| bound [rad/s²].
        urdf: The base model's URDF (K's) and the thesis's kinematics; empty: the robot file's
            URDF on another robot (module docstring), ``twil_wam.urdf`` on the thesis's.
        gain_schedule: As :class:`TwilBaseParams`; on the Twil + WAM only (module docstring).
    """

    urdf: str = ""
    gain_schedule: bool = True
    velocity_gain_1_s: float = 10.0
    max_linear_acceleration_m_s2: float = 0.4
    max_angular_acceleration_rad_s2: float = 1.0

    def __post_init__(self) -> None:
        TwilBaseParams.__post_init__(self)
        self.check_law()
        for key in (
            "velocity_gain_1_s",
            "max_linear_acceleration_m_s2",
            "max_angular_acceleration_rad_s2",
        ):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{key} must be a finite number > 0, got {value}")


class WholeBodyReachBaseController(LinearizingController):
    """The base's half of the whole-body reach (module docstring): wheel torques for (v, ω).

    Its auxiliary robot is the arm (``wam``, or the robot file's arm group).

    Status: ``error_m`` (|e| [m]), ``error_x_m``, ``error_y_m``, ``error_z_m`` (e in the world),
    ``v_d``, ``omega_d`` (the law's), ``u1``, ``u2`` (measured v, ω), ``x_m``, ``y_m``,
    ``theta_rad`` (the pose in the world from the odometry), ``scale``, ``saturated``.
    """

    type_name = "whole_body_reach_base"
    description = "Base half of the whole-body reach: world point -> resolved rate (v, omega) -> wheel torques"
    reference_type = None
    params_type = ReachBaseParams

    def __init__(self, name: str, odometry: Odometry | None = None) -> None:
        super().__init__(name)
        self.odometry: Odometry = odometry if odometry is not None else Odometry(1.0, 1.0)
        self.kinematics: Any = None
        self.mobile: MobileArm | None = None
        self.goal = _ReachGoal()
        self.q_arm_rad: FloatArray | None = None
        self.u_ref = (0.0, 0.0)
        self.last: ReachVelocity | None = None
        self._arm_robot = ARM_ROBOT
        self._arm_joints: tuple[str, ...] = WAM_JOINTS

    @property
    def status_names(self) -> tuple[str, ...]:
        """The status values (class docstring)."""
        return (
            "error_m",
            "error_x_m",
            "error_y_m",
            "error_z_m",
            "v_d",
            "omega_d",
            "u1",
            "u2",
            "x_m",
            "y_m",
            "theta_rad",
            "scale",
            "saturated",
        )

    @property
    def auxiliary_robots(self) -> tuple[str, ...]:
        """The arm (``wam``, or the robot file's arm group): the law needs its joints."""
        return (self._arm_robot,)

    def accept_auxiliary_state(self, robot: str, state: JointStateView) -> None:
        """The arm's joint positions (and the scheduled K's, when due)."""
        super().accept_auxiliary_state(robot, state)
        if robot == self._arm_robot:
            where = {n: i for i, n in enumerate(state.names)}
            try:
                self.q_arm_rad = state.position[[where[j] for j in self._arm_joints]].copy()
            except KeyError:
                raise ControllerError(
                    f"the arm's joint state lacks a joint of {self._arm_joints}",
                    hint=f"robot {self._arm_robot}: {', '.join(self._arm_joints)}",
                ) from None

    def model_urdf(self, p: TwilBaseParams) -> str:
        """The base model's URDF.

        ``urdf``, else as ``linearizing``'s on another robot file (the host's robot description
        or the robot file's URDF), else ``twil_wam.urdf``.
        """
        if p.urdf or robot_file_groups(self.context) is not None:
            return super().model_urdf(p)
        return THESIS_URDF

    def _apply_schedule(self, p: TwilBaseParams) -> None:
        """The gain schedule on the Twil + WAM only (module docstring)."""
        if robot_file_groups(self.context) is not None:
            p = dataclasses.replace(p, gain_schedule=False)
        super()._apply_schedule(p)

    def on_configure(self, params: ReachBaseParams) -> None:  # type: ignore[override]
        """Share the host's odometry (the context's) if it has one, then configure."""
        if self.context.odometry is not None:
            self.odometry = self.context.odometry
        super().on_configure(params)  # type: ignore[arg-type]

    def _apply(self, p: ReachBaseParams) -> None:  # type: ignore[override]
        groups = robot_file_groups(self.context)
        if groups is not None and self.context.group != groups[1].name:
            raise ControllerError(
                f"whole_body_reach_base commands the base group {groups[1].name} of robot "
                f"{groups[0].name}, not {self.context.group}",
                hint=f"run it in the host of {groups[1].name}",
            )
        super()._apply(p)
        if groups is not None and self.joints != groups[1].wheels:
            raise ControllerError(
                f"whole_body_reach_base needs the wheels {groups[1].wheels} in order",
                hint="leave 'joints' at its default",
                key="joints",
            )
        self.mobile = mobile_arm(self.context, p, self.mobile)
        self.kinematics = self.mobile.kinematics
        self._arm_robot, self._arm_joints = self.mobile.arm_robot, self.mobile.arm_joints
        self.odometry.radius_m, self.odometry.half_track_m = self.radius_m, self.half_track_m
        self.goal.from_params(p)

    def on_activate(self, state: JointStateView) -> None:
        """Resync the odometry, the reference velocity from rest."""
        super().on_activate(state)
        q, _, _ = self.select(state)
        if self.odometry.started:
            self.odometry.resync(float(q[0]), float(q[1]))
        else:
            self.odometry.reset(float(q[0]), float(q[1]), stamp_s=state.stamp_ns * 1e-9)
        self.u_ref = (0.0, 0.0)
        if self.params.point_in_world_m is None:
            self.goal.point = None  # hold the tool where it is (taken at the first arm state)

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """(v, ω) of the law → bounded-acceleration u_r → a → τ of (195)."""
        p: ReachBaseParams = self.params
        q, qd, _ = self.select(state)
        qdr, qdl = float(qd[0]), float(qd[1])
        pose_odom = self.odometry.update(float(q[0]), float(q[1]), qdr, qdl, t_s)
        pose = _odom_to_world(p.odom_in_world, pose_odom)
        u1, u2 = wheel_speeds_to_u(qdr, qdl, self.radius_m, self.half_track_m)
        v_d = w_d = 0.0
        err = np.zeros(3)
        scale = 1.0
        if self.q_arm_rad is not None:
            if self.goal.point is None:
                self.goal.hold(self.kinematics.tool_in_world(pose, self.q_arm_rad)[:3, 3])
            law = reach_velocity(
                self.kinematics,
                pose,
                self.q_arm_rad,
                self.goal.point,
                self.mobile.law if self.mobile is not None else p,
                self.goal.ramp(t_s, p.ramp_s),
                self.mobile.law_bounds if self.mobile is not None else None,
            )
            self.last = law
            v_d, w_d = float(law.u[0]), float(law.u[1])
            err, scale = law.error_in_world_m, law.scale
            self.goal_monitor.update(
                t_s,
                float(np.linalg.norm(err)) <= p.reached_tolerance_m
                and float(np.linalg.norm(law.task_velocity_m_s)) <= p.reached_speed_m_s,
                p.settle_time_s,
            )
        step = max(dt_s, 0.0)
        dv = min(
            max(v_d - self.u_ref[0], -p.max_linear_acceleration_m_s2 * step),
            p.max_linear_acceleration_m_s2 * step,
        )
        dw = min(
            max(w_d - self.u_ref[1], -p.max_angular_acceleration_rad_s2 * step),
            p.max_angular_acceleration_rad_s2 * step,
        )
        vr, wr = self.u_ref[0] + dv, self.u_ref[1] + dw
        self.u_ref = (vr, wr)
        k = p.velocity_gain_1_s
        a1 = (dv / step if step > 0.0 else 0.0) + k * (vr - u1)
        a2 = (dw / step if step > 0.0 else 0.0) + k * (wr - u2)
        tr, tl = linearizing_torque(u1, u2, a1, a2, self.model)
        lr, ll = self._limits
        cr, cl = min(max(tr, -lr), lr), min(max(tl, -ll), ll)
        saturated = float((cr != tr) + (cl != tl))
        status = (
            float(np.linalg.norm(err)),
            float(err[0]),
            float(err[1]),
            float(err[2]),
            v_d,
            w_d,
            u1,
            u2,
            *pose,
            scale,
            saturated,
        )
        return np.array((cr, cl)), status


# --------------------------------------------------------------------------- arm half


@dataclass(frozen=True)
class ReachArmParams(ComputedTorqueParams, ReachLawParams):
    """Parameters of ``whole_body_reach_arm``.

    Plus :class:`ReachLawParams` and
    :class:`~mobman.control.computed_torque.ComputedTorqueParams` (the gains of (257)).

    """

    kp: float | tuple[float, ...] = 400.0
    kd: float | tuple[float, ...] = 40.0

    def __post_init__(self) -> None:
        ComputedTorqueParams.__post_init__(self)
        self.check_law()


class WholeBodyReachArmController(ComputedTorqueController):
    """The arm's half of the whole-body reach (module docstring): q̇ of the law → q_r → (257).

    Its auxiliary robot is the base (``twil``, or the robot file's base group).

    Status: as ``computed_torque`` (``error_<joint>`` = q_r − q …), then ``error_m`` (|e| [m]),
    ``error_x_m``, ``error_y_m``, ``error_z_m``, ``x_m``, ``y_m``, ``theta_rad`` (its odometry's
    pose in the world), ``scale``.
    """

    type_name = "whole_body_reach_arm"
    description = (
        "Arm half of the whole-body reach: world point -> resolved rate q_dot -> computed torque"
    )
    reference_type = None
    params_type = ReachArmParams

    def __init__(self, name: str, model: Any = None) -> None:
        super().__init__(name, model)
        self.kinematics: Any = None
        self.mobile: MobileArm | None = None
        self.odometry = Odometry(1.0, 1.0)
        self.goal = _ReachGoal()
        self.base_seen = False
        self.last: ReachVelocity | None = None
        self._lower = np.full(7, -math.inf)
        self._upper = np.full(7, math.inf)
        self._task_status = (0.0,) * 8
        self._base_robot = BASE_ROBOT
        self._wheels: tuple[str, str] = (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)

    @property
    def status_names(self) -> tuple[str, ...]:
        """The status values (class docstring)."""
        return super().status_names + (
            "error_m",
            "error_x_m",
            "error_y_m",
            "error_z_m",
            "x_m",
            "y_m",
            "theta_rad",
            "scale",
        )

    @property
    def auxiliary_robots(self) -> tuple[str, ...]:
        """The base (``twil``, or the robot file's base group): the law needs its pose."""
        return (self._base_robot,)

    def accept_auxiliary_state(self, robot: str, state: JointStateView) -> None:
        """Integrate the base's odometry from its wheel angles."""
        if robot != self._base_robot:
            return
        try:
            ir, il = state.names.index(self._wheels[0]), state.names.index(self._wheels[1])
        except ValueError:
            raise ControllerError(
                "the base's joint state lacks a wheel",
                hint=f"robot {self._base_robot}: the two drive wheels {self._wheels}",
            ) from None
        self.odometry.update(
            float(state.position[ir]),
            float(state.position[il]),
            float(state.velocity[ir]),
            float(state.velocity[il]),
            state.stamp_ns * 1e-9,
        )
        self.base_seen = True

    def _reach(self, p: ReachArmParams) -> None:
        groups = robot_file_groups(self.context)
        if groups is None and self.joints != WAM_JOINTS:
            raise ControllerError(
                "whole_body_reach_arm needs the seven WAM joints in order",
                hint="leave 'joints' at its default",
                key="joints",
            )
        if groups is not None and (
            self.context.group != groups[2].name or self.joints != groups[2].joints
        ):
            raise ControllerError(
                f"whole_body_reach_arm commands the joints of the arm group {groups[2].name} of "
                f"robot {groups[0].name}, in order",
                hint=f"run it in the host of {groups[2].name}, 'joints' at its default",
                key="joints",
            )
        self.mobile = mobile_arm(self.context, p, self.mobile)
        self.kinematics = self.mobile.kinematics
        self._base_robot, self._wheels = self.mobile.base_robot, self.mobile.wheels
        self.odometry.radius_m = self.mobile.radius_m
        self.odometry.half_track_m = self.mobile.half_track_m
        self._lower, self._upper = self.mobile.reference_bounds
        self.goal.from_params(p)

    def on_configure(self, params: ReachArmParams) -> None:
        """The arm model (computed torque) and the kinematics of the law."""
        super().on_configure(params)
        self._reach(params)

    def on_parameters(self, old: ReachArmParams, new: ReachArmParams) -> None:
        """New gains, payload or point."""
        super().on_parameters(old, new)
        self._reach(new)

    def on_activate(self, state: JointStateView) -> None:
        """Hold the activation pose (q_r = q) until the law moves it."""
        super().on_activate(state)
        if self.params.point_in_world_m is None:
            self.goal.point = None

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """q̇ of the law → q_r += q̇ dt → τ of (257)."""
        p: ReachArmParams = self.params
        q, qd = self.select_finite(state)
        qd_law = np.zeros(len(q))
        within = False
        if self.base_seen:
            pose = _odom_to_world(p.odom_in_world, self.odometry.pose)
            if self.goal.point is None:
                self.goal.hold(self.kinematics.tool_in_world(pose, q)[:3, 3])
            law = reach_velocity(
                self.kinematics,
                pose,
                q,
                self.goal.point,
                self.mobile.law if self.mobile is not None else p,
                self.goal.ramp(t_s, p.ramp_s),
                self.mobile.law_bounds if self.mobile is not None else None,
            )
            self.last = law
            qd_law = law.u[2:]
            err = law.error_in_world_m
            self._task_status = (
                float(np.linalg.norm(err)),
                float(err[0]),
                float(err[1]),
                float(err[2]),
                *pose,
                law.scale,
            )
            within = (
                self._task_status[0] <= p.reached_tolerance_m
                and float(np.linalg.norm(law.task_velocity_m_s)) <= p.reached_speed_m_s
            )
        self.goal_monitor.update(t_s, within, p.settle_time_s)
        step = max(dt_s, 0.0)
        # q_r integrates the law's q̇ (evaluated at the measured state): integral action on e
        self._q_r = np.clip(self._q_r + qd_law * step, self._lower, self._upper)
        self._qd_r = qd_law
        tau = computed_torque(
            self.model,
            q,
            qd,
            self._q_r,
            self._qd_r,
            self._qdd_r,
            self._kp,
            self._kd,
            self._inertia_floor,
        )
        out = np.clip(tau, -self._limits, self._limits)
        err_q = self._q_r - q
        status = tuple(err_q.tolist()) + (
            float(np.linalg.norm(err_q)),
            float(np.count_nonzero(out != tau)),
            float(np.max(np.abs(err_q))),
        )
        return out, status + self._task_status


register_controller_type(WholeBodyReachBaseController.type_name, WholeBodyReachBaseController)
register_controller_type(WholeBodyReachArmController.type_name, WholeBodyReachArmController)
