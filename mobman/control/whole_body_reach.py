"""``whole_body_reach_base`` / ``whole_body_reach_arm``: the WAM's tool to a world-frame point.

Base and arm move together on the whole-body Jacobian (extension, thesis chapter 6).

**The law** (:func:`reach_velocity`, resolved rate on the whole-body Jacobian). With the base
pose (x, y, θ) in the world, the arm's joints q and the tool position p(x, y, θ, q) of (192), the
task error is e = p* − p [m]. The tool's velocity is ṗ = J u (:meth:`MobileManipulator.jacobian`,
rows 1–3), u = (v, ω, q̇_1..7): the base enters only through the unicycle velocity (v, ω) of the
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

Frames: the point ``point_in_world_m`` is in the world; the odometry starts at the pose
``odom_in_world`` (x [m], y [m], θ [rad]) of the odom frame's origin in the world (where the
base was when its odometry started; (0, 0, 0) when the base starts at the world's origin).
The pose the controllers use is the odometry's, so the tool's error in the world is the
law's error plus the odometry's drift (measured in the ``reach`` scenario).

Pure numpy.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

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
]

BASE_ROBOT = "twil"
ARM_ROBOT = "wam"
#: The arm's nominal pose of the null-space term [rad] (``initial`` of the scenarios: the tool
#: 0.53 m ahead of the axle, 1.10 m high).
NOMINAL_ARM_RAD: tuple[float, ...] = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)
#: Regularization [m²] of the null-space projector's J W⁻¹ Jᵀ (numerical only).
_RANK_FLOOR = 1e-9
_WAM_VELOCITY_LIMITS_RAD_S = (1.57, 1.05, 2.09, 2.09, 4.19, 4.19, 1.05)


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
        weight_arm: w_arm, weight of each arm joint in W (one number or seven).
        null_gain_1_s: k_0 [1/s] of the pull toward ``nominal_arm_rad`` in the null space.
        nominal_arm_rad: The arm's nominal pose (7) [rad].
        max_linear_speed_m_s: |v| limit [m/s].
        max_angular_speed_rad_s: |ω| limit [rad/s].
        max_joint_speed_rad_s: |q̇_i| limits [rad/s] (one number or seven).
        urdf: The mobile manipulator's URDF (``robots/`` name or path): the mount and the wheels.
        d7_m: The tool offset d7 [m] of the arm's forward kinematics.
        reached_tolerance_m: |e| [m] within which the tool counts as at the point.
        reached_speed_m_s: |ṗ| [m/s] (of the law) at most for it to count as settled.
        settle_time_s: How long [s, sim time] both must hold for ``goal_reached``.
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
    max_joint_speed_rad_s: float | tuple[float, ...] = tuple(
        0.5 * v for v in _WAM_VELOCITY_LIMITS_RAD_S
    )
    urdf: str = "twil_wam.urdf"
    d7_m: float = 0.06
    reached_tolerance_m: float = 0.001
    reached_speed_m_s: float = 0.002
    settle_time_s: float = 0.25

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
        for key in ("ramp_s", "damping_m", "null_gain_1_s", "settle_time_s"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{key} must be a finite number >= 0, got {value}")
        if len(self.nominal_arm_rad) != 7:
            raise ValueError("nominal_arm_rad needs seven joint angles [rad]")
        for key in ("weight_arm", "max_joint_speed_rad_s"):
            values = np.broadcast_to(np.asarray(getattr(self, key), dtype=float), (7,))
            if not (np.isfinite(values).all() and np.all(values > 0.0)):
                raise ValueError(f"{key} must be > 0 (one number or seven)")
        points = (self.point_in_world_m or (0.0, 0.0, 0.0), self.odom_in_world)
        if not all(math.isfinite(v) for p in points for v in p):
            raise ValueError("point_in_world_m and odom_in_world must be finite")


@dataclass(frozen=True)
class ReachVelocity:
    """One evaluation of the law.

    Attributes:
        u: (v [m/s], ω [rad/s], q̇_1..7 [rad/s]) commanded, shape (9,).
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
    respect to (v, ω, q̇_1..7), from one evaluation of the arm's DH frames.
    """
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
    """(e = p* − p, p) [m] of the tool of ``kinematics`` (a MobileManipulator) at a base pose."""
    p = kinematics.tool_in_world(pose_in_world, q_arm_rad)[:3, 3]
    return np.asarray(point_in_world_m, dtype=np.float64) - p, p


@functools.lru_cache(maxsize=64)
def _law_arrays(p: ReachLawParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(W⁻¹ diagonal (9,), the speed limits (9,), q_nom (7,)) of the parameters (cached)."""
    w_inv = 1.0 / np.concatenate(
        (
            [p.weight_linear, p.weight_angular],
            np.broadcast_to(np.asarray(p.weight_arm, dtype=np.float64), (7,)),
        )
    )
    limits = np.concatenate(
        (
            [p.max_linear_speed_m_s, p.max_angular_speed_rad_s],
            np.broadcast_to(np.asarray(p.max_joint_speed_rad_s, dtype=np.float64), (7,)),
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
) -> ReachVelocity:
    """The law of the module docstring at one state.

    Args:
        kinematics: A :class:`mobman.models.mobile_manipulator.MobileManipulator` (eqs. 190–192).
        pose_in_world: Base pose (x [m], y [m], θ [rad]) in the world.
        q_arm_rad: Arm joint angles (7,) [rad].
        point_in_world_m: The goal p* (3,) [m].
        p: The law's parameters.
        ramp: s(t) in [0, 1].

    Returns:
        The commanded u = (v, ω, q̇) and the task's terms.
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
    jw = jac * w_inv  # J W⁻¹
    gram = jw @ jac.T
    pinv = np.linalg.solve(gram + (p.damping_m**2) * np.eye(3), jw).T  # W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹
    u0 = np.zeros(9)
    u0[2:] = p.null_gain_1_s * (nominal - q)
    # the null-space projector with the undamped J_W⁺ (J has full rank 3 while the tool is off
    # the axle's vertical: the base spans the plane, the arm the height), so that the secondary
    # task leaves no steady-state error; damped only near a rank loss
    exact = np.linalg.solve(gram + _RANK_FLOOR * np.eye(3), jw).T
    u = pinv @ xd + u0 - exact @ (jac @ u0)
    ratio = float(np.max(np.abs(u) / limits))
    scale = 1.0 / ratio if ratio > 1.0 else 1.0
    return ReachVelocity(u * scale, e, tool, xd, scale)


def _kinematics(p: ReachLawParams) -> tuple[Any, float, float]:
    """(MobileManipulator, wheel radius [m], half track [m]) of the law's URDF.

    Raises:
        ControllerError: The URDF is not the Twil with the WAM.
    """
    from mobman.errors import ModelError
    from mobman.models.mobile_manipulator import MobileManipulator
    from mobman.models.twil import twil_parameters_from_urdf

    path = urdf_path(p.urdf)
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
    """

    urdf: str = "twil_wam.urdf"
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

    Status: ``error_m`` (|e| [m]), ``error_x_m``, ``error_y_m``, ``error_z_m`` (e in the world),
    ``v_d``, ``omega_d`` (the law's), ``u1``, ``u2`` (measured v, ω), ``x_m``, ``y_m``,
    ``theta_rad`` (the pose in the world from the odometry), ``scale``, ``saturated``.
    """

    type_name = "whole_body_reach_base"
    description = "Twil half of the whole-body reach: world point -> resolved rate (v, omega) -> wheel torques"
    reference_type = None
    params_type = ReachBaseParams

    def __init__(self, name: str, odometry: Odometry | None = None) -> None:
        super().__init__(name)
        self.odometry: Odometry = odometry if odometry is not None else Odometry(1.0, 1.0)
        self.kinematics: Any = None
        self.goal = _ReachGoal()
        self.q_arm_rad: FloatArray | None = None
        self.u_ref = (0.0, 0.0)
        self.last: ReachVelocity | None = None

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
        """The arm (``wam``): the law needs its joints."""
        return (ARM_ROBOT,)

    def accept_auxiliary_state(self, robot: str, state: JointStateView) -> None:
        """The arm's joint positions (and the scheduled K's, when due)."""
        super().accept_auxiliary_state(robot, state)
        if robot == ARM_ROBOT:
            where = {n: i for i, n in enumerate(state.names)}
            try:
                self.q_arm_rad = state.position[[where[j] for j in WAM_JOINTS]].copy()
            except KeyError:
                raise ControllerError(
                    "the arm's joint state lacks a WAM joint", hint="robot wam: wam_joint_1..7"
                ) from None

    def on_configure(self, params: ReachBaseParams) -> None:  # type: ignore[override]
        """Share the host's odometry (the context's) if it has one, then configure."""
        if self.context.odometry is not None:
            self.odometry = self.context.odometry
        super().on_configure(params)  # type: ignore[arg-type]

    def _apply(self, p: ReachBaseParams) -> None:  # type: ignore[override]
        super()._apply(p)
        self.kinematics, _, _ = _kinematics(p)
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
                p,
                self.goal.ramp(t_s, p.ramp_s),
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

    Attributes:
        joint_limit_margin_rad: q_r stays this far inside the joint limits [rad].
    """

    kp: float | tuple[float, ...] = 400.0
    kd: float | tuple[float, ...] = 40.0
    joint_limit_margin_rad: float = 0.05

    def __post_init__(self) -> None:
        ComputedTorqueParams.__post_init__(self)
        self.check_law()
        if not (math.isfinite(self.joint_limit_margin_rad) and self.joint_limit_margin_rad >= 0.0):
            raise ValueError("joint_limit_margin_rad must be a finite number >= 0")


