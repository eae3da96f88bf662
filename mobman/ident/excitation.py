"""A persistently exciting wheel-torque law for identifying K5...K8 (thesis 5.3).

Open-loop torques are a poor choice for this base: v_dot = K5 omega^2 + ... drifts v whenever the
base turns, and omega_dot = K6 v omega + ... is unstable for v omega > 0, so an open-loop
multisine wanders off. The law here drives the base around a bounded, wobbling circle instead:

    v_ref(t)     = ramp(t) [v_mean + sum_i a_i sin(2 pi f_i t + p_i)]
    omega_ref(t) = ramp(t) [w_mean + sum_j b_j sin(2 pi g_j t + q_j)]
    tau_sum  = (v_ref - v) bandwidth / K7 + d_sum(t) / K7        (tau_r + tau_l)
    tau_diff = (omega_ref - omega) bandwidth / K8 + d_diff(t) / K8  (tau_r - tau_l)
    tau_r = (tau_sum + tau_diff) / 2, tau_l = (tau_sum - tau_diff) / 2, both clamped to +-limit

with nominal K7, K8 only scaling the gains (the identification does not depend on them) and
d_sum, d_diff pseudo-random binary sequences (PRBS: +-amplitude [m/s^2, rad/s^2], seeded, held
``prbs_hold_s``) that decorrelate the torques from the state. Persistent excitation: omega^2 and
v omega vary over their ranges through the incommensurate sinusoids while tau_sum and tau_diff
carry the independent PRBS, so phi_1 = (omega^2, tau_sum) and phi_2 = (v omega, tau_diff)
span the plane in every window of a few seconds. omega_ref > 0 and v_ref > 0 throughout keep the
castor trailing on one side (no 180 degree swivel flips) and the path a circle of radius
v/omega ~ 0.25 m. Depends only on (stamp, v, omega): reproducible in lockstep.

Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ExcitationProfile", "WheelExcitation", "profile_for_world"]


@dataclass(frozen=True)
class ExcitationProfile:
    """Parameters of the excitation law (see the module docstring).

    Attributes:
        v_mean_m_s: Mean forward speed [m/s].
        v_sines: (amplitude [m/s], frequency [Hz], phase [rad]) terms of v_ref.
        w_mean_rad_s: Mean yaw rate [rad/s].
        w_sines: (amplitude [rad/s], frequency [Hz], phase [rad]) terms of omega_ref.
        prbs_v_dot_m_s2: PRBS amplitude on tau_sum, as an acceleration [m/s^2].
        prbs_w_dot_rad_s2: PRBS amplitude on tau_diff, as an angular acceleration [rad/s^2].
        prbs_hold_s: PRBS hold time [s].
        bandwidth_rad_s: Closed-loop bandwidth of the speed tracking [rad/s].
        ramp_s: Reference ramp-in time [s].
        torque_limit_nm: Clamp of each wheel torque [N·m].
        seed: PRBS seed.
    """

    v_mean_m_s: float = 0.3
    v_sines: tuple[tuple[float, float, float], ...] = ((0.12, 0.13, 0.0), (0.08, 0.41, 1.0))
    w_mean_rad_s: float = 1.2
    w_sines: tuple[tuple[float, float, float], ...] = ((0.5, 0.09, 0.5), (0.3, 0.37, 2.0))
    prbs_v_dot_m_s2: float = 0.3
    prbs_w_dot_rad_s2: float = 1.0
    prbs_hold_s: float = 0.05
    bandwidth_rad_s: float = 4.0
    ramp_s: float = 2.0
    torque_limit_nm: float = 10.0
    seed: int = 1234


def profile_for_world(world: str) -> ExcitationProfile:
    """The documented default profile: ``twil`` as above; ``twil_wam`` gentler.

    Arm forward, COM 0.7 m high: |v_dot| <~ 0.5 m/s^2 and v omega <~ 0.7 m/s^2 keep it far from
    tipping.
    """
    if world == "twil_wam":
        return ExcitationProfile(
            v_mean_m_s=0.25,
            v_sines=((0.1, 0.13, 0.0), (0.05, 0.41, 1.0)),
            w_mean_rad_s=1.0,
            w_sines=((0.4, 0.09, 0.5), (0.2, 0.37, 2.0)),
            prbs_v_dot_m_s2=0.2,
            prbs_w_dot_rad_s2=0.8,
            bandwidth_rad_s=3.0,
            prbs_hold_s=0.2,
        )
    return ExcitationProfile()


class WheelExcitation:
    """The torque law of :class:`ExcitationProfile` for one base.

    Args:
        profile: The excitation parameters.
        k7_nominal: Nominal K7 (gain scaling only).
        k8_nominal: Nominal K8 (gain scaling only).
    """

    def __init__(self, profile: ExcitationProfile, k7_nominal: float, k8_nominal: float) -> None:
        self.profile = profile
        self.k7 = float(k7_nominal)
        self.k8 = float(k8_nominal)
        rng = np.random.default_rng(profile.seed)
        self._signs = np.where(rng.random((1 << 16, 2)) < 0.5, -1.0, 1.0)

    def reference(self, t_s: float) -> tuple[float, float]:
        """(v_ref [m/s], omega_ref [rad/s]) at time t."""
        p = self.profile
        ramp = min(max(t_s / p.ramp_s, 0.0), 1.0) if p.ramp_s > 0 else 1.0
        v = p.v_mean_m_s + sum(a * math.sin(2 * math.pi * f * t_s + ph) for a, f, ph in p.v_sines)
        w = p.w_mean_rad_s + sum(a * math.sin(2 * math.pi * f * t_s + ph) for a, f, ph in p.w_sines)
        return ramp * v, ramp * w

    def prbs(self, t_s: float) -> tuple[float, float]:
        """(d_sum [m/s^2], d_diff [rad/s^2]) at time t."""
        p = self.profile
        i = int(t_s / p.prbs_hold_s) % len(self._signs)
        s = self._signs[i]
        return float(s[0]) * p.prbs_v_dot_m_s2, float(s[1]) * p.prbs_w_dot_rad_s2

    def torques(self, t_s: float, v_m_s: float, omega_rad_s: float) -> tuple[float, float]:
        """(tau_right, tau_left) [N·m] for the state at time t."""
        p = self.profile
        v_ref, w_ref = self.reference(t_s)
        d_sum, d_diff = self.prbs(t_s) if t_s >= p.ramp_s else (0.0, 0.0)
        tau_sum = ((v_ref - v_m_s) * p.bandwidth_rad_s + d_sum) / self.k7
        tau_diff = ((w_ref - omega_rad_s) * p.bandwidth_rad_s + d_diff) / self.k8
        lim = p.torque_limit_nm
        tr = min(max(0.5 * (tau_sum + tau_diff), -lim), lim)
        tl = min(max(0.5 * (tau_sum - tau_diff), -lim), lim)
        return tr, tl
