"""``linearizing``: feedback linearization of the Twil base, thesis §3.2.1, eqs. (193)–(196).

Model (thesis (122)/(240), in the sign convention of :mod:`mobman.models.twil`)::

    u = (v, ω),  u̇ = −f(u) + G τ,  f(u) = −[[0, K5], [K6, 0]] · [u1 u2, u2²],
    G = [[K7, K7], [K8, −K8]],  τ = (τ_right, τ_left)

so τ = G⁻¹ (a + f(u)) (195) gives u̇ = a: the base becomes a double integrator driven by the
acceleration reference a = (v̇, ω̇). u comes from the wheel speeds (113)–(114):
v = r (φ̇r + φ̇l) / 2, ω = r (φ̇r − φ̇l) / (2 b).

Gain scheduling (**extension**, thesis chapter 6: the base and the arm as one robot). The thesis
lumps the arm into K5…K8 at one frozen pose. With ``gain_schedule`` the base controllers take
K(q_arm) from :class:`mobman.models.whole_body_dynamics.WholeBodyModel` (``base_constants``, the
K form of (121)–(123) at the arm's configuration): the controller declares the arm's robot
(``wam``) as an auxiliary robot, its host hands it the arm's joint states, and the K's are
recomputed from them every ``schedule_period_s`` of simulation time. ``schedule_coupling`` also
applies the inertial coupling H_vω = −m y_c of the base's inertia matrix, which the K form has no
place for: H_bb a + f_b = G_b τ with H_bb = [[H_vv, H_vω], [H_vω, H_ωω]] is the diagonal K form
with the reference mixed, a1' = a1 + (H_vω/H_vv) a2, a2' = a2 + (H_vω/H_ωω) a1
(:class:`TwilDynamicsParams` ``coupling_v_m``, ``coupling_omega_1_m``).

Everything here is scalar ``math`` (two inputs): cheaper than numpy on this size.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from mobman.control.interface import (
    Controller,
    FloatArray,
    JointStateView,
    per_joint,
    register_controller_type,
)
from mobman.errors import ControllerError
from mobman.models.differential_drive import wheel_speeds_to_u
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs.types import BaseAcceleration

__all__ = [
    "TwilDynamicsParams",
    "linearizing_torque",
    "model_acceleration",
    "TwilBaseParams",
    "resolve_base_model",
    "ARM_ROBOT",
    "ArmGainSchedule",
    "LinearizingParams",
    "LinearizingController",
]

#: The robot whose joint states schedule the base's K's (``gain_schedule``).
ARM_ROBOT = "wam"


@dataclass(frozen=True, slots=True)
class TwilDynamicsParams:
    """Constants of the Twil (v, ω) model (240): K5 [1/rad·m], K6 [1/m], K7 [1/(kg·m)], K8 [1/(kg·m²)].

    K7 and K8 must be non-zero (G is invertible, (196)). ``coupling_v_m`` = H_vω/H_vv [m] and
    ``coupling_omega_1_m`` = H_vω/H_ωω [1/m] are the inertial coupling of the base's inertia
    matrix (**extension**, module docstring; 0, the thesis's model, by default); their product
    is below 1 (H_bb is positive definite).
    """

    k5: float
    k6: float
    k7: float
    k8: float
    coupling_v_m: float = 0.0
    coupling_omega_1_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("k5", "k6", "k7", "k8", "coupling_v_m", "coupling_omega_1_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")
        if self.k7 == 0.0 or self.k8 == 0.0:
            raise ValueError("k7 and k8 must be non-zero (G must be invertible, eq. 196)")
        if not self.coupling_v_m * self.coupling_omega_1_m < 1.0:
            raise ValueError(
                "coupling_v_m * coupling_omega_1_m must be < 1 (H_bb positive definite)"
            )


def linearizing_torque(
    v: float, omega: float, a1: float, a2: float, k: TwilDynamicsParams
) -> tuple[float, float]:
    """τ = G⁻¹ (a + f(u)) (195)–(196): (τ_right, τ_left) [N·m] giving (v̇, ω̇) = (a1, a2).

    With the inertial coupling of ``k`` (extension, module docstring) a is mixed first:
    τ = G_b⁻¹ (H_bb a + f_b) of the base's rows of (121).
    """
    if k.coupling_v_m != 0.0 or k.coupling_omega_1_m != 0.0:
        a1, a2 = a1 + k.coupling_v_m * a2, a2 + k.coupling_omega_1_m * a1
    b1 = a1 - k.k5 * omega * omega  # a + f(u), f = −(K5 ω², K6 v ω)
    b2 = a2 - k.k6 * v * omega
    s, d = 0.5 * b1 / k.k7, 0.5 * b2 / k.k8
    return s + d, s - d


def model_acceleration(
    v: float, omega: float, tau_right: float, tau_left: float, k: TwilDynamicsParams
) -> tuple[float, float]:
    """u̇ = −f(u) + G τ (240).

    (v̇ [m/s²], ω̇ [rad/s²]); with the coupling of ``k`` (extension), u̇ = H_bb⁻¹ (G_b τ − f_b).
    """
    b1 = k.k5 * omega * omega + k.k7 * (tau_right + tau_left)
    b2 = k.k6 * v * omega + k.k8 * (tau_right - tau_left)
    cv, cw = k.coupling_v_m, k.coupling_omega_1_m
    if cv == 0.0 and cw == 0.0:
        return b1, b2
    det = 1.0 - cv * cw
    return (b1 - cv * b2) / det, (b2 - cw * b1) / det


@dataclass(frozen=True)
class TwilBaseParams:
    """Parameters shared by the Twil base controllers.

    Attributes:
        joints: (right wheel, left wheel) joint names — the order of τ.
        wheel_radius_m: r [m]; ``None``: from the URDF (:mod:`mobman.models.twil`).
        half_track_m: b [m]; ``None``: from the URDF.
        k5, k6, k7, k8: Model constants (240); ``None``: computed from the URDF.
        urdf: URDF the defaults are computed from (file name in ``robots/`` or a path).
        effort_limits: |τ| limit per wheel [N·m] (one number or two).
        gain_schedule: Schedule K5…K8 on the arm's joint positions (extension, module
            docstring): from the whole-body model of ``urdf``, refreshed from the arm's joint
            states (robot ``wam``). Only the K's left unset (``None``) are scheduled; those given
            stay as given (all four given: nothing is scheduled), and until the first arm state
            the model's K's at the URDF's own pose are used. A ``urdf`` without the arm's joints
            (``twil.urdf``) has nothing to schedule: the K's stay constant.
        schedule_period_s: Simulation time [s] between two refreshes of the scheduled K's (0:
            every arm state). The default keeps the held K's within 1 % of K(q_arm(t)) on the
            mobile_manipulator scenario's arm motion (measured there).
        schedule_coupling: With ``gain_schedule``, also apply the inertial coupling H_vω of the
            base's inertia matrix (extension; :class:`TwilDynamicsParams`).
        payload_mass_kg: With ``gain_schedule``, a point payload at the WAM's tool [kg] that the
            scheduled K(q_arm) include (:meth:`~mobman.models.whole_body_dynamics.
            WholeBodyModel.with_payload`; the identified payload of #18, pushed through the
            gated adaptation path). Not used by unscheduled K's.
        payload_com_in_tool_m: Its centre of mass in the tool frame ``wam_tool`` [m].
        chassis_mass_kg: With ``gain_schedule``, the chassis's mass [kg] (the root body of the
            whole-body model: the base with everything rigid on it) that the scheduled K(q_arm)
            use; ``None``: the URDF's. The base's inertial parameter identified while the arm
            moves (:mod:`mobman.ident.base_inertia`, #18), pushed through the gated path.
        chassis_inertia_kgm2: Likewise the chassis's yaw inertia about its centre of mass
            [kg·m²]; ``None``: the URDF's.
    """

    joints: tuple[str, ...] = ()
    wheel_radius_m: float | None = None
    half_track_m: float | None = None
    k5: float | None = None
    k6: float | None = None
    k7: float | None = None
    k8: float | None = None
    urdf: str = ""
    effort_limits: float | tuple[float, ...] = 20.0
    gain_schedule: bool = False
    schedule_period_s: float = 0.01
    schedule_coupling: bool = True
    payload_mass_kg: float = 0.0
    payload_com_in_tool_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    chassis_mass_kg: float | None = None
    chassis_inertia_kgm2: float | None = None

    def __post_init__(self) -> None:
        for key in ("chassis_mass_kg", "chassis_inertia_kgm2"):
            value = getattr(self, key)
            if value is not None and not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{key} must be a finite number > 0, got {value}")
        if not (math.isfinite(self.payload_mass_kg) and self.payload_mass_kg >= 0.0):
            raise ValueError(
                f"payload_mass_kg must be a finite number >= 0 kg, got {self.payload_mass_kg}"
            )
        if len(self.payload_com_in_tool_m) != 3 or not all(
            math.isfinite(float(v)) for v in self.payload_com_in_tool_m
        ):
            raise ValueError(
                f"payload_com_in_tool_m must be three finite numbers [m], got {self.payload_com_in_tool_m}"
            )
        if self.joints and len(self.joints) != 2:
            raise ValueError(f"joints must be (right wheel, left wheel), got {self.joints}")
        if not (math.isfinite(self.schedule_period_s) and self.schedule_period_s >= 0.0):
            raise ValueError(
                f"schedule_period_s must be a finite number >= 0 s, got {self.schedule_period_s}"
            )
        for key in ("wheel_radius_m", "half_track_m"):
            value = getattr(self, key)
            if value is not None and not value > 0.0:
                raise ValueError(f"{key} must be > 0, got {value}")


#: The base model without a robot file or a ``urdf`` parameter: the thesis's Twil.
DEFAULT_URDF = "twil.urdf"


def urdf_path(urdf: str) -> Path:
    """A ``robots/`` file name or an absolute path, as a path."""
    from mobman import ROBOTS_DIR

    return Path(urdf) if Path(urdf).is_absolute() else ROBOTS_DIR / urdf


def resolve_base_model(
    p: TwilBaseParams,
    wheels: tuple[str, str] = WHEEL_JOINTS,
    urdf: str | None = None,
    joint_positions: Mapping[str, float] | None = None,
) -> tuple[float, float, TwilDynamicsParams]:
    """(r, b, K) with every ``None`` filled from the URDF model.

    Args:
        p: The parameters.
        wheels: The (right, left) wheel joints.
        urdf: The URDF (default ``p.urdf``, '' meaning ``robots/twil.urdf``).
        joint_positions: The other joints' positions the body is lumped at (default 0).

    Raises:
        ControllerError: The URDF cannot be read, or the constants are invalid.
    """
    missing = [p.wheel_radius_m, p.half_track_m, p.k5, p.k6, p.k7, p.k8]
    model_values: dict[str, float] = {}
    if any(v is None for v in missing):
        from mobman.errors import ModelError
        from mobman.models.twil import diff_drive_parameters_from_urdf

        path = urdf_path((p.urdf if urdf is None else urdf) or DEFAULT_URDF)
        try:
            m = diff_drive_parameters_from_urdf(path, wheels, joint_positions)
        except (ModelError, OSError) as exc:
            raise ControllerError(
                f"cannot compute the base model from {path}: {exc}",
                hint="set 'urdf' to the base's URDF or give wheel_radius_m, half_track_m, k5..k8",
                key="urdf",
            ) from None
        model_values = {
            "wheel_radius_m": m.radius_m,
            "half_track_m": m.half_track_m,
            "k5": m.K5,
            "k6": m.K6,
            "k7": m.K7,
            "k8": m.K8,
        }

    def get(key: str) -> float:
        value = getattr(p, key)
        return float(model_values[key] if value is None else value)

    try:
        k = TwilDynamicsParams(get("k5"), get("k6"), get("k7"), get("k8"))
    except ValueError as exc:
        raise ControllerError(
            str(exc), hint="set k7, k8 to the (non-zero) model values", key="k7"
        ) from None
    return get("wheel_radius_m"), get("half_track_m"), k


class ArmGainSchedule:
    """The base's K(q_arm) from the whole-body model, held between refreshes.

    An extension (module docstring): K5…K8 of (121)–(123) at the arm's configuration, and the
    coupling H_vω.

    Args:
        whole_body: The model (:class:`mobman.models.whole_body_dynamics.WholeBodyModel`).
        period_s: Simulation time [s] between refreshes (0: every state offered).
        coupling: Whether the K's carry the inertial coupling H_vω (``coupling_v_m``, ``coupling_omega_1_m``).

    Attributes:
        model: The K's of the last refresh (``None`` before the first).
        q_arm_rad: The arm configuration (7,) [rad] of the last refresh.
        stamp_ns: Simulation time [ns] of the arm state of the last refresh.
        tick: Tick of that state.
        refreshes: How many times the K's were recomputed.
    """

    def __init__(self, whole_body: Any, period_s: float, coupling: bool) -> None:
        from mobman.models.twil import ARM_JOINTS

        self.whole_body = whole_body
        #: The URDF's model (:meth:`set_chassis` changes the chassis of a copy of it).
        self.urdf_model = whole_body
        #: The model without a payload (:meth:`set_payload` adds one to a copy of it).
        self.unloaded = whole_body
        self._chassis: tuple[float, float] | None = None
        self.arm_joints: tuple[str, ...] = ARM_JOINTS
        self.period_ns = int(round(period_s * 1e9))
        self.coupling = coupling
        self.model: TwilDynamicsParams | None = None
        self.q_arm_rad: np.ndarray | None = None
        self.stamp_ns: int | None = None
        self.tick = -1
        self.refreshes = 0
        self._names: tuple[str, ...] | None = None
        self._index: np.ndarray = np.zeros(0, dtype=np.intp)

    @classmethod
    def from_urdf(cls, urdf: str, period_s: float, coupling: bool) -> ArmGainSchedule | None:
        """The schedule of the whole-body model of ``urdf``; ``None`` when the URDF has no arm.

        Raises:
            ControllerError: The URDF cannot be read as a Twil (with or without the arm).
        """
        from mobman.errors import ModelError
        from mobman.models.twil import ARM_JOINTS
        from mobman.models.whole_body_dynamics import WholeBodyModel

        path = urdf_path(urdf)
        try:
            return cls(WholeBodyModel(path), period_s, coupling)
        except ModelError as exc:
            missing = set(exc.data.get("joints", ()))
            if missing and missing <= set(ARM_JOINTS):
                return None  # a base without the arm: nothing to schedule
            raise ControllerError(
                f"cannot build the whole-body model from {path}: {exc.message}",
                hint="set 'urdf' to the Twil carrying the WAM (twil_wam.urdf) or gain_schedule: false",
                key="urdf",
            ) from None

    def set_payload(self, mass_kg: float, com_in_tool_m: Any) -> bool:
        """Carry a point payload at the tool in the K's from now on; returns whether it changed.

        Args:
            mass_kg: Payload mass [kg] (0: none).
            com_in_tool_m: Its centre of mass in the tool frame (3,) [m].
        """
        from mobman.models.payload import Payload

        payload = Payload(float(mass_kg), tuple(float(v) for v in com_in_tool_m))  # type: ignore[arg-type]
        if payload == getattr(self.whole_body, "payload", Payload()):
            return False
        self.whole_body = self.unloaded.with_payload(payload.mass_kg, payload.com_in_tool_m)
        return True

    def set_chassis(self, mass_kg: float | None, inertia_kgm2: float | None) -> bool:
        """Use this chassis mass [kg] and yaw inertia [kg·m²] in the K's; returns whether it changed.

        ``None`` for either: the URDF's value. The payload is kept.
        """
        urdf = self.urdf_model
        chassis = (
            float(urdf.chassis_mass_kg if mass_kg is None else mass_kg),
            float(urdf.chassis_inertia_kgm2 if inertia_kgm2 is None else inertia_kgm2),
        )
        if chassis == (self._chassis or (urdf.chassis_mass_kg, urdf.chassis_inertia_kgm2)):
            return False
        self._chassis = chassis
        self.unloaded = urdf.with_chassis(*chassis)
        payload = self.whole_body.payload
        self.whole_body = self.unloaded.with_payload(payload.mass_kg, payload.com_in_tool_m)
        return True

    def constants(self, q_arm_rad: Any) -> TwilDynamicsParams:
        """K5…K8 (and the coupling, if on) at the arm configuration ``q_arm_rad`` (7,) [rad]."""
        bc = self.whole_body.base_constants(q_arm_rad)
        cv = cw = 0.0
        if self.coupling:
            cv = bc.inertia_coupling_kgm / bc.effective_mass_kg
            cw = bc.inertia_coupling_kgm / bc.effective_inertia_kgm2
        return TwilDynamicsParams(bc.K5, bc.K6, bc.K7, bc.K8, cv, cw)

    def due(self, stamp_ns: int) -> bool:
        """Whether an arm state of time ``stamp_ns`` [ns] refreshes the K's.

        The first one, one a period after the last refresh, or one from before it: a simulator
        reset.
        """
        last = self.stamp_ns
        return last is None or stamp_ns < last or stamp_ns - last >= self.period_ns

    def offer(self, state: JointStateView) -> bool:
        """Refresh the K's from the arm's joint state if due; returns whether it did.

        Raises:
            ControllerError: The state lacks an arm joint.
        """
        if not self.due(state.stamp_ns):
            return False
        if state.names is not self._names and state.names != self._names:
            where = {n: i for i, n in enumerate(state.names)}
            missing = [j for j in self.arm_joints if j not in where]
            if missing:
                raise ControllerError(
                    f"the arm's joint state lacks {missing}",
                    hint="the arm's robot must be the WAM (wam_joint_1..7)",
                )
            self._index = np.array([where[j] for j in self.arm_joints], dtype=np.intp)
            self._names = state.names
        q = state.position[self._index]
        self.set_arm(q)
        self.stamp_ns, self.tick = state.stamp_ns, state.tick
        return True

    def set_arm(self, q_arm_rad: Any) -> None:
        """Recompute the K's at ``q_arm_rad`` (7,) [rad] now (counts as a refresh)."""
        q = np.array(q_arm_rad, dtype=np.float64)
        self.model = self.constants(q)
        self.q_arm_rad = q
        self.refreshes += 1


@dataclass(frozen=True)
class LinearizingParams(TwilBaseParams):
    """Parameters of ``linearizing`` (plus :class:`TwilBaseParams`).

    Attributes:
        command_timeout_s: Age [s, sim time] after which the acceleration reference is dropped and
            zero effort commanded; ``inf`` (default) holds it, as in the thesis's experiments (§5.4).
    """

    command_timeout_s: float = math.inf

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.command_timeout_s > 0.0:
            raise ValueError(f"command_timeout_s must be > 0 s, got {self.command_timeout_s}")


class LinearizingController(Controller):
    """Commands τ = G⁻¹(a + f(u)) (195) for the :class:`BaseAcceleration` reference a.

    Zero acceleration (constant u) before the first reference. Efforts are clamped to
    ``effort_limits`` (then u̇ ≠ a). Status: ``u1`` (v), ``u2`` (ω), ``a1``, ``a2``, ``saturated``.
    """

    type_name = "linearizing"
    description = "Twil feedback linearization (thesis 195): BaseAcceleration -> wheel torques"
    reference_type: ClassVar[type | None] = BaseAcceleration
    params_type: ClassVar[type] = LinearizingParams
    structural_params = frozenset({"joints", "urdf"})

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.radius_m = 0.0
        self.half_track_m = 0.0
        self.model = TwilDynamicsParams(0.0, 0.0, 1.0, 1.0)
        #: The K's of the parameters (the model before the first arm state, or without schedule).
        self.constant_model = self.model
        #: K(q_arm) with ``gain_schedule`` on a URDF with the arm, else ``None``.
        self.schedule: ArmGainSchedule | None = None
        self._schedules: dict[str, ArmGainSchedule | None] = {}
        self._fixed_k: dict[str, float] = {}
        self._limits = (math.inf, math.inf)
        self._accel = (0.0, 0.0)
        self._stamp_s: float | None = None

    @property
    def status_names(self) -> tuple[str, ...]:
        """The velocities u = (v, ω), the commanded accelerations (a1, a2) and the saturated torques."""
        return ("u1", "u2", "a1", "a2", "saturated")

    @property
    def auxiliary_robots(self) -> tuple[str, ...]:
        """The arm (``wam``) while the K's are scheduled, else none."""
        return (ARM_ROBOT,) if self.schedule is not None else ()

    def accept_auxiliary_state(self, robot: str, state: JointStateView) -> None:
        """Refresh the scheduled K's from the arm's joint state when a period has passed."""
        schedule = self.schedule
        if schedule is not None and robot == ARM_ROBOT and schedule.offer(state):
            self.model = self._with_fixed_k(schedule.model)  # type: ignore[arg-type]

    def _with_fixed_k(self, k: TwilDynamicsParams) -> TwilDynamicsParams:
        """The scheduled K's with those the parameters give explicitly in their place."""
        return dataclasses.replace(k, **self._fixed_k) if self._fixed_k else k

    def default_joints(self) -> tuple[str, ...]:
        """The base group's wheels (the Twil's without a robot file)."""
        base = self.context.base()
        return base.wheels if base is not None else WHEEL_JOINTS

    def model_urdf(self, p: TwilBaseParams) -> str:
        """The URDF of the base model.

        ``urdf``, else the host's robot description when it has the wheels, else the robot
        file's URDF, else robots/twil.urdf.
        """
        if p.urdf:
            return p.urdf
        described = self.context.description_with(self.joints)
        if described:
            return described
        robot = self.context.robot
        if robot is not None and all(j in robot.urdf.joint for j in self.joints):
            return str(robot.urdf_path)
        return DEFAULT_URDF

    def _lumped_positions(self, urdf: str) -> dict[str, float] | None:
        """The robot file's resting positions when the model is its URDF (else None: zeros)."""
        robot = self.context.robot
        if robot is None or urdf != str(robot.urdf_path):
            return None
        return robot.rest_positions()

    def _apply(self, p: TwilBaseParams) -> None:
        urdf = self.model_urdf(p)
        wheels = (self.joints[0], self.joints[1])
        self.radius_m, self.half_track_m, self.constant_model = resolve_base_model(
            p, wheels, urdf, self._lumped_positions(urdf)
        )
        self.model = self.constant_model
        self._apply_schedule(dataclasses.replace(p, urdf=urdf))
        limits = per_joint(p.effort_limits, 2, "effort_limits", allow_inf=True)
        if np.any(limits <= 0.0):
            raise ControllerError(
                "effort_limits must be > 0", hint="give positive limits [N·m]", key="effort_limits"
            )
        self._limits = (float(limits[0]), float(limits[1]))

    def _apply_schedule(self, p: TwilBaseParams) -> None:
        self._fixed_k = {
            key: float(getattr(p, key))
            for key in ("k5", "k6", "k7", "k8")
            if getattr(p, key) is not None
        }
        if not p.gain_schedule or len(self._fixed_k) == 4:
            self.schedule = None  # nothing to schedule: every K is given
            return
        if (
            p.urdf not in self._schedules
        ):  # one Pinocchio model per URDF, kept across parameter changes
            self._schedules[p.urdf] = ArmGainSchedule.from_urdf(
                p.urdf, p.schedule_period_s, p.schedule_coupling
            )
        schedule = self._schedules[p.urdf]
        self.schedule = schedule
        if schedule is None:
            return
        schedule.period_ns, schedule.coupling = (
            int(round(p.schedule_period_s * 1e9)),
            p.schedule_coupling,
        )
        schedule.set_chassis(p.chassis_mass_kg, p.chassis_inertia_kgm2)
        schedule.set_payload(p.payload_mass_kg, p.payload_com_in_tool_m)
        if schedule.q_arm_rad is not None:  # new parameters keep the arm's K's, recomputed at once
            schedule.set_arm(schedule.q_arm_rad)
            self.model = self._with_fixed_k(schedule.model)  # type: ignore[arg-type]

    def on_configure(self, params: LinearizingParams) -> None:
        """Resolve the base model (K's, r, b), the gain schedule and the torque limits."""
        self._apply(params)

    def on_parameters(self, old: LinearizingParams, new: LinearizingParams) -> None:
        """Apply new parameters as at configure (the schedule keeps the arm's K's)."""
        self._apply(new)

    def on_activate(self, state: JointStateView) -> None:
        """Start with zero commanded accelerations."""
        self._accel = (0.0, 0.0)
        self._stamp_s = None

    def accept_reference(
        self, reference: BaseAcceleration, t_s: float, state: JointStateView
    ) -> None:
        """Take the commanded accelerations (v̇ [m/s²], ω̇ [rad/s²]) and when they came."""
        self._accel = (reference.v_dot_m_s2, reference.omega_dot_rad_s2)
        self._stamp_s = t_s

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """τ = G⁻¹ (a + f(u)) (195), clamped; zero torques once the command is older than its timeout."""
        _, qd, _ = self.select(state)
        v, w = wheel_speeds_to_u(float(qd[0]), float(qd[1]), self.radius_m, self.half_track_m)
        a1, a2 = self._accel
        if self._stamp_s is not None and t_s - self._stamp_s > self.params.command_timeout_s:
            return np.zeros(2), (v, w, 0.0, 0.0, 0.0)
        tr, tl = linearizing_torque(v, w, a1, a2, self.model)
        lr, ll = self._limits
        cr, cl = min(max(tr, -lr), lr), min(max(tl, -ll), ll)
        saturated = float((cr != tr) + (cl != tl))
        return np.array((cr, cl)), (v, w, a1, a2, saturated)


register_controller_type(LinearizingController.type_name, LinearizingController)
