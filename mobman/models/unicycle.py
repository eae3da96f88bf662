"""The path of the linearized base under commanded accelerations (thesis §5.4, eqs. 195–196).

With the feedback linearization (193)–(196) the base obeys u̇ = a: the commanded accelerations
a = (a_v [m/s²], a_ω [rad/s²]) are integrated to u = (v, ω) and the unicycle kinematics
ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω (the pose kinematic model of the Twil, eq. 91) give the path the
base would follow with an exact linearization. :func:`commanded_path` integrates it from an
initial state; the measured ground truth of the scenario is compared with it.

With u(t0) = 0 and constant a, v = a_v τ and ω = a_ω τ (τ = t − t0), so the curvature ω/v = a_ω/a_v
is constant: the path is an arc of the circle of radius a_v/a_ω (thesis Fig. 64, "spiral").

Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "UnicyclePath",
    "commanded_path",
    "constant_acceleration_curvature_1_m",
    "constant_acceleration_radius_m",
]


@dataclass(frozen=True)
class UnicyclePath:
    """A path of the base in the world frame, one row per time.

    Attributes:
        t_s: Times [s] (n,).
        x_m, y_m: Position of ``twil_base_link`` in the world [m] (n,).
        theta_rad: Heading [rad] (n,), counter-clockwise, not wrapped.
        v_m_s: Linear velocity [m/s] (n,).
        omega_rad_s: Angular velocity [rad/s] (n,).
    """

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    theta_rad: FloatArray
    v_m_s: FloatArray
    omega_rad_s: FloatArray


def commanded_path(
    t_s: Sequence[float] | FloatArray,
    a_linear_m_s2: float | Sequence[float] | FloatArray,
    a_angular_rad_s2: float | Sequence[float] | FloatArray,
    *,
    t0_s: float | None = None,
    x0_m: float = 0.0,
    y0_m: float = 0.0,
    theta0_rad: float = 0.0,
    v0_m_s: float = 0.0,
    omega0_rad_s: float = 0.0,
) -> UnicyclePath:
    """Integrate commanded accelerations to velocities and then to the unicycle path (u̇ = a, eq. 195).

    The accelerations are held over each interval [t_i, t_{i+1}) (zero-order hold, as a controller
    running at the tick holds its reference), so v, ω and θ are exact (piecewise linear and
    quadratic in t); x and y are integrated by Simpson's rule on each interval (error O(h⁵) per
    interval: below 1e-9 m over 5 s at 1 ms).

    Args:
        t_s: Non-decreasing times [s] at which the path is wanted (n,).
        a_linear_m_s2: Commanded v̇ [m/s²]: a constant or one value per time (n,).
        a_angular_rad_s2: Commanded ω̇ [rad/s²]: a constant or one value per time (n,).
        t0_s: When the commands start [s] (default ``t_s[0]``); before it the state is held at
            the initial one.
        x0_m: Initial x of ``twil_base_link`` in the world at ``t0_s`` [m].
        y0_m: Initial y of ``twil_base_link`` in the world at ``t0_s`` [m].
        theta0_rad: Initial heading at ``t0_s`` [rad].
        v0_m_s: Initial linear velocity at ``t0_s`` [m/s].
        omega0_rad_s: Initial angular velocity at ``t0_s`` [rad/s].

    Returns:
        The path at ``t_s``.

    Raises:
        ValueError: Times decreasing, or an acceleration array of the wrong length.
    """
    t = np.asarray(t_s, dtype=np.float64).reshape(-1)
    n = t.size
    if n and np.any(np.diff(t) < 0):
        raise ValueError("t_s must be non-decreasing")
    a1 = np.broadcast_to(np.asarray(a_linear_m_s2, dtype=np.float64), (n,))
    a2 = np.broadcast_to(np.asarray(a_angular_rad_s2, dtype=np.float64), (n,))
    if n == 0:
        return UnicyclePath(t, *(np.empty(0) for _ in range(5)))
    start_s = float(t[0]) if t0_s is None else float(t0_s)
    # interval i = [t_i, t_{i+1}): moving part h_i after the start, command of its first sample
    # after the start (the one of t_{i+1} for the interval the start falls in)
    h = np.maximum(t[1:] - np.maximum(t[:-1], start_s), 0.0)
    before = t[:-1] < start_s
    acc_v = np.where(before, a1[1:], a1[:-1])
    acc_w = np.where(before, a2[1:], a2[:-1])
    v = v0_m_s + np.concatenate(([0.0], np.cumsum(acc_v * h)))
    w = omega0_rad_s + np.concatenate(([0.0], np.cumsum(acc_w * h)))
    th = theta0_rad + np.concatenate(([0.0], np.cumsum(w[:-1] * h + 0.5 * acc_w * h * h)))
    dx, dy = np.zeros(n - 1), np.zeros(n - 1)
    for weight, s in ((1.0, 0.0), (4.0, 0.5), (1.0, 1.0)):  # Simpson's rule on each interval
        speed = v[:-1] + acc_v * s * h
        heading = th[:-1] + w[:-1] * s * h + 0.5 * acc_w * (s * h) ** 2
        dx += weight * speed * np.cos(heading)
        dy += weight * speed * np.sin(heading)
    x = x0_m + np.concatenate(([0.0], np.cumsum(h / 6.0 * dx)))
    y = y0_m + np.concatenate(([0.0], np.cumsum(h / 6.0 * dy)))
    return UnicyclePath(t, x, y, th, v, w)


def constant_acceleration_radius_m(a_linear_m_s2: float, a_angular_rad_s2: float) -> float | None:
    """Signed radius v/ω = a_v/a_ω [m] of the path from rest under constant accelerations.

    > 0 when it curves left moving forward; 0 for a turn in place; None for a straight line, a_ω =
    0.
    """
    if a_angular_rad_s2 == 0.0:
        return None
    return a_linear_m_s2 / a_angular_rad_s2


def constant_acceleration_curvature_1_m(
    a_linear_m_s2: float, a_angular_rad_s2: float
) -> float | None:
    """Signed curvature ω/v = a_ω/a_v [1/m] of the path from rest under constant accelerations.

    0 for a straight line; None for a turn in place, a_v = 0.
    """
    if a_linear_m_s2 == 0.0:
        return None
    return a_angular_rad_s2 / a_linear_m_s2
