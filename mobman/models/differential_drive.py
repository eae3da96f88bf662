"""Differential-drive kinematics: wheel speeds ↔ (v, ω), heading wrap and dead reckoning.

One home for what the Twil's controllers, identifier, host odometry and models all use.

* u = (v, ω): v [m/s] is the forward speed of the centre of the wheel axle, ω [rad/s] the yaw
  rate (counter-clockwise seen from above); r [m] is the wheel radius and b [m] half the wheel
  separation (the Twil's sign conventions, :mod:`mobman.models.twil`).
* Wheel speeds from u, eqs. (115)–(116): φ̇_r = (v + b ω) / r, φ̇_l = (v − b ω) / r; and back,
  eqs. (113)–(114): v = r (φ̇_r + φ̇_l) / 2, ω = r (φ̇_r − φ̇_l) / (2 b).
* Dead reckoning: with (v, ω) constant over a step the axle centre moves along a circular arc,
  the exact integral of the pose kinematics (91) ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω:

      x += Δs · cos(θ + Δθ/2) · sinc(Δθ/2),   y += Δs · sin(θ + Δθ/2) · sinc(Δθ/2),   θ += Δθ

  with Δs = v Δt, Δθ = ω Δt (or, from wheel increments, Δs and Δθ of (113)–(114) applied to
  Δφ_r, Δφ_l) and sinc(z) = sin z / z (→ 1 at z = 0, so straight motion needs no special case).

Pure standard library and numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "wrap_angle",
    "wrap_angles",
    "wheel_speeds_to_u",
    "u_to_wheel_speeds",
    "arc_step",
    "wheel_arc_step",
    "integrate_pose",
]

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle_rad: float) -> float:
    """The angle in (−π, π] [rad] equal to ``angle_rad`` modulo 2π.

    Args:
        angle_rad: Any angle [rad].

    Returns:
        The wrapped angle [rad]; +π stays +π, −π becomes +π.
    """
    w = math.fmod(angle_rad + math.pi, _TWO_PI)
    if w <= 0.0:
        w += _TWO_PI
    return w - math.pi


def wrap_angles(angle_rad: ArrayLike) -> NDArray[np.float64]:
    """:func:`wrap_angle` element-wise: angles in (−π, π] [rad].

    Args:
        angle_rad: Angles [rad], any shape.

    Returns:
        The wrapped angles [rad], the same shape, as float64.
    """
    a = np.asarray(angle_rad, dtype=float)
    w = np.fmod(a + math.pi, _TWO_PI)
    w = np.where(w <= 0.0, w + _TWO_PI, w)
    return w - math.pi


def wheel_speeds_to_u(
    phi_dot_right_rad_s: float, phi_dot_left_rad_s: float, radius_m: float, half_track_m: float
) -> tuple[float, float]:
    """(v [m/s], ω [rad/s]) from the wheel speeds, eqs. (113)–(114).

    Args:
        phi_dot_right_rad_s: Right wheel speed φ̇_r [rad/s] (or an increment Δφ_r [rad]).
        phi_dot_left_rad_s: Left wheel speed φ̇_l [rad/s] (or Δφ_l [rad]).
        radius_m: Wheel radius r [m].
        half_track_m: Half the wheel separation b [m].

    Returns:
        (v, ω); from increments, (Δs [m], Δθ [rad]).
    """
    return (
        0.5 * radius_m * (phi_dot_right_rad_s + phi_dot_left_rad_s),
        0.5 * radius_m * (phi_dot_right_rad_s - phi_dot_left_rad_s) / half_track_m,
    )


def u_to_wheel_speeds(
    v_m_s: float, omega_rad_s: float, radius_m: float, half_track_m: float
) -> tuple[float, float]:
    """(φ̇_r, φ̇_l) [rad/s] from (v [m/s], ω [rad/s]), eqs. (115)–(116).

    Args:
        v_m_s: Forward speed v of the axle centre [m/s].
        omega_rad_s: Yaw rate ω [rad/s].
        radius_m: Wheel radius r [m].
        half_track_m: Half the wheel separation b [m].

    Returns:
        (right, left) wheel speeds [rad/s].
    """
    return (
        (v_m_s + half_track_m * omega_rad_s) / radius_m,
        (v_m_s - half_track_m * omega_rad_s) / radius_m,
    )


def _sinc(z: float) -> float:
    if abs(z) < 1e-4:
        return 1.0 - z * z / 6.0
    return math.sin(z) / z


def arc_step(
    x_m: float, y_m: float, theta_rad: float, ds_m: float, dtheta_rad: float
) -> tuple[float, float, float]:
    """The pose after an arc of length ``ds_m`` turning by ``dtheta_rad`` (exact (91)).

    Args:
        x_m: Start x of the axle centre [m].
        y_m: Start y [m].
        theta_rad: Start heading θ [rad] (not wrapped).
        ds_m: Arc length travelled Δs [m] (v Δt).
        dtheta_rad: Heading change Δθ [rad] (ω Δt).

    Returns:
        (x [m], y [m], θ [rad]) at the end, in the frame of the start pose; θ is not wrapped.
    """
    k = ds_m * _sinc(0.5 * dtheta_rad)
    mid = theta_rad + 0.5 * dtheta_rad
    return x_m + k * math.cos(mid), y_m + k * math.sin(mid), theta_rad + dtheta_rad


def wheel_arc_step(
    x_m: float,
    y_m: float,
    theta_rad: float,
    dphi_right_rad: float,
    dphi_left_rad: float,
    radius_m: float,
    half_track_m: float,
) -> tuple[float, float, float]:
    """Dead reckoning: the pose after wheel increments, constant wheel speeds in between.

    Args:
        x_m: Start x of the axle centre [m].
        y_m: Start y [m].
        theta_rad: Start heading θ [rad].
        dphi_right_rad: Right wheel rotation Δφ_r over the step [rad].
        dphi_left_rad: Left wheel rotation Δφ_l [rad].
        radius_m: Wheel radius r [m].
        half_track_m: Half the wheel separation b [m].

    Returns:
        (x [m], y [m], θ [rad]) after the step (θ not wrapped).
    """
    ds, dth = wheel_speeds_to_u(dphi_right_rad, dphi_left_rad, radius_m, half_track_m)
    return arc_step(x_m, y_m, theta_rad, ds, dth)


def integrate_pose(
    pose: ArrayLike, v_m_s: float, omega_rad_s: float, dt_s: float
) -> NDArray[np.float64]:
    """Exact integration of (91) over ``dt_s`` with constant (v, ω): an arc of a circle.

    Args:
        pose: (x [m], y [m], θ [rad]).
        v_m_s: Forward speed v [m/s].
        omega_rad_s: Yaw rate ω [rad/s].
        dt_s: Duration [s] (may be negative: integrates backwards).

    Returns:
        The new pose (x, y, θ) as an array (θ not wrapped).
    """
    p = np.asarray(pose, dtype=float)
    return np.array(
        arc_step(float(p[0]), float(p[1]), float(p[2]), v_m_s * dt_s, omega_rad_s * dt_s)
    )
