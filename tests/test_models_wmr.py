"""Generic wheeled-mobile-robot model (mobman.models.wmr, thesis §2.2)."""

from __future__ import annotations

import numpy as np
import pytest

from mobman import ROBOTS_DIR
from mobman.errors import ModelError
from mobman.models.wmr import (
    Wheel,
    WheeledBase,
    WheelType,
    load_base,
    wheel_plane_directions,
    wheel_positions,
)

WHEELS = ROBOTS_DIR / "wheels"
TABLE_1 = {
    "twil": (2, 0),
    "omni3": (3, 0),
    "steer_castors": (2, 1),
    "car": (1, 1),
    "two_steer": (1, 2),
}
#: Bases whose steering rates zeta may be chosen freely (the car's coordination law is not modelled).
FREE = ("twil", "omni3", "steer_castors", "two_steer")


@pytest.mark.parametrize("name", sorted(TABLE_1))
def test_classification_reproduces_table_1(name: str) -> None:
    """(delta_m, delta_s) of each example base is its class of Table 1."""
    cls = load_base(WHEELS / f"{name}.yaml").mobility()
    assert (cls.delta_m, cls.delta_s) == TABLE_1[name]


@pytest.mark.parametrize("name", sorted(TABLE_1))
def test_sigma_spans_null_space_of_c1_star(name: str) -> None:
    """Sigma has delta_m independent columns and C1* Sigma = 0."""
    base = load_base(WHEELS / f"{name}.yaml")
    sigma = base.sigma()
    c1s = base.c1_star()
    assert sigma.shape == (3, base.mobility().delta_m)
    assert np.linalg.matrix_rank(sigma) == sigma.shape[1]
    if c1s.size:
        assert np.allclose(c1s @ sigma, 0.0, atol=1e-12)


def test_twil_sigma_is_the_thesis_choice() -> None:
    """For Twil, Sigma is the matrix of eq. (89)."""
    sigma = load_base(WHEELS / "twil.yaml").sigma()
    assert np.allclose(sigma, [[1, 0], [0, 0], [0, 1]], atol=1e-12)


def test_non_coaxial_fixed_wheels_rejected() -> None:
    """Two fixed wheels on different axles cannot move: a ModelError with a hint."""
    wheels = (Wheel(WheelType.FIXED, 0.0, 0.2, 0.0), Wheel(WheelType.FIXED, np.pi / 2, 0.2, 0.3))
    with pytest.raises(ModelError) as err:
        WheeledBase(wheels).mobility()
    assert err.value.hint


def _rk4(base: WheeledBase, q: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    def f(x):
        return base.configuration_model(x) @ u

    k1 = f(q)
    k2 = f(q + 0.5 * dt * k1)
    k3 = f(q + 0.5 * dt * k2)
    k4 = f(q + dt * k3)
    return q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("name", FREE)
def test_integrated_motion_satisfies_rolling_and_sliding_geometrically(name: str) -> None:
    """Along q_dot = S(q) u with random inputs, every wheel centre's velocity (finite differences of its geometric position) rolls without slipping and does not slide."""
    rng = np.random.default_rng(1234)
    base = load_base(WHEELS / f"{name}.yaml")
    q = np.zeros(base.n_q)
    q[3 : 3 + base.n_c] = base.beta_c0
    q[3 + base.n_c : 3 + base.n_c + base.n_o] = base.beta_o0
    dt, n_u = 2.5e-4, base.configuration_model(q).shape[1]
    dm = base.mobility().delta_m
    traj = [q]
    for k in range(2400):
        if k % 400 == 0:
            u = np.concatenate([rng.uniform(-0.5, 0.5, dm), rng.uniform(-0.3, 0.3, n_u - dm)])
        traj.append(_rk4(base, traj[-1], u, dt))
    worst = 0.0
    radii = {i: base.wheels[i] for i in base.rolling}
    for k in [
        k for k in range(1, len(traj) - 1) if k % 400 in (100, 200, 300)
    ]:  # not across input switches
        qk = traj[k]
        vel = (wheel_positions(base, traj[k + 1]) - wheel_positions(base, traj[k - 1])) / (2 * dt)
        dphi = (base.split_q(traj[k + 1])[3] - base.split_q(traj[k - 1])[3]) / (2 * dt)
        xw = wheel_plane_directions(base, qk)
        for j, i in enumerate(base.rolling):
            w = radii[i]
            if w.kind is WheelType.SWEDISH:
                psi = np.arctan2(xw[i, 1], xw[i, 0]) + w.gamma_rad
                rolling = (
                    vel[i] @ [np.cos(psi), np.sin(psi)] - w.radius_m * np.cos(w.gamma_rad) * dphi[j]
                )
                worst = max(worst, abs(rolling))
            else:
                rolling = vel[i] @ xw[i] - w.radius_m * dphi[j]
                sliding = vel[i] @ [-xw[i, 1], xw[i, 0]]
                worst = max(worst, abs(rolling), abs(sliding))
    assert worst < 5e-6  # central differences over dt = 0.25 ms: O(dt^2) truncation only


@pytest.mark.parametrize("name", FREE)
def test_thesis_constraint_residuals_vanish_on_s_q_u(name: str) -> None:
    """The constraint matrices (36)-(37) annihilate q_dot = S(q) u at random configurations."""
    rng = np.random.default_rng(1234)
    base = load_base(WHEELS / f"{name}.yaml")
    for _ in range(20):
        q = np.zeros(base.n_q)
        q[:3] = rng.uniform(-1, 1, 3)
        q[3 : 3 + base.n_c] = base.beta_c0 + rng.uniform(-0.2, 0.2, base.n_c)
        q[3 + base.n_c : 3 + base.n_c + base.n_o] = rng.uniform(-np.pi, np.pi, base.n_o)
        s = base.configuration_model(q)
        u = rng.normal(size=s.shape[1])
        assert np.allclose(base.constraint_residuals(q, s @ u), 0.0, atol=1e-12)


def test_dynamics_conserve_power() -> None:
    """With castor dynamics, d/dt of the kinetic energy equals the wheel power tau . phi_dot.

    Along H u_dot + f = G tau (checks f against the mass matrix).
    """
    from mobman.models.twil import generic_base, twil_parameters_from_urdf

    urdf = ROBOTS_DIR / "twil.urdf"
    base = generic_base(twil_parameters_from_urdf(urdf), castor_dynamics=True)
    rng = np.random.default_rng(1234)
    for _ in range(5):
        q = np.zeros(base.n_q)
        q[2:4] = rng.uniform(-np.pi, np.pi, 2)
        u = rng.uniform(-1, 1, 2)
        tau = np.array([*rng.uniform(-2, 2, 2), 0.0])
        dyn = base.configuration_dynamics(q, u)
        u_dot = dyn.acceleration(tau)

        def energy(qq, uu):
            return (
                0.5
                * (base.configuration_model(qq) @ uu)
                @ base.mass_matrix(qq)
                @ (base.configuration_model(qq) @ uu)
            )

        h = 1e-6
        q_dot = base.configuration_model(q) @ u
        de = (energy(q + h * q_dot, u + h * u_dot) - energy(q - h * q_dot, u - h * u_dot)) / (2 * h)
        power = tau @ q_dot[3 + base.n_o :]
        assert de == pytest.approx(power, rel=1e-6, abs=1e-8)
