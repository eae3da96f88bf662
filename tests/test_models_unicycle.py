"""The analytic path of commanded accelerations (mobman.models.unicycle) against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from mobman.models.unicycle import (
    commanded_path,
    constant_acceleration_curvature_1_m,
    constant_acceleration_radius_m,
)

T_S = np.arange(0.0, 5.0005, 0.001)


def test_constant_velocities_give_the_closed_form_circle() -> None:
    """A = 0, constant (v, ω): the arc x0 + R(sin(θ0+ωt) − sin θ0), y0 − R(cos(θ0+ωt) − cos θ0), R = v/ω."""
    v, w, th0 = 0.5, 0.8, 0.3
    p = commanded_path(T_S, 0.0, 0.0, x0_m=1.0, y0_m=2.0, theta0_rad=th0, v0_m_s=v, omega0_rad_s=w)
    r = v / w
    np.testing.assert_allclose(p.x_m, 1.0 + r * (np.sin(th0 + w * T_S) - np.sin(th0)), atol=1e-10)
    np.testing.assert_allclose(p.y_m, 2.0 - r * (np.cos(th0 + w * T_S) - np.cos(th0)), atol=1e-10)
    np.testing.assert_allclose(p.theta_rad, th0 + w * T_S, atol=1e-12)
    np.testing.assert_allclose(p.v_m_s, v)


def test_from_rest_the_path_is_an_arc_of_radius_a1_over_a2() -> None:
    """u(0) = 0, constant a: on the circle of radius a1/a2 through the start, θ = a2 t²/2, arc length a1 t²/2."""
    a1, a2 = 0.075, 0.0375
    p = commanded_path(T_S, a1, a2)
    r = constant_acceleration_radius_m(a1, a2)
    assert r == pytest.approx(2.0) and constant_acceleration_curvature_1_m(a1, a2) == pytest.approx(
        0.5
    )
    np.testing.assert_allclose(np.hypot(p.x_m, p.y_m - r), r, atol=1e-10)
    np.testing.assert_allclose(p.theta_rad, 0.5 * a2 * T_S**2, atol=1e-12)
    np.testing.assert_allclose(p.omega_rad_s, a2 * T_S, atol=1e-12)
    np.testing.assert_allclose(
        r * p.theta_rad[-1], 0.5 * a1 * T_S[-1] ** 2, rtol=1e-12
    )  # arc length
    np.testing.assert_allclose(p.x_m[-1], r * np.sin(p.theta_rad[-1]), atol=1e-10)


def test_straight_line_and_turn_in_place() -> None:
    """a2 = 0: x = a1 t²/2 on the x axis (radius None, curvature 0); a1 = 0: stays at the start (radius 0)."""
    line = commanded_path(T_S, 0.075, 0.0)
    np.testing.assert_allclose(line.x_m, 0.0375 * T_S**2, atol=1e-12)
    np.testing.assert_allclose(line.y_m, 0.0, atol=1e-15)
    assert (
        constant_acceleration_radius_m(0.075, 0.0) is None
        and constant_acceleration_curvature_1_m(0.075, 0.0) == 0.0
    )
    turn = commanded_path(T_S, 0.0, 0.075, x0_m=0.3, theta0_rad=1.0)
    np.testing.assert_allclose(turn.x_m, 0.3)
    np.testing.assert_allclose(turn.theta_rad, 1.0 + 0.0375 * T_S**2, atol=1e-12)
    assert (
        constant_acceleration_radius_m(0.0, 0.075) == 0.0
        and constant_acceleration_curvature_1_m(0.0, 0.075) is None
    )


def test_commands_start_at_t0_and_may_vary() -> None:
    """Before t0 the state is held; a piecewise-constant command integrates to piecewise-linear velocities."""
    t = np.arange(0.0, 2.0005, 0.001)
    a1 = np.where(t < 1.0, 0.2, -0.2)
    p = commanded_path(t, a1, 0.0, t0_s=0.5)
    assert np.all(p.x_m[t <= 0.5] == 0.0) and np.all(p.v_m_s[t <= 0.5] == 0.0)
    np.testing.assert_allclose(p.v_m_s[t >= 1.0], 0.1 - 0.2 * (t[t >= 1.0] - 1.0), atol=1e-12)
    # x: 0.5·0.2·0.5² up to 1 s, then 0.1·τ − 0.1·τ²
    tau = t[t >= 1.0] - 1.0
    np.testing.assert_allclose(p.x_m[t >= 1.0], 0.025 + 0.1 * tau - 0.1 * tau**2, atol=1e-12)
    with pytest.raises(ValueError):
        commanded_path(t[::-1], 0.1, 0.0)
