"""``computed_torque``: the WAM's computed-torque law, thesis §3.4, eq. (257).

    τ = D(q) [q̈r + Kd (q̇r − q̇) + Kp (qr − q)] + h(q, q̇) + c(q)

With a perfect model the error e = qr − q obeys ë + Kd ė + Kp e = 0 (259): with the defaults
Kp = 25, Kd = 10 (``ufrgs_wam``; ωn = 5 rad/s, ζ = 1) each joint is a critically damped
second-order system. The torque is clamped to ``effort_limits`` (then (259) no longer holds).

The model is anything with ``mass_matrix(q)`` and ``nonlinear_effects(q, qd)`` (= h + c), see
:class:`ArmDynamics`. If it also has ``rnea(q, qd, qdd)`` (inverse dynamics, = D q̈ + h + c) the law
is evaluated as one call ``rnea(q, q̇, a)`` with a the bracket of (257) — the same value, cheaper.

Goal reached (the ``goal_reached`` flag of the status, :mod:`mobman.control.goal`): the arm is
*within* the goal region when every joint is within ``reached_tolerance_rad`` (0.01 rad ≈ 0.57°)
of the goal position and moves slower than ``reached_velocity_rad_s`` (0.05 rad/s); the goal is
reached once that has held for ``settle_time_s`` (0.25 s of simulation time). The goal position
is the reference qr here (a reference with a non-zero q̇r is tracked, not reached), the end of
the trajectory in ``joint_trajectory`` and ``cartesian_goal``.

Payload (every arm controller: ``payload_mass_kg``, ``payload_com_in_tool_m``): a point mass at
the tool, its centre of mass in the tool frame ``wam_tool`` (DH frame 7) [m], added to the body
of joint 7 of the Pinocchio model (:func:`mobman.models.payload.add_payload`), so D, h and c
include it. It may change while active (``set_parameters``: the identified payload of
:mod:`mobman.ident.payload`, pushed through the adaptation path); the ``lagrange_euler`` model
takes none.

Feedback inertia floor (``feedback_inertia_floor_kgm2`` Λ, past the thesis): the feedback of
(257) is D(q)(Kp e + Kd ė), so its stiffness at joint j is D_jj Kp_j [N·m/rad]. The WAM's wrist
has D_66 = 7.6e-4 and D_77 = 7e-5 kg·m² at the thesis's initial pose, and a 4 kg payload at
(0.05, 0, 0.03) m in the tool frame (D_66 0.043, D_77 0.010 with it) that the model does not know
pulls 2 N·m on joint 6: the wrist falls onto its limits (at Kp = 400, 8.4 rad by the linear
estimate). With

    τ = D(q) [q̈r + Kd ė + Kp e] + Λ (Kd ė + Kp e) + h(q, q̇) + c(q)

the stiffness is at least Λ_j Kp_j whatever the load. With a perfect model the error obeys
(D + Λ) (ë + Kd ė + Kp e) = 0 near the reference, the same poles as (257); the price is the
sampled loop: without a load, joint j's feedback is (1 + Λ_j / D_jj) times (257)'s, so Λ_j must
stay within about 15 D_jj at 1 kHz with Kd = 40 (measured on a Pinocchio plant with a one-tick
delay: Λ_7 = 0.002 kg·m² (29 D_77) left the unloaded wrist ringing at 0.04 rad). Λ = (0, 0.5, 0, 0.3, 0.01, 0.01, 0.001)
holds the unknown 4 kg within 0.064 rad at (0, 0.15, 0, 1.5, 0, 0.9, 0), against 0.82 rad
without (tests/test_control_computed_torque_payload.py).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, cast, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mobman.control.context import ControllerContext
from mobman.control.goal import check_goal_tolerances
from mobman.control.interface import (
    Controller,
    FloatArray,
    JointStateView,
    per_joint,
    register_controller_type,
)
from mobman.errors import ControllerError, MobmanError
from mobman.msgs.types import JointTarget

__all__ = [
    "ArmDynamics",
    "LagrangeEulerWamModel",
    "make_arm_model",
    "WAM_JOINTS",
    "ArmControllerParams",
    "ComputedTorqueParams",
    "ComputedTorqueController",
    "computed_torque",
    "model_with_payload",
]

WAM_JOINTS: tuple[str, ...] = tuple(f"wam_joint_{i}" for i in range(1, 8))


@runtime_checkable
class ArmDynamics(Protocol):
    """What the arm controllers need of a rigid-body model (τ = D q̈ + h + c, eq. 186)."""

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """D(q) [kg·m²], (n, n)."""
        ...

    def nonlinear_effects(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇) + c(q) [N·m], (n,)."""
        ...


