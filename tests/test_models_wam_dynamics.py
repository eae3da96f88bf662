"""Lagrange–Euler dynamics of the WAM (thesis §2.4) against Pinocchio on robots/wam.urdf."""

from __future__ import annotations

import numpy as np
import pytest

from mobman.models import wam
from mobman.models.wam_pinocchio import WamPinocchioModel


@pytest.fixture(scope="module")
def pinocchio_model() -> WamPinocchioModel:
    return WamPinocchioModel()


def _random_states(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1234)
    q = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD, size=(n, 7))
    qd = rng.uniform(-wam.VELOCITY_LIMITS_RAD_S, wam.VELOCITY_LIMITS_RAD_S, size=(n, 7))
    return q, qd


def test_le_mass_matrix_equals_pinocchio_crba(pinocchio_model: WamPinocchioModel) -> None:
    """Lagrange–Euler D(q) (eq. 187) equals Pinocchio's CRBA at 100 random q (1e-8)."""
    for q, qd in zip(*_random_states(100)):
        d_matrix, _, _ = wam.lagrange_euler_dynamics(q, qd)
        np.testing.assert_allclose(d_matrix, pinocchio_model.mass_matrix(q), rtol=0, atol=1e-8)


def test_le_velocity_terms_equal_pinocchio_nle_minus_gravity(
    pinocchio_model: WamPinocchioModel,
) -> None:
    """Lagrange–Euler h(q, q̇) (eq. 188) equals nonLinearEffects − gravity at 100 random states (1e-8)."""
    for q, qd in zip(*_random_states(100)):
        _, h, _ = wam.lagrange_euler_dynamics(q, qd)
        expected = pinocchio_model.nonlinear_effects(q, qd) - pinocchio_model.gravity(q)
        np.testing.assert_allclose(h, expected, rtol=0, atol=1e-8)


def test_le_gravity_equals_pinocchio_gravity(pinocchio_model: WamPinocchioModel) -> None:
    """Lagrange–Euler c(q) (eq. 189) equals Pinocchio's generalized gravity at 100 random q (1e-8)."""
    for q, qd in zip(*_random_states(100)):
        _, _, c = wam.lagrange_euler_dynamics(q, qd)
        np.testing.assert_allclose(c, pinocchio_model.gravity(q), rtol=0, atol=1e-8)


def test_separate_le_functions_match_combined() -> None:
    """lagrange_euler_mass_matrix/velocity_terms/gravity return the parts of lagrange_euler_dynamics."""
    q, qd = (x[0] for x in _random_states(1))
    d_matrix, h, c = wam.lagrange_euler_dynamics(q, qd)
    np.testing.assert_array_equal(wam.lagrange_euler_mass_matrix(q), d_matrix)
    np.testing.assert_array_equal(wam.lagrange_euler_velocity_terms(q, qd), h)
    np.testing.assert_array_equal(wam.lagrange_euler_gravity(q), c)


def test_vectorised_le_equals_term_by_term_sums() -> None:
    """The factored (vectorised) D, h, c equal the literal U_ij/U_ijk sums of (181)–(189)."""
    for q, qd in zip(*_random_states(3)):
        for fast, literal in zip(
            wam.lagrange_euler_dynamics(q, qd), wam.lagrange_euler_dynamics_literal(q, qd)
        ):
            np.testing.assert_allclose(fast, literal, rtol=0, atol=1e-12)


def test_le_velocity_terms_are_quadratic_in_qd() -> None:
    """h(q, s·q̇) = s²·h(q, q̇) (eq. 188 is a quadratic form in q̇)."""
    q, qd = (x[0] for x in _random_states(1))
    np.testing.assert_allclose(
        wam.lagrange_euler_velocity_terms(q, 3.0 * qd),
        9.0 * wam.lagrange_euler_velocity_terms(q, qd),
        atol=1e-12,
    )


def test_mass_matrix_is_symmetric_positive_definite() -> None:
    """D(q) is symmetric with all eigenvalues > 0 at 100 random q."""
    for q, _ in zip(*_random_states(100)):
        d_matrix = wam.lagrange_euler_mass_matrix(q)
        np.testing.assert_array_equal(d_matrix, d_matrix.T)
        assert np.linalg.eigvalsh(d_matrix).min() > 1e-6


