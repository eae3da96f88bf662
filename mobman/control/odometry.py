"""Wheel odometry of a differential-drive base (Twil), by exact arc integration.

Between two samples the wheels turned by Δφr, Δφl; assuming constant wheel speeds over the
interval the axle centre moves along a circular arc (eqs. (113)–(114) integrated exactly, the
formula in :mod:`mobman.models.differential_drive`, :func:`~mobman.models.differential_drive.wheel_arc_step`).
The pose is in the ``odom`` frame: where the base was when the odometry was started, unless given.
"""

from __future__ import annotations

from mobman.models.differential_drive import wheel_arc_step, wheel_speeds_to_u

__all__ = ["Odometry"]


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
            self.x_m, self.y_m, self.theta_rad = wheel_arc_step(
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
        self.v_m_s, self.omega_rad_s = wheel_speeds_to_u(
            phi_dot_right_rad_s, phi_dot_left_rad_s, self.radius_m, self.half_track_m
        )
        return self.x_m, self.y_m, self.theta_rad
