"""Twil (v, omega) model (mobman.models.twil) against the generic WMR dynamic model."""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pytest

from mobman import ROBOTS_DIR
from mobman.models.twil import ARM_INITIAL_Q, generic_base, twil_parameters_from_urdf

ROBOTS = ROBOTS_DIR
CASES = [
    ("twil.urdf", None),
    ("twil_wam.urdf", ARM_INITIAL_Q),
    ("twil_wam.urdf", (0.0, -2.0, 0.0, 3.1, 0.0, 0.0, 0.0)),
]


def _k_from_generic(urdf: str, arm_q: tuple[float, ...] | None) -> dict[str, float]:
    # The K-form assumes no lateral COM offset (twil_wam has 2.6 mm): the generic model gets the same.
    p0 = twil_parameters_from_urdf(ROBOTS / urdf, arm_q)
    p = dataclasses.replace(
        p0,
        com_y_m=0.0,
        body_inertia_z_kgm2=p0.body_inertia_z_kgm2 + p0.body_mass_kg * p0.com_y_m**2,
    )
    base = generic_base(p)
    q = np.zeros(base.n_q)
    q[3] = np.pi / 2

    def accel(u, tau):
        return base.configuration_dynamics(q, np.asarray(u, float)).acceleration(np.r_[tau, 0.0])

    k7, k8 = accel([0, 0], [1.0, 0.0])
    k5 = accel([0, 1], [0.0, 0.0])[0]
    k6 = accel([1, 1], [0.0, 0.0])[1]
    r, b = p.radius_m, p.half_track_m
    t = np.array([[r / 2, r / 2], [r / (2 * b), -r / (2 * b)]])  # u = T nu, nu = wheel speeds

    def nu_dot(nu):
        return np.linalg.solve(t, accel(t @ nu, [0.0, 0.0]))

    k3, k4 = nu_dot(
        np.array([1.0, 0.0])
    )  # nu = (1, 0): [phi_r^2 - phi_r phi_l, phi_l^2 - ...] = (1, 0)
    k1, k2 = np.linalg.solve(t, accel([0, 0], [1.0, 0.0]))
    return {"K1": k1, "K2": k2, "K3": k3, "K4": k4, "K5": k5, "K6": k6, "K7": k7, "K8": k8}


@pytest.mark.parametrize(("urdf", "arm_q"), CASES)
def test_k_constants_equal_generic_wmr_model(urdf: str, arm_q: tuple[float, ...] | None) -> None:
    """K1...K8 of mobman.models.twil equal those of the numerically derived generic model."""
    p = twil_parameters_from_urdf(ROBOTS / urdf, arm_q)
    generic = _k_from_generic(urdf, arm_q)
    for name, value in generic.items():
        assert getattr(p, name) == pytest.approx(value, rel=1e-6, abs=1e-9), name


def test_generic_model_matches_k_form_at_random_states() -> None:
    """u_dot = -f(u) + G tau equals the generic model's H^-1 (G tau - f) at random (u, tau)."""
    rng = np.random.default_rng(1234)
    p = twil_parameters_from_urdf(ROBOTS / "twil.urdf")
    base = generic_base(p)
    for _ in range(10):
        q = np.zeros(base.n_q)
        q[2], q[3] = rng.uniform(-np.pi, np.pi, 2)
        u, tau = rng.uniform(-1, 1, 2), rng.uniform(-3, 3, 2)
        generic = base.configuration_dynamics(q, u).acceleration(np.r_[tau, 0.0])
        assert np.allclose(p.acceleration(u, tau), generic, rtol=1e-6, atol=1e-9)


def test_linearizing_inverse_inverts_g() -> None:
    """G^-1 of (196) is the inverse of G, and tau = G^-1 (a + f(u)) gives u_dot = a."""
    p = twil_parameters_from_urdf(ROBOTS / "twil.urdf")
    assert np.allclose(p.G_inv @ p.G, np.eye(2))
    u, a = np.array([0.4, -0.7]), np.array([0.075, 0.2])
    assert np.allclose(p.acceleration(u, p.linearizing_torque(u, a)), a)


def test_positive_torques_drive_forward_and_right_turns_left() -> None:
    """Sign convention: equal positive torques accelerate forward, tau_r > tau_l turns left."""
    p = twil_parameters_from_urdf(ROBOTS / "twil.urdf")
    assert p.acceleration(np.zeros(2), np.array([1.0, 1.0]))[0] > 0
    assert p.acceleration(np.zeros(2), np.array([1.0, -1.0]))[1] > 0


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROBOTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


def test_twil_urdf_is_regenerated_identically() -> None:
    """robots/twil.urdf is what robots/make_twil_urdf.py writes."""
    assert _load_script("make_twil_urdf").build_urdf() == (ROBOTS / "twil.urdf").read_text(
        encoding="utf-8"
    )


def test_twil_wam_urdf_is_regenerated_identically() -> None:
    """robots/twil_wam.urdf is what robots/make_twil_wam_urdf.py composes from the two inputs."""
    assert _load_script("make_twil_wam_urdf").build_urdf() == (ROBOTS / "twil_wam.urdf").read_text(
        encoding="utf-8"
    )


def test_urdf_lumping_matches_assumed_totals() -> None:
    """The lumped body's mass is every non-drive-wheel mass of the generator's parameters."""
    gen = _load_script("make_twil_urdf")
    v = gen.value
    p = twil_parameters_from_urdf(ROBOTS / "twil.urdf")
    expected = sum(
        v(k)
        for k in (
            "chassis_mass",
            "battery_mass",
            "cpu_mass",
            "castor_wheel_mass",
            "castor_fork_mass",
        )
    )
    assert p.body_mass_kg == pytest.approx(expected)
    assert p.radius_m == v("wheel_radius_r") and p.half_track_m == pytest.approx(v("half_track_b"))
