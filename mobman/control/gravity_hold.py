"""``gravity_hold``: holds the arm where it was at activation — gravity compensation + joint PD.

    τ = c(q) + Kp (q0 − q) − Kd q̇

The natural fallback of the arm controllers: it needs only the gravity torques (no trajectory, no
reference, no mass matrix in the loop). Unless ``kp``/``kd`` are given, the gains are scaled at
activation by the inertia seen by each joint there, Kp,i = ωn² D_ii(q0), Kd,i = 2 ζ ωn D_ii(q0),
so every joint gets about the same natural frequency ωn and damping ζ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from mobman.control.computed_torque import (
    ArmControllerParams,
    ArmDynamics,
    ComputedTorqueController,
)
from mobman.control.interface import FloatArray, JointStateView, per_joint, register_controller_type
from mobman.errors import ControllerError

__all__ = ["GravityHoldParams", "GravityHoldController"]


@dataclass(frozen=True)
class GravityHoldParams(ArmControllerParams):
    """Parameters of ``gravity_hold``.

    Attributes:
        natural_frequency_rad_s: ωn of the inertia-scaled PD [rad/s].
        damping_ratio: ζ of the inertia-scaled PD.
        kp: Explicit Kp [N·m/rad] (one or per joint) instead of ωn² D_ii; ``None``: scaled.
        kd: Explicit Kd [N·m·s/rad] instead of 2 ζ ωn D_ii; ``None``: scaled.
    """

    natural_frequency_rad_s: float = 10.0
    damping_ratio: float = 1.0
    kp: float | tuple[float, ...] | None = None
    kd: float | tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not self.natural_frequency_rad_s > 0.0:
            raise ValueError("natural_frequency_rad_s must be > 0")
        if not self.damping_ratio >= 0.0:
            raise ValueError("damping_ratio must be >= 0")


class GravityHoldController(ComputedTorqueController):
    """Gravity compensation + PD about the activation pose. Takes no reference.

    Status: ``error_<joint>``, ``error_norm``, ``saturated`` (as ``computed_torque``).
    """

    type_name = "gravity_hold"
    description = "holds the activation pose: gravity compensation + inertia-scaled joint PD"
    reference_type = None
    params_type = GravityHoldParams

    def __init__(self, name: str, model: ArmDynamics | None = None) -> None:
        super().__init__(name, model)
        self._zero = np.zeros(0)

    @property
    def status_names(self) -> tuple[str, ...]:
        """Per-joint errors from the hold pose, their norm and how many joints saturated."""
        return tuple(f"error_{j}" for j in self.joints) + ("error_norm", "saturated")

    def _gains(self, p: Any) -> None:
        n = len(self.joints)
        self._explicit_kp = None if p.kp is None else per_joint(p.kp, n, "kp")
        self._explicit_kd = None if p.kd is None else per_joint(p.kd, n, "kd")
        for g in (self._explicit_kp, self._explicit_kd):
            if g is not None and np.any(g < 0.0):
                raise ControllerError(
                    "kp and kd must be >= 0", hint="give non-negative gains", key="kp"
                )
        self._zero = np.zeros(n)

    def _gravity(self, q: FloatArray) -> FloatArray:
        g = getattr(self.model, "gravity", None)
        return cast(
            "FloatArray", g(q) if g is not None else self.model.nonlinear_effects(q, self._zero)
        )

    def on_activate(self, state: JointStateView) -> None:
        """Hold the activation pose; the PD gains scaled by the inertia there."""
        super().on_activate(state)
        self._scale_gains(self.params)

    def on_parameters(self, old: Any, new: Any) -> None:
        """Apply new parameters and rescale the gains at the hold pose."""
        super().on_parameters(old, new)
        self._scale_gains(new)

    def _scale_gains(self, p: GravityHoldParams) -> None:
        inertia = np.diag(self.model.mass_matrix(self._q_r)).copy()
        wn, zeta = p.natural_frequency_rad_s, p.damping_ratio
        self._kp = self._explicit_kp if self._explicit_kp is not None else wn * wn * inertia
        self._kd = self._explicit_kd if self._explicit_kd is not None else 2.0 * zeta * wn * inertia

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """Gravity compensation plus the joint PD about the hold pose, clamped."""
        q, qd = self.select_finite(state)
        err = self._q_r - q
        tau = self._gravity(q) + self._kp * err - self._kd * qd
        out = np.clip(tau, -self._limits, self._limits)
        status = tuple(err.tolist()) + (
            float(np.linalg.norm(err)),
            float(np.count_nonzero(out != tau)),
        )
        return out, status


register_controller_type(GravityHoldController.type_name, GravityHoldController)
