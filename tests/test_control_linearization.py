"""Feedback linearization of the Twil base (thesis 193-196)."""

from __future__ import annotations

import numpy as np

from mobman.control.interface import JointStateView
from mobman.control.linearization import LinearizingController, model_acceleration
from mobman.models.differential_drive import u_to_wheel_speeds
from mobman.msgs.types import BaseAcceleration


def _controller(**params: object) -> LinearizingController:
    c = LinearizingController("lin")
    c.configure({"effort_limits": float("inf"), **params})
    return c


def _state(
    c: LinearizingController, v: float, w: float, phi: tuple[float, float] = (0.0, 0.0)
) -> JointStateView:
    speeds = u_to_wheel_speeds(v, w, c.radius_m, c.half_track_m)
    return JointStateView(c.joints, np.array(phi), np.array(speeds), np.zeros(2))


def test_linearizing_torque_gives_the_reference_acceleration() -> None:
    """With the true model, the commanded torques make u_dot equal the reference at every state."""
    rng = np.random.default_rng(1234)
    c = _controller()
    c.activate(_state(c, 0.0, 0.0))
    for tick in range(100):
        v, w = rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0)
        a = rng.uniform(-2.0, 2.0, 2)
        result = c.update(
            tick,
            tick * 1e-3,
            1e-3,
            _state(c, v, w),
            BaseAcceleration(v_dot_m_s2=a[0], omega_dot_rad_s2=a[1]),
        )
        assert result.ok, result.error
        u_dot = model_acceleration(v, w, result.efforts[0], result.efforts[1], c.model)
        np.testing.assert_allclose(u_dot, a, rtol=1e-12, atol=1e-12)


def test_linearized_closed_loop_integrates_the_reference() -> None:
    """Integrating the model under the controller (1 ms, RK4, torque held) gives u(t) = u0 + a t."""
    c = _controller()
    u = np.array([0.2, -0.5])
    c.activate(_state(c, *u))
    a = np.array([0.075, 0.3])
    ref = BaseAcceleration(v_dot_m_s2=a[0], omega_dot_rad_s2=a[1])
    dt, steps = 1e-3, 3000

    def f(x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.array(model_acceleration(x[0], x[1], tau[0], tau[1], c.model))

    for tick in range(steps):
        tau = c.update(tick, tick * dt, dt, _state(c, *u), ref if tick == 0 else None).efforts
        k1 = f(u, tau)
        k2 = f(u + 0.5 * dt * k1, tau)
        k3 = f(u + 0.5 * dt * k2, tau)
        k4 = f(u + dt * k3, tau)
        u = u + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    expected = np.array([0.2, -0.5]) + a * steps * dt
    np.testing.assert_allclose(u, expected, atol=2e-3 * np.abs(expected).max())


def test_linearizing_clamps_to_effort_limits() -> None:
    """Torques beyond effort_limits are clamped and counted as saturated."""
    c = LinearizingController("lin")
    c.configure({"effort_limits": 0.01})
    c.activate(_state(c, 0.0, 0.0))
    result = c.update(
        0, 0.0, 1e-3, _state(c, 0.0, 0.0), BaseAcceleration(v_dot_m_s2=50.0, omega_dot_rad_s2=0.0)
    )
    assert np.all(np.abs(result.efforts) <= 0.01)
    assert c.status()["saturated"] == 2.0