class LagrangeEulerWamModel:
    """The thesis's Lagrange–Euler WAM dynamics (eqs. 186–189) as an :class:`ArmDynamics`.

    From :mod:`mobman.models.wam`, with ``rnea`` from one evaluation of D, h, c.
    """

    def __init__(self, d7: float | None = None) -> None:
        from mobman.models import wam

        self._wam = wam
        self._d7 = wam.D7_THESIS_M if d7 is None else d7

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """D(q) (187) [kg·m²] (7, 7)."""
        return self._wam.lagrange_euler_mass_matrix(q, self._d7)

    def nonlinear_effects(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇) + c(q) (188)-(189) [N·m] (7,)."""
        _, h, c = self._wam.lagrange_euler_dynamics(q, qd, self._d7)
        return h + c

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """c(q) (189): the gravity torques [N·m] (7,)."""
        return self._wam.lagrange_euler_gravity(q, self._d7)

    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """Inverse dynamics τ = D q̈ + h + c (186) [N·m] (7,)."""
        d, h, c = self._wam.lagrange_euler_dynamics(q, qd, self._d7)
        return d @ np.asarray(qdd, dtype=np.float64) + h + c


def make_arm_model(
    kind: str, context: ControllerContext | None = None, joints: tuple[str, ...] = ()
) -> ArmDynamics:
    """The arm model of a controller: ``pinocchio`` or ``lagrange_euler``.

    ``pinocchio``: with a context whose group is an arm of a robot file,
    :class:`mobman.models.arm_pinocchio.ArmPinocchioModel` of that group (its model URDF, the
    other joints locked where the robot file holds or starts them, the URDF's joint damping when
    the simulator applies it); without one, the thesis's
    :class:`mobman.models.wam_pinocchio.WamPinocchioModel` on robots/wam.urdf.
    ``lagrange_euler``: :class:`LagrangeEulerWamModel` (the thesis's WAM equations).

    Args:
        kind: ``pinocchio`` or ``lagrange_euler``.
        context: Where the controller runs.
        joints: The controller's joints (the group's when empty).

    Raises:
        ControllerError: Unknown kind, or the model cannot be built.
    """
    arm = context.arm() if context is not None else None
    try:
        if kind == "pinocchio":
            if arm is not None and context is not None and context.robot is not None:
                from mobman.models.arm_pinocchio import ArmPinocchioModel

                robot = context.robot
                names = joints or arm.joints
                urdf = robot.urdf
                damping = (
                    [urdf.joint[j].damping if j in urdf.joint else 0.0 for j in names]
                    if robot.joint_damping
                    else None
                )
                return ArmPinocchioModel(
                    robot.model_urdf(arm.name),
                    names,
                    arm.tool_frame,
                    robot.locked_positions(),
                    damping=damping,
                )
            from mobman.models.wam_pinocchio import WamPinocchioModel

            return WamPinocchioModel()
        if kind == "lagrange_euler":
            return LagrangeEulerWamModel()
    except (MobmanError, ImportError, OSError) as exc:
        raise ControllerError(
            f"cannot build the '{kind}' arm model: {exc}",
            hint="check the robot file's arm group (mobman robot inspect FILE.urdf)",
            key="model",
        ) from None
    raise ControllerError(
        f"unknown arm model '{kind}'",
        hint="set 'model' to 'pinocchio' or 'lagrange_euler'",
        key="model",
        got=kind,
    )


def computed_torque(
    model: Any,
    q: FloatArray,
    qd: FloatArray,
    q_r: FloatArray,
    qd_r: FloatArray,
    qdd_r: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    inertia_floor: FloatArray | None = None,
) -> FloatArray:
    """τ of (257) [N·m], unclamped; with ``inertia_floor`` Λ [kg·m²] also + Λ (Kd ė + Kp e).

    Λ (diagonal, per joint) scales the feedback only, never the feedforward D(q) q̈r (module
    docstring, "Feedback inertia floor"); ``None`` or zeros: (257) as in the thesis.
    """
    feedback = kd * (qd_r - qd) + kp * (q_r - q)
    a = qdd_r + feedback
    rnea = getattr(model, "rnea", None)
    if rnea is not None:
        tau = cast("FloatArray", rnea(q, qd, a))
    else:
        tau = cast("FloatArray", model.mass_matrix(q) @ a + model.nonlinear_effects(q, qd))
    if inertia_floor is not None:
        tau = tau + inertia_floor * feedback
    return tau


@dataclass(frozen=True)
class ArmControllerParams:
    """Parameters shared by the arm controllers.

    Attributes:
        joints: Joints commanded (default: the arm group's joints; without a robot file, the
            WAM's seven, in order).
        effort_limits: |τ| limit [N·m], one number or one per joint; ``None``: the robot file's
            (the URDF's) limits; without a robot file, the WAM's peak torques
            (:data:`mobman.models.wam.EFFORT_LIMITS_NM`) for the WAM joints.
        model: ``pinocchio`` or ``lagrange_euler`` (ignored when a model is passed to the constructor).
        payload_mass_kg: Mass of a point payload at the tool [kg] (0: none; module docstring).
        payload_com_in_tool_m: Its centre of mass in the tool frame ``wam_tool`` [m].
    """

    joints: tuple[str, ...] = ()
    effort_limits: float | tuple[float, ...] | None = None
    model: str = "pinocchio"
    payload_mass_kg: float = 0.0
    payload_com_in_tool_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


def model_with_payload(base: Any, mass_kg: float, com_in_tool_m: tuple[float, float, float]) -> Any:
    """``base`` with a point payload added to joint 7's body (``base`` itself when the mass is 0).

    ``base`` is a :class:`~mobman.models.wam_pinocchio.WamPinocchioModel`.

    Raises:
        ControllerError: A bad payload, or a model that is not Pinocchio's.
    """
    from mobman.models.payload import Payload

    try:
        payload = Payload(float(mass_kg), tuple(float(v) for v in com_in_tool_m))  # type: ignore[arg-type]
    except (MobmanError, TypeError, ValueError) as exc:
        raise ControllerError(
            f"bad payload ({exc})",
            hint="payload_mass_kg >= 0 and three finite payload_com_in_tool_m [m]",
            key="payload_mass_kg",
        ) from None
    if payload.mass_kg == 0.0:
        return base
    pin_model = getattr(base, "model", None)
    if pin_model is None or not hasattr(pin_model, "inertias"):
        raise ControllerError(
            "a payload needs the pinocchio arm model",
            hint="set model: pinocchio (or payload_mass_kg: 0)",
            key="payload_mass_kg",
        )
    from mobman.models.payload import add_payload

    out = copy.copy(base)
    out.model = add_payload(pin_model, payload)
    out.data = out.model.createData()
    return out


@dataclass(frozen=True)
class ComputedTorqueParams(ArmControllerParams):
    """Parameters of ``computed_torque``.

    Attributes:
        kp: Proportional gain Kp [1/s²], one number or one per joint (diagonal).
        kd: Derivative gain Kd [1/s], one number or one per joint.
        feedback_inertia_floor_kgm2: Λ [kg·m²], one number or one per joint (>= 0): the
            feedback is scaled by D(q) + Λ instead of D(q) (module docstring, "Feedback inertia
            floor"); 0: the thesis's (257).
        reached_tolerance_rad: max |q_goal − q| over the joints [rad] within which the goal
            counts as reached (> 0; module docstring).
        reached_velocity_rad_s: max |q̇| [rad/s] at most, for the arm to count as settled (> 0).
        settle_time_s: How long [s, simulation time] both must hold before ``goal_reached`` is
            raised (>= 0).
    """

    kp: float | tuple[float, ...] = 25.0
    kd: float | tuple[float, ...] = 10.0
    feedback_inertia_floor_kgm2: float | tuple[float, ...] = 0.0
    reached_tolerance_rad: float = 0.01
    reached_velocity_rad_s: float = 0.05
    settle_time_s: float = 0.25

    def __post_init__(self) -> None:
        check_goal_tolerances(
            reached_tolerance_rad=self.reached_tolerance_rad,
            reached_velocity_rad_s=self.reached_velocity_rad_s,
            settle_time_s=self.settle_time_s,
        )


class ComputedTorqueController(Controller):
    """Tracks a :class:`JointTarget` (qr, q̇r, q̈r) with (257); holds the activation pose before one.

    Args:
        name: Controller name.
        model: The arm model to use (otherwise built from the ``model`` parameter).

    Status: ``error_<joint>`` (qr − q [rad]) per joint, ``error_norm`` [rad], ``saturated``,
    ``goal_error_rad`` (max |q_goal − q| over the joints [rad], :meth:`goal_position`).
    ``goal_reached``: see the module docstring.
    """

    type_name = "computed_torque"
    description = "WAM computed torque (thesis 257): JointTarget -> joint torques"
    reference_type: ClassVar[type | None] = JointTarget
    params_type: ClassVar[type] = ComputedTorqueParams
    structural_params = frozenset({"joints", "model"})

    def __init__(self, name: str, model: ArmDynamics | None = None) -> None:
        super().__init__(name)
        self._given_model = model
        self.model: Any = model
        self._base_model: Any = model
        n = 0
        self._kp = self._kd = self._limits = np.zeros(n)
        self._inertia_floor: FloatArray | None = None
        self._q_r = self._qd_r = self._qdd_r = np.zeros(n)

    @property
    def status_names(self) -> tuple[str, ...]:
        """Per-joint tracking errors, their norm, saturated joints and the distance to the goal."""
        return tuple(f"error_{j}" for j in self.joints) + (
            "error_norm",
            "saturated",
            "goal_error_rad",
        )

    # ---- configuration -------------------------------------------------------------------
    def default_joints(self) -> tuple[str, ...]:
        """The arm group's joints (the WAM's seven without a robot file)."""
        arm = self.context.arm()
        return arm.joints if arm is not None else WAM_JOINTS

    def _limits_for(self, p: ArmControllerParams) -> FloatArray:
        n = len(self.joints)
        robot = self.context.robot
        if (
            p.effort_limits is None
            and robot is not None
            and all(j in robot.effort_limits for j in self.joints)
        ):
            return np.array([robot.effort_limits[j] for j in self.joints], dtype=np.float64)
        if p.effort_limits is None:
            if self.joints == WAM_JOINTS:
                from mobman.models.wam import EFFORT_LIMITS_NM

                return EFFORT_LIMITS_NM.astype(np.float64).copy()
            return np.full(n, math.inf)
        limits = per_joint(p.effort_limits, n, "effort_limits", allow_inf=True)
        if np.any(limits <= 0.0):
            raise ControllerError(
                "effort_limits must be > 0", hint="give positive limits [N·m]", key="effort_limits"
            )
        return limits

    def _gains(self, p: Any) -> None:
        n = len(self.joints)
        self._kp = per_joint(p.kp, n, "kp")
        self._kd = per_joint(p.kd, n, "kd")
        if np.any(self._kp < 0.0) or np.any(self._kd < 0.0):
            raise ControllerError(
                "kp and kd must be >= 0", hint="give non-negative gains", key="kp"
            )
        floor = per_joint(p.feedback_inertia_floor_kgm2, n, "feedback_inertia_floor_kgm2")
        if np.any(floor < 0.0):
            raise ControllerError(
                "feedback_inertia_floor_kgm2 must be >= 0",
                hint="give non-negative inertias [kg·m²] (0: the thesis's law)",
                key="feedback_inertia_floor_kgm2",
            )
        self._inertia_floor = floor if np.any(floor > 0.0) else None

    def _payload(self, p: Any) -> tuple[float, tuple[float, float, float]]:
        x, y, z = p.payload_com_in_tool_m
        return float(p.payload_mass_kg), (float(x), float(y), float(z))

    def on_configure(self, params: Any) -> None:
        """Build the arm model (with the payload), the torque limits and the gains."""
        self._base_model = (
            self._given_model
            if self._given_model is not None
            else make_arm_model(params.model, self.context, self.joints)
        )
        self.model = model_with_payload(self._base_model, *self._payload(params))
        self._limits = self._limits_for(params)
        self._gains(params)
        n = len(self.joints)
        self._q_r, self._qd_r, self._qdd_r = np.zeros(n), np.zeros(n), np.zeros(n)

    def on_parameters(self, old: Any, new: Any) -> None:
        """Apply new gains and limits; rebuild the model only when the payload changed."""
        if self._payload(new) != self._payload(old):
            self.model = model_with_payload(self._base_model, *self._payload(new))
        self._limits = self._limits_for(new)
        self._gains(new)

    def on_cleanup(self) -> None:
        """Drop the model built at configure (back to the one given at construction)."""
        self.model = self._given_model
        self._base_model = self._given_model

    def on_activate(self, state: JointStateView) -> None:
        """Hold the joint positions the arm has at activation."""
        q, _, _ = self.select(state)
        self.hold(q)

    def hold(self, q: FloatArray) -> None:
        """Reference := (q, 0, 0)."""
        self._q_r = np.array(q, dtype=np.float64)
        self._qd_r = np.zeros_like(self._q_r)
        self._qdd_r = np.zeros_like(self._q_r)

    def _vector(self, values: tuple[float, ...], order: Any, what: str) -> FloatArray:
        n = len(self.joints)
        if not values:
            return np.zeros(n)
        arr = np.asarray(values, dtype=np.float64)
        if arr.shape != (n,):
            raise ControllerError(
                f"reference {what} has {arr.size} values for {n} joints", hint=f"give {n} values"
            )
        return arr if order is None else arr[order]

    def accept_reference(self, reference: JointTarget, t_s: float, state: JointStateView) -> None:
        """Take (q_r, q̇_r, q̈_r) in the target's joint order (missing velocities and accelerations: zero)."""
        order = self.joint_order(reference.names)
        self._q_r = self._vector(reference.position, order, "position")
        self._qd_r = self._vector(reference.velocity, order, "velocity")
        self._qdd_r = self._vector(reference.acceleration, order, "acceleration")

    # ---- the law -------------------------------------------------------------------------
    def goal_position(self) -> FloatArray:
        """Where the arm is going [rad] (the reference position here; override for trajectories)."""
        return self._q_r

    def reference_at(
        self, t_s: float, q: FloatArray, qd: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(qr, q̇r, q̈r) at ``t_s`` (override for trajectories)."""
        return self._q_r, self._qd_r, self._qdd_r

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """Computed torque (257) on the reference at ``t_s``, clamped; the goal monitor updated."""
        q, qd = self.select_finite(state)
        q_r, qd_r, qdd_r = self.reference_at(t_s, q, qd)
        tau = computed_torque(
            self.model, q, qd, q_r, qd_r, qdd_r, self._kp, self._kd, self._inertia_floor
        )
        out = np.clip(tau, -self._limits, self._limits)
        err = q_r - q
        goal_error = float(np.max(np.abs(self.goal_position() - q))) if len(q) else 0.0
        p = self.params
        self.goal_monitor.update(
            t_s,
            goal_error <= p.reached_tolerance_rad
            and float(np.max(np.abs(qd), initial=0.0)) <= p.reached_velocity_rad_s,
            p.settle_time_s,
        )
        status = tuple(err.tolist()) + (
            float(np.linalg.norm(err)),
            float(np.count_nonzero(out != tau)),
            goal_error,
        )
        return out, status


register_controller_type(ComputedTorqueController.type_name, ComputedTorqueController)
