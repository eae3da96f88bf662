"""Recursive least squares (thesis 253-256 with the corrected covariance update)."""

from __future__ import annotations

import numpy as np
import pytest

from mobman.errors import ModelError
from mobman.ident.rls import RecursiveLeastSquares


def _data(
    n: int, p: int, sigma: float, seed: int = 1234
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    theta = rng.normal(size=p)
    phi = rng.normal(size=(n, p))
    y = phi @ theta + sigma * rng.standard_normal(n)
    return theta, phi, y


def test_rls_equals_regularised_batch_least_squares() -> None:
    """After n updates, theta and P equal the batch solution (P0^-1 + Phi^T Phi)^-1 (P0^-1 theta0 + Phi^T y)."""
    _, phi, y = _data(300, 3, 0.1)
    theta0 = np.array([0.5, -0.2, 1.0])
    p0 = 10.0
    rls = RecursiveLeastSquares(3, theta0, p0)
    for f, yy in zip(phi, y):
        rls.update(f, yy)
    info = np.eye(3) / p0 + phi.T @ phi
    p_batch = np.linalg.inv(info)
    theta_batch = p_batch @ (theta0 / p0 + phi.T @ y)
    np.testing.assert_allclose(rls.theta, theta_batch, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rls.P, p_batch, rtol=1e-8, atol=1e-14)


def test_covariance_update_keeps_p_symmetric_positive_definite() -> None:
    """P stays exactly symmetric and positive definite over many badly scaled updates."""
    rng = np.random.default_rng(1234)
    rls = RecursiveLeastSquares(2, p0=1e8)
    for _ in range(5000):
        f = rng.normal(size=2) * np.array([1e-3, 1e2])
        rls.update(f, float(rng.normal()))
        assert np.array_equal(rls.P, rls.P.T)
    assert np.linalg.eigvalsh(rls.P).min() > 0


def test_corrected_update_differs_from_the_printed_one() -> None:
    """The printed (256) with theta^T in place of phi^T would give a different P: ours is (I - K phi^T) P."""
    rls = RecursiveLeastSquares(2, theta0=(2.0, -1.0), p0=1.0)
    phi = np.array([1.0, 3.0])
    p_before = rls.P.copy()
    step = rls.update(phi, 1.0)
    expected = (np.eye(2) - np.outer(step.gain, phi)) @ p_before
    np.testing.assert_allclose(rls.P, 0.5 * (expected + expected.T), rtol=1e-14)
    printed = (np.eye(2) - np.outer(step.gain, [2.0, -1.0])) @ p_before
    assert not np.allclose(rls.P, printed)


def test_noise_variance_and_covariance_match_batch_residuals() -> None:
    """sigma_hat^2 equals the batch residual variance (large P0) and sigma^2 P covers the true error."""
    theta, phi, y = _data(2000, 2, 0.05)
    rls = RecursiveLeastSquares(2, p0=1e9)
    for f, yy in zip(phi, y):
        rls.update(f, yy)
    theta_ls, res, *_ = np.linalg.lstsq(phi, y, rcond=None)
    np.testing.assert_allclose(rls.noise_variance, res[0] / (2000 - 2), rtol=1e-6)
    assert np.all(np.abs(rls.theta - theta) < 4 * rls.std())


def test_forgetting_factor_tracks_a_parameter_change() -> None:
    """With lambda < 1 the estimate follows a step in the true parameters; with lambda = 1 it lags."""
    rng = np.random.default_rng(1234)
    a, b = np.array([1.0, 2.0]), np.array([-1.0, 0.5])
    fast, slow = RecursiveLeastSquares(2, forgetting=0.99), RecursiveLeastSquares(2)
    for k in range(4000):
        f = rng.normal(size=2)
        y = f @ (a if k < 2000 else b)
        fast.update(f, y)
        slow.update(f, y)
    assert np.abs(fast.theta - b).max() < 1e-6
    assert np.abs(slow.theta - b).max() > 0.3


def test_reset_returns_to_the_initial_estimate() -> None:
    """reset() restores theta0 and P0 and clears the counters."""
    rls = RecursiveLeastSquares(2, theta0=(1.0, 2.0), p0=(3.0, 4.0))
    rls.update((1.0, 1.0), 5.0)
    rls.reset()
    assert (
        rls.theta.tolist() == [1.0, 2.0]
        and np.array_equal(rls.P, np.diag([3.0, 4.0]))
        and rls.updates == 0
    )


@pytest.mark.parametrize(
    "kwargs", [{"forgetting": 0.0}, {"forgetting": 1.5}, {"p0": -1.0}, {"theta0": (1.0,)}]
)
def test_bad_settings_raise_model_error(kwargs: dict) -> None:
    """Invalid lambda, P0 or theta0 raise ModelError with a hint."""
    with pytest.raises(ModelError) as info:
        RecursiveLeastSquares(2, **kwargs)
    assert info.value.hint