class WholeBodyReachArmController(ComputedTorqueController):
    """The arm's half of the whole-body reach (module docstring): q̇ of the law → q_r → (257).

    Status: as ``computed_torque`` (``error_<joint>`` = q_r − q …), then ``error_m`` (|e| [m]),
    ``error_x_m``, ``error_y_m``, ``error_z_m``, ``x_m``, ``y_m``, ``theta_rad`` (its odometry's
    pose in the world), ``scale``.
    """

    type_name = "whole_body_reach_arm"
    description = (
        "WAM half of the whole-body reach: world point -> resolved rate q_dot -> computed torque"
    )
    reference_type = None
    params_type = ReachArmParams

    def __init__(self, name: str, model: Any = None) -> None:
        super().__init__(name, model)
        self.kinematics: Any = None
        self.odometry = Odometry(1.0, 1.0)
        self.goal = _ReachGoal()
        self.base_seen = False
        self.last: ReachVelocity | None = None
        self._lower = np.full(7, -math.inf)
        self._upper = np.full(7, math.inf)
        self._task_status = (0.0,) * 8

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
        """The base (``twil``): the law needs its pose (odometry of its wheel angles)."""
        return (BASE_ROBOT,)

    def accept_auxiliary_state(self, robot: str, state: JointStateView) -> None:
        """Integrate the base's odometry from its wheel angles."""
        if robot != BASE_ROBOT:
            return
        try:
            ir, il = state.names.index(RIGHT_WHEEL_JOINT), state.names.index(LEFT_WHEEL_JOINT)
        except ValueError:
            raise ControllerError(
                "the base's joint state lacks a wheel", hint="robot twil: the two drive wheels"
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
        from mobman.models.wam import POSITION_LOWER_RAD, POSITION_UPPER_RAD

        if self.joints != WAM_JOINTS:
            raise ControllerError(
                "whole_body_reach_arm needs the seven WAM joints in order",
                hint="leave 'joints' at its default",
                key="joints",
            )
        self.kinematics, r, b = _kinematics(p)
        self.odometry.radius_m, self.odometry.half_track_m = r, b
        self._lower = POSITION_LOWER_RAD + p.joint_limit_margin_rad
        self._upper = POSITION_UPPER_RAD - p.joint_limit_margin_rad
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
        qd_law = np.zeros(7)
        within = False
        if self.base_seen:
            pose = _odom_to_world(p.odom_in_world, self.odometry.pose)
            if self.goal.point is None:
                self.goal.hold(self.kinematics.tool_in_world(pose, q)[:3, 3])
            law = reach_velocity(
                self.kinematics, pose, q, self.goal.point, p, self.goal.ramp(t_s, p.ramp_s)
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
