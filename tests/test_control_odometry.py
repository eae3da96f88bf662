"""Wheel odometry by exact arc integration."""

from __future__ import annotations

import math

import numpy as np

from mobman.control.odometry import Odometry


def test_odometry_is_exact_on_constant_wheel_speeds() -> None:
    """With constant wheel speeds the integrated pose equals the closed-form circular arc."""
    rng = np.random.default_rng(1234)
    r, b = 0.1, 0.161
    for _ in range(20):
        wr, wl = rng.uniform(-10.0, 10.0, 2)
        steps = int(rng.integers(5, 50))
        dt = 0.05
        odo = Odometry(r, b)
        odo.reset(0.0, 0.0)
        for k in range(1, steps + 1):
            odo.update(wr * k * dt, wl * k * dt, wr, wl)
        v, w = r * (wr + wl) / 2, r * (wr - wl) / (2 * b)
        t = steps * dt
        if abs(w) > 1e-9:
            expected = (v / w * math.sin(w * t), v / w * (1 - math.cos(w * t)), w * t)
        else:
            expected = (v * t, 0.0, 0.0)
        np.testing.assert_allclose(odo.pose, expected, atol=1e-9)
        assert math.isclose(odo.v_m_s, v) and math.isclose(odo.omega_rad_s, w)
