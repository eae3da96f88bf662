"""Wheel odometry of a differential-drive base (Twil), by exact arc integration.

Between two samples the wheels turned by Δφr, Δφl; assuming constant wheel speeds over the
interval the axle centre moves along a circular arc (eqs. (113)–(114) integrated exactly):

    Δs = r (Δφr + Δφl) / 2,   Δθ = r (Δφr − Δφl) / (2 b)
    x += Δs · cos(θ + Δθ/2) · sinc(Δθ/2),   y += Δs · sin(θ + Δθ/2) · sinc(Δθ/2),   θ += Δθ

with sinc(z) = sin z / z (→ 1 at z = 0, so straight motion needs no special case). The pose is
in the ``odom`` frame: where the base was when the odometry was started, unless given.
"""

from __future__ import annotations

import math

__all__ = ["Odometry", "arc_step"]


def _sinc(z: float) -> float:
    if abs(z) < 1e-4:
        return 1.0 - z * z / 6.0
    return math.sin(z) / z


def arc_step(
    x_m: float,
    y_m: float,
    theta_rad: float,
    dphi_right_rad: float,
    dphi_left_rad: float,
    radius_m: float,
    half_track_m: float,
) -> tuple[float, float, float]:
    """New pose (x [m], y [m], θ [rad]) after wheel increments, constant-curvature arc."""
    ds = 0.5 * radius_m * (dphi_right_rad + dphi_left_rad)
    dth = 0.5 * radius_m * (dphi_right_rad - dphi_left_rad) / half_track_m
    k = ds * _sinc(0.5 * dth)
    mid = theta_rad + 0.5 * dth
    return x_m + k * math.cos(mid), y_m + k * math.sin(mid), theta_rad + dth


class Odometry:
    """Integrates wheel angles into the base pose (x, y, θ) in the odom frame.

    Args:
        radius_m: Wheel radius r [m].
        half_track_m: Half the wheel separation b [m].

    θ is not wrapped (it counts turns); :attr:`pose` gives it as integrated.
    """

    __slots__ = (
        "radius_m",
        "half_track_m",
        "x_m",
        "y_m",
        "theta_rad",
        "v_m_s",
        "omega_rad_s",
        "_last",
        "stamp_s",
    )

    def __init__(self, radius_m: float, half_track_m: float) -> None:
        self.radius_m = radius_m
        self.half_track_m = half_track_m
        self.x_m = 0.0
        self.y_m = 0.0
        self.theta_rad = 0.0
        self.v_m_s = 0.0
        self.omega_rad_s = 0.0
        self.stamp_s = 0.0
        self._last: tuple[float, float] | None = None

    @property
    def started(self) -> bool:
        """Whether wheel angles have been latched."""
        return self._last is not None

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], θ [rad]) in the odom frame."""
        return self.x_m, self.y_m, self.theta_rad

    def reset(
        self,
        phi_right_rad: float,
        phi_left_rad: float,
        pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        stamp_s: float = 0.0,
    ) -> None:
        """Latch the wheel angles [rad] and set the pose (default: the odom origin)."""
        self._last = (phi_right_rad, phi_left_rad)
        self.x_m, self.y_m, self.theta_rad = pose
        self.v_m_s = self.omega_rad_s = 0.0
        self.stamp_s = stamp_s

    def resync(self, phi_right_rad: float, phi_left_rad: float) -> None:
        """Latch new wheel angles keeping the pose (motion in between is not integrated)."""
        self._last = (phi_right_rad, phi_left_rad)

    def update(
        self,
        phi_right_rad: float,
        phi_left_rad: float,
        phi_dot_right_rad_s: float = 0.0,
        phi_dot_left_rad_s: float = 0.0,
        stamp_s: float = 0.0,
    ) -> tuple[float, float, float]:
        """Integrate to the new wheel angles; returns the pose. Starts (at the origin) if needed.

        The wheel speeds [rad/s] only set :attr:`v_m_s`, :attr:`omega_rad_s` (113)–(114).
        """
        if self._last is None:
            self.reset(phi_right_rad, phi_left_rad, stamp_s=stamp_s)
        else:
            lr, ll = self._last
            self.x_m, self.y_m, self.theta_rad = arc_step(
                self.x_m,
                self.y_m,
                self.theta_rad,
                phi_right_rad - lr,
                phi_left_rad - ll,
                self.radius_m,
                self.half_track_m,
            )
            self._last = (phi_right_rad, phi_left_rad)
            self.stamp_s = stamp_s
        r = self.radius_m
        self.v_m_s = 0.5 * r * (phi_dot_right_rad_s + phi_dot_left_rad_s)
        self.omega_rad_s = 0.5 * r * (phi_dot_right_rad_s - phi_dot_left_rad_s) / self.half_track_m
        return self.x_m, self.y_m, self.theta_rad