def test_d_dot_minus_two_c_is_skew_symmetric(pinocchio_model: WamPinocchioModel) -> None:
    """Ḋ − 2C is skew (Ḋ: central difference of LE D along q̇; C: Pinocchio computeCoriolisMatrix)."""
    step = 1e-6
    for q, qd in zip(*_random_states(20)):
        d_dot = (
            wam.lagrange_euler_mass_matrix(q + step * qd)
            - wam.lagrange_euler_mass_matrix(q - step * qd)
        ) / (2 * step)
        coriolis = pinocchio_model.coriolis_matrix(q, qd)
        n_matrix = d_dot - 2.0 * coriolis
        np.testing.assert_allclose(n_matrix + n_matrix.T, 0.0, atol=1e-7)


def test_coriolis_matrix_times_qd_is_le_velocity_terms(pinocchio_model: WamPinocchioModel) -> None:
    """Pinocchio's C(q, q̇)·q̇ equals the Lagrange–Euler h(q, q̇) (1e-8)."""
    for q, qd in zip(*_random_states(20)):
        np.testing.assert_allclose(
            pinocchio_model.coriolis_matrix(q, qd) @ qd,
            wam.lagrange_euler_velocity_terms(q, qd),
            atol=1e-8,
        )


def test_rnea_is_mass_matrix_times_qdd_plus_nle(pinocchio_model: WamPinocchioModel) -> None:
    """Pinocchio rnea(q, q̇, q̈) = M q̈ + h + g, with M, h, g from the Lagrange–Euler model."""
    rng = np.random.default_rng(1234)
    for q, qd in zip(*_random_states(20)):
        qdd = rng.uniform(-5.0, 5.0, size=7)
        d_matrix, h, c = wam.lagrange_euler_dynamics(q, qd)
        np.testing.assert_allclose(
            pinocchio_model.rnea(q, qd, qdd), d_matrix @ qdd + h + c, atol=1e-8
        )


def test_gravity_torque_is_gradient_of_potential_energy() -> None:
    """c(q) = ∂P/∂q with P = −Σ m gᵀ p_com (central differences of the DH COM positions)."""
    q = wam.INITIAL.copy()

    def potential(qq: np.ndarray) -> float:
        frames = wam.joint_frames(qq)[1:]
        coms = np.einsum("jab,jb->ja", frames[:, :3, :3], wam.LINK_COMS_IN_DH_M) + frames[:, :3, 3]
        return float(-np.sum(wam.LINK_MASSES_KG * (coms @ wam.GRAVITY_IN_SHOULDER_M_S2)))

    step = 1e-6
    gradient = np.array(
        [(potential(q + step * e) - potential(q - step * e)) / (2 * step) for e in np.eye(7)]
    )
    np.testing.assert_allclose(wam.lagrange_euler_gravity(q), gradient, atol=1e-7)


def test_joint2_holding_torque_at_initial_pose(pinocchio_model: WamPinocchioModel) -> None:
    """At INITIAL the joint-2 holding torque is about −21 N·m (the dynamics check of mobman.models.wam), same in both models.

    Sign: q2 > 0 tilts the arm towards +x0 about z1 = +y0, gravity pulls it further that way, so the
    torque that holds it is negative: c2 = −9.81·Σ_{j≥2} m_j x_j (x_j the COM abscissae in frame 0).
    """
    q = wam.INITIAL
    c = wam.lagrange_euler_gravity(q)
    frames = wam.joint_frames(q)
    np.testing.assert_allclose(
        frames[1][:3, 2], [0.0, 1.0, 0.0], atol=1e-15
    )  # joint-2 axis z1 = +y0
    coms = np.einsum("jab,jb->ja", frames[1:, :3, :3], wam.LINK_COMS_IN_DH_M) + frames[1:, :3, 3]
    statics = -9.81 * float(np.sum(wam.LINK_MASSES_KG[1:] * coms[1:, 0]))
    assert c[1] == pytest.approx(statics, abs=1e-9)
    assert c[1] == pytest.approx(-21.0, abs=0.5)
    assert pinocchio_model.gravity(q)[1] == pytest.approx(c[1], abs=1e-9)
