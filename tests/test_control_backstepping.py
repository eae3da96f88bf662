"""Non-smooth backstepping of the Twil base (thesis 3.2.2-3.2.4) on the pure (v, omega) model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobman.control.backstepping import (
    BacksteppingGains,
    NonSmoothBacksteppingController,
    backstepping_law,
    goal_frame_coordinates,
    nonsmooth_velocity,
    nonsmooth_velocity_rate,
    polar_coordinates,
    singular_ball_law,
)
from mobman.control.interface import JointStateView
from mobman.control.linearization import model_acceleration
from mobman.models.differential_drive import u_to_wheel_speeds
from mobman.msgs.types import BaseGoal

DT_S = 1e-3


class TwilPlant:
    """Unicycle kinematics + Twil (v, omega) dynamics (240), RK4 with torques held over a step."""

    def __init__(self, controller: NonSmoothBacksteppingController) -> None:
        self.r, self.b, self.k = controller.radius_m, controller.half_track_m, controller.model
        self.s = [0.0] * 7  # x, y, theta, v, omega, phi_right, phi_left
        self.names = controller.joints

    def state(self, t_s: float) -> JointStateView:
        x = self.s
        speeds = np.array(u_to_wheel_speeds(x[3], x[4], self.r, self.b))
        return JointStateView(
            self.names, np.array([x[5], x[6]]), speeds, np.zeros(2), stamp_ns=int(t_s * 1e9)
        )

    def _f(self, y: list[float], tau: np.ndarray) -> list[float]:
        _, _, th, v, w, _, _ = y
        a1, a2 = model_acceleration(v, w, float(tau[0]), float(tau[1]), self.k)
        return [
            v * math.cos(th),
            v * math.sin(th),
            w,
            a1,
            a2,
            *u_to_wheel_speeds(v, w, self.r, self.b),
        ]

    def step(self, tau: np.ndarray, dt: float) -> None:
        s = self.s
        k1 = self._f(s, tau)
        k2 = self._f([a + 0.5 * dt * d for a, d in zip(s, k1)], tau)
        k3 = self._f([a + 0.5 * dt * d for a, d in zip(s, k2)], tau)
        k4 = self._f([a + dt * d for a, d in zip(s, k3)], tau)
        self.s = [
            a + dt / 6.0 * (p + 2 * q + 2 * r + w) for a, p, q, r, w in zip(s, k1, k2, k3, k4)
        ]


def closed_loop(
    goal: tuple[float, float, float], t_end_s: float, params: dict | None = None
) -> tuple[TwilPlant, dict[str, np.ndarray]]:
    controller = NonSmoothBacksteppingController("bs")
    controller.configure(params or {})
    plant = TwilPlant(controller)
    controller.activate(plant.state(0.0))
    reference = BaseGoal(x_m=goal[0], y_m=goal[1], theta_rad=goal[2])
    names = ("V1", "e", "eta1", "eta2", "u1", "u2")
    log: dict[str, list[float]] = {n: [] for n in names}
    t = 0.0
    for tick in range(int(round(t_end_s / DT_S))):
        result = controller.update(tick, t, DT_S, plant.state(t), reference if tick == 0 else None)
        assert result.ok, result.error
        status = controller.status()
        for n in names:
            log[n].append(status[n])
        plant.step(result.efforts, DT_S)
        t += DT_S
    return plant, {n: np.array(v) for n, v in log.items()}


GOALS = [(1.0, 1.0, math.pi / 2), (-1.0, 0.5, 0.0), (0.0, 0.0, math.pi), (0.0, 1.0, 0.0)]


@pytest.mark.parametrize("goal", GOALS)
def test_backstepping_reaches_goal_within_30_s(goal: tuple[float, float, float]) -> None:
    """From (0, 0, 0) the closed loop ends within 2 cm and 2 degrees of the goal pose in 30 s."""
    plant, _ = closed_loop(goal, 30.0)
    xb1, xb2, xb3 = goal_frame_coordinates(plant.s[0], plant.s[1], plant.s[2], *goal)
    assert math.hypot(xb1, xb2) < 0.02
    assert abs(xb3) < math.radians(2.0)


def test_backstepping_u_converges_to_eta() -> None:
    """Along the closed loop the velocities u converge to the non-smooth law eta (backstepping)."""
    _, log = closed_loop(GOALS[0], 20.0, {"goal_tolerance_m": 0.0, "goal_tolerance_rad": 0.0})
    gap = np.hypot(log["u1"] - log["eta1"], log["u2"] - log["eta2"])
    assert gap[0] > 1.0  # starts far from eta ...
    assert gap[-1] < 1e-3 * gap[0]  # ... and ends on it


@pytest.mark.parametrize("goal", GOALS)
def test_backstepping_lyapunov_never_increases(goal: tuple[float, float, float]) -> None:
    """V1 (228) is non-increasing at every 1 ms sample.

    Tolerance 1e-12 of V1(0): rounding, the zero-order hold and the tiny step when the singular ball
    is entered.
    """
    _, log = closed_loop(goal, 15.0, {"goal_tolerance_m": 0.0, "goal_tolerance_rad": 0.0})
    v1 = log["V1"]
    assert v1[0] > 0.0
    assert np.max(np.diff(v1)) <= 1e-12 * v1[0]
    assert v1[-1] < 1e-3 * v1[0]


def _unicycle(pose: np.ndarray, u: tuple[float, float], dt: float) -> np.ndarray:
    x, y, th = pose
    return np.array([x + u[0] * math.cos(th) * dt, y + u[0] * math.sin(th) * dt, th + u[1] * dt])


def test_eta_dot_chain_rule_matches_finite_differences() -> None:
    """eta_dot from the chain rule equals the central difference of eta along the kinematics."""
    rng = np.random.default_rng(1234)
    gains = BacksteppingGains()
    goal = (0.3, -0.2, 0.4)
    for _ in range(200):
        pose = np.array([*rng.uniform(-2.0, 2.0, 2), rng.uniform(-math.pi, math.pi)])
        u = (float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-2.0, 2.0)))
        e, psi, alpha = polar_coordinates(*goal_frame_coordinates(*pose, *goal))
        if e < 0.05:
            continue
        h = 1e-6

        def eta_at(dt: float, pose=pose, u=u, psi=psi, alpha=alpha) -> np.ndarray:
            # exact flow of the unicycle with constant u over dt (arc)
            x, y, th = pose
            if abs(u[1]) > 1e-12:
                p = np.array(
                    [
                        x + u[0] / u[1] * (math.sin(th + u[1] * dt) - math.sin(th)),
                        y - u[0] / u[1] * (math.cos(th + u[1] * dt) - math.cos(th)),
                        th + u[1] * dt,
                    ]
                )
            else:
                p = _unicycle(pose, u, dt)
            ee, pp, aa = polar_coordinates(*goal_frame_coordinates(*p, *goal), psi, alpha)
            return np.array(nonsmooth_velocity(ee, pp, aa, gains))

        fd = (eta_at(h) - eta_at(-h)) / (2 * h)
        chain = np.array(nonsmooth_velocity_rate(e, psi, alpha, u[0], u[1], gains))
        np.testing.assert_allclose(chain, fd, rtol=1e-5, atol=1e-5)


def test_law_is_finite_and_continuous_at_small_alpha_and_e() -> None:
    """The law is finite at alpha = 0 and e = 0, and continuous as alpha -> 0 and (inside the singular ball) as e -> 0."""
    rng = np.random.default_rng(1234)
    gains = BacksteppingGains()
    for _ in range(50):
        e, psi = float(rng.uniform(0.01, 2.0)), float(rng.uniform(-2.0, 2.0))
        u1, u2 = (float(v) for v in rng.uniform(-1.0, 1.0, 2))
        at_zero = backstepping_law(e, psi, 0.0, u1, u2, gains)
        values = np.array([getattr(at_zero, f) for f in at_zero.__slots__])
        assert np.all(np.isfinite(values))
        for delta in (1e-3, 1e-5, 1e-7, 1e-9):
            near = backstepping_law(e, psi, delta, u1, u2, gains)
            assert abs(near.v1 - at_zero.v1) < 1e3 * delta / e
            assert abs(near.v2 - at_zero.v2) < 1e3 * delta
        # inside the ball (Cartesian form): continuous in the position error, smooth through 0
        heading, direction = (
            float(rng.uniform(-math.pi, math.pi)),
            float(rng.uniform(-math.pi, math.pi)),
        )
        at_goal = singular_ball_law(0.0, 0.0, heading, u1, u2, gains)
        for r in (1e-4, 1e-6, 1e-8):
            near = singular_ball_law(
                r * math.cos(direction), r * math.sin(direction), heading, u1, u2, gains
            )
            assert abs(near.v1 - at_goal.v1) < 10.0 * r
            assert abs(near.v2 - at_goal.v2) < 10.0 * r
    # the exact law with e = 0 (1/e taken as 0) is still finite
    assert all(math.isfinite(v) for v in (backstepping_law(0.0, 0.3, 0.2, 0.1, 0.1, gains).v1,))


def test_controller_at_goal_commands_finite_zero_effort() -> None:
    """Activated at rest exactly on its goal, the controller commands finite (zero) torques."""
    controller = NonSmoothBacksteppingController("bs")
    controller.configure({})
    state = JointStateView(controller.joints, np.array([0.3, -0.2]), np.zeros(2), np.zeros(2))
    controller.activate(state)
    for tick in range(5):
        result = controller.update(tick, tick * DT_S, DT_S, state)
        assert result.ok and np.all(np.isfinite(result.efforts))
        np.testing.assert_allclose(result.efforts, 0.0, atol=1e-12)


README_GOAL = (-0.5, -1.2, -2.0)


def test_unbounded_law_asks_for_more_deceleration_than_the_castor_allows() -> None:
    """Without a bound, the law's v̇ on the way to the README goal goes below −0.5 m/s² (the bound below is not idle)."""
    _, log = closed_loop(README_GOAL, 3.0)
    assert np.diff(log["u1"]).min() / DT_S < -0.5


def test_min_linear_acceleration_bounds_the_commanded_v_dot() -> None:
    """With min_linear_acceleration_m_s2 = −0.5, the pure-model base's v̇ never goes below −0.5 m/s²."""
    _, log = closed_loop(README_GOAL, 30.0, {"min_linear_acceleration_m_s2": -0.5})
    # 1e-4: the torque is held over the 1 ms step while ω (and so K5·ω²) moves a little
    assert np.diff(log["u1"]).min() / DT_S >= -0.5 - 1e-4


def test_min_linear_acceleration_must_be_negative() -> None:
    """A bound of zero or above is refused at configure time (it would forbid braking)."""
    controller = NonSmoothBacksteppingController("bs")
    with pytest.raises(Exception) as info:
        controller.configure({"min_linear_acceleration_m_s2": 0.2})
    assert "min_linear_acceleration_m_s2" in str(info.value)
