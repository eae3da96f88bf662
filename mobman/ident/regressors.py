"""Regressors of the Twil identification (thesis 3.2.5, eqs. 240-252).

And the differentiator that turns successive joint states into samples (y, phi).

Model (241), (242), with u = (v, omega) and tau = (tau_right, tau_left) (mobman.models.twil):

    v_dot     = K5 omega^2 + K7 (tau_r + tau_l)      -> phi_1 = (omega^2, tau_r + tau_l),  theta_1 = (K5, K7)
    omega_dot = K6 v omega + K8 (tau_r - tau_l)      -> phi_2 = (v omega, tau_r - tau_l), theta_2 = (K6, K8)

u is computed from the wheel joint velocities (113)-(114): v = r (phi_dot_r + phi_dot_l) / 2,
omega = r (phi_dot_r - phi_dot_l) / (2 b).

Differentiator (documented choice). The simulator's JointState of tick k carries the velocities
at the end of the physics steps of tick k-1 and, in its effort field, the torques applied over
those steps (services/sim/world.py: measured effort = effort applied over the last tick). So two
successive states k-1, k give one sample:

    y   = (u(k) - u(k-1)) / T,  T = (stamp(k) - stamp(k-1)) [s]          (243), (248)
    tau = effort of state k (constant over the interval)
    phi evaluated at the interval's midpoint u_m = (u(k-1) + u(k)) / 2

The difference quotient is the exact mean of u_dot over the interval, which the model predicts
to second order in T when its quadratic terms are evaluated at u_m (the thesis evaluates them
at u(k-1), first order; ``at="start"`` reproduces that). No extra filtering: the simulator's
velocities are noise free, and RLS averages what noise there is (a real robot would add a
low-pass filter before differencing; the interface does not change).

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "PARAM_NAMES",
    "linear_regressor",
    "angular_regressor",
    "Sample",
    "sample_from_states",
]

#: Parameter order of the two estimators and of every estimate: theta_1 = (K5, K7), theta_2 = (K6, K8).
PARAM_NAMES = ("K5", "K6", "K7", "K8")


def linear_regressor(v: float, omega: float, tau_right: float, tau_left: float) -> FloatArray:
    """phi_1 of (245): (omega^2, tau_r + tau_l), for theta_1 = (K5, K7)."""
    del v
    return np.array([omega * omega, tau_right + tau_left])


def angular_regressor(v: float, omega: float, tau_right: float, tau_left: float) -> FloatArray:
    """phi_2 of (250): (v omega, tau_r - tau_l), for theta_2 = (K6, K8)."""
    return np.array([v * omega, tau_right - tau_left])


@dataclass(frozen=True, slots=True)
class Sample:
    """One identification sample from two successive states.

    Attributes:
        y1: v_dot estimate [m/s^2] (243).
        y2: omega_dot estimate [rad/s^2] (248).
        phi1: (omega^2, tau_r + tau_l) (245).
        phi2: (v omega, tau_r - tau_l) (250).
        u: (v, omega) at the later state.
    """

    y1: float
    y2: float
    phi1: FloatArray
    phi2: FloatArray
    u: tuple[float, float]


def sample_from_states(
    u_prev: tuple[float, float],
    u_now: tuple[float, float],
    tau_right: float,
    tau_left: float,
    period_s: float,
    at: Literal["midpoint", "start"] = "midpoint",
) -> Sample:
    """The sample (y, phi) of the interval between two states (see the module docstring).

    Args:
        u_prev: (v, omega) of the earlier state.
        u_now: (v, omega) of the later state.
        tau_right: Right wheel torque [N·m] applied over the interval (the later state's effort).
        tau_left: Left wheel torque [N·m] applied over the interval (the later state's effort).
        period_s: Time between the states [s] (> 0).
        at: Where the quadratic regressors are evaluated: the interval's midpoint (default,
            second order) or its start (the thesis's (243), (248)).
    """
    y1 = (u_now[0] - u_prev[0]) / period_s
    y2 = (u_now[1] - u_prev[1]) / period_s
    if at == "midpoint":
        v = 0.5 * (u_prev[0] + u_now[0])
        w = 0.5 * (u_prev[1] + u_now[1])
    else:
        v, w = u_prev
    return Sample(
        y1,
        y2,
        linear_regressor(v, w, tau_right, tau_left),
        angular_regressor(v, w, tau_right, tau_left),
        u_now,
    )
