"""``linearizing``: feedback linearization of the Twil base, thesis §3.2.1, eqs. (193)–(196).

Model (thesis (122)/(240), in the sign convention of :mod:`mobman.models.twil`)::

    u = (v, ω),  u̇ = −f(u) + G τ,  f(u) = −[[0, K5], [K6, 0]] · [u1 u2, u2²],
    G = [[K7, K7], [K8, −K8]],  τ = (τ_right, τ_left)

so τ = G⁻¹ (a + f(u)) (195) gives u̇ = a: the base becomes a double integrator driven by the
acceleration reference a = (v̇, ω̇). u comes from the wheel speeds (113)–(114):
v = r (φ̇r + φ̇l) / 2, ω = r (φ̇r − φ̇l) / (2 b).

Everything here is scalar ``math`` (two inputs): cheaper than numpy on this size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobman.control.interface import Controller, FloatArray, JointStateView, per_joint, register_controller_type
from mobman.errors import ControllerError
from mobman.msgs.types import BaseAcceleration

__all__ = [
    "TwilDynamicsParams",
    "RIGHT_WHEEL_JOINT",
    "LEFT_WHEEL_JOINT",
    "wheel_speeds_to_u",
    "linearizing_torque",
    "model_acceleration",
    "TwilBaseParams",
    "resolve_base_model",
    "LinearizingParams",
    "LinearizingController",
]

RIGHT_WHEEL_JOINT = "twil_wheel_right_joint"
LEFT_WHEEL_JOINT = "twil_wheel_left_joint"


@dataclass(frozen=True, slots=True)
class TwilDynamicsParams:
    """Constants of the Twil (v, ω) model (240): K5 [1/rad·m], K6 [1/m], K7 [1/(kg·m)], K8 [1/(kg·m²)].

    K7 and K8 must be non-zero (G is invertible, (196)).
    """

    k5: float
    k6: float
    k7: float
    k8: float

    def __post_init__(self) -> None:
        for name in ("k5", "k6", "k7", "k8"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")
        if self.k7 == 0.0 or self.k8 == 0.0:
            raise ValueError("k7 and k8 must be non-zero (G must be invertible, eq. 196)")


def wheel_speeds_to_u(phi_dot_right: float, phi_dot_left: float, radius_m: float, half_track_m: float) -> tuple[float, float]:
    """(v [m/s], ω [rad/s]) from the wheel speeds [rad/s], eqs. (113)–(114)."""
    return (
        0.5 * radius_m * (phi_dot_right + phi_dot_left),
        0.5 * radius_m * (phi_dot_right - phi_dot_left) / half_track_m,
    )


def linearizing_torque(v: float, omega: float, a1: float, a2: float, k: TwilDynamicsParams) -> tuple[float, float]:
    """τ = G⁻¹ (a + f(u)) (195)–(196): (τ_right, τ_left) [N·m] giving (v̇, ω̇) = (a1, a2)."""
    b1 = a1 - k.k5 * omega * omega  # a + f(u), f = −(K5 ω², K6 v ω)
    b2 = a2 - k.k6 * v * omega
    s, d = 0.5 * b1 / k.k7, 0.5 * b2 / k.k8
    return s + d, s - d


def model_acceleration(v: float, omega: float, tau_right: float, tau_left: float, k: TwilDynamicsParams) -> tuple[float, float]:
    """u̇ = −f(u) + G τ (240): (v̇ [m/s²], ω̇ [rad/s²])."""
    return (
        k.k5 * omega * omega + k.k7 * (tau_right + tau_left),
        k.k6 * v * omega + k.k8 * (tau_right - tau_left),
    )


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
    """

    joints: tuple[str, ...] = (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)
    wheel_radius_m: float | None = None
    half_track_m: float | None = None
    k5: float | None = None
    k6: float | None = None
    k7: float | None = None
    k8: float | None = None
    urdf: str = "twil.urdf"
    effort_limits: float | tuple[float, ...] = 20.0

    def __post_init__(self) -> None:
        if len(self.joints) != 2:
            raise ValueError(f"joints must be (right wheel, left wheel), got {self.joints}")
        for key in ("wheel_radius_m", "half_track_m"):
            value = getattr(self, key)
            if value is not None and not value > 0.0:
                raise ValueError(f"{key} must be > 0, got {value}")


def resolve_base_model(p: TwilBaseParams) -> tuple[float, float, TwilDynamicsParams]:
    """(r, b, K) with every ``None`` filled from the URDF model.

    Raises:
        ControllerError: The URDF cannot be read, or the constants are invalid.
    """
    missing = [p.wheel_radius_m, p.half_track_m, p.k5, p.k6, p.k7, p.k8]
    model_values: dict[str, float] = {}
    if any(v is None for v in missing):
        from pathlib import Path

        from mobman import ROBOTS_DIR
        from mobman.errors import ModelError
        from mobman.models.twil import twil_parameters_from_urdf

        path = Path(p.urdf) if Path(p.urdf).is_absolute() else ROBOTS_DIR / p.urdf
        try:
            m = twil_parameters_from_urdf(path)
        except (ModelError, OSError) as exc:
            raise ControllerError(
                f"cannot compute the Twil model from {path}: {exc}",
                hint="set 'urdf' to an existing Twil URDF or give wheel_radius_m, half_track_m, k5..k8",
                key="urdf",
            ) from None
        model_values = {
            "wheel_radius_m": m.radius_m, "half_track_m": m.half_track_m,
            "k5": m.K5, "k6": m.K6, "k7": m.K7, "k8": m.K8,
        }

    def get(key: str) -> float:
        value = getattr(p, key)
        return float(model_values[key] if value is None else value)

    try:
        k = TwilDynamicsParams(get("k5"), get("k6"), get("k7"), get("k8"))
    except ValueError as exc:
        raise ControllerError(str(exc), hint="set k7, k8 to the (non-zero) model values", key="k7") from None
    return get("wheel_radius_m"), get("half_track_m"), k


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
    reference_type = BaseAcceleration
    params_type = LinearizingParams
    structural_params = frozenset({"joints", "urdf"})

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.radius_m = 0.0
        self.half_track_m = 0.0
        self.model = TwilDynamicsParams(0.0, 0.0, 1.0, 1.0)
        self._limits = (math.inf, math.inf)
        self._accel = (0.0, 0.0)
        self._stamp_s: float | None = None

    @property
    def status_names(self) -> tuple[str, ...]:
        return ("u1", "u2", "a1", "a2", "saturated")

    def _apply(self, p: TwilBaseParams) -> None:
        self.radius_m, self.half_track_m, self.model = resolve_base_model(p)
        limits = per_joint(p.effort_limits, 2, "effort_limits", allow_inf=True)
        if np.any(limits <= 0.0):
            raise ControllerError("effort_limits must be > 0", hint="give positive limits [N·m]", key="effort_limits")
        self._limits = (float(limits[0]), float(limits[1]))

    def on_configure(self, params: LinearizingParams) -> None:
        self._apply(params)

    def on_parameters(self, old: LinearizingParams, new: LinearizingParams) -> None:
        self._apply(new)

    def on_activate(self, state: JointStateView) -> None:
        self._accel = (0.0, 0.0)
        self._stamp_s = None

    def accept_reference(self, reference: BaseAcceleration, t_s: float, state: JointStateView) -> None:
        self._accel = (reference.v_dot_m_s2, reference.omega_dot_rad_s2)
        self._stamp_s = t_s

    def compute(self, tick: int, t_s: float, dt_s: float, state: JointStateView) -> tuple[FloatArray, tuple[float, ...]]:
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
