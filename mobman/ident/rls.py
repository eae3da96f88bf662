"""Recursive least squares (thesis 3.2.5, eqs. 253-256; AGUIRRE 2007).

For a linear-in-the-parameters model y(n+1) = phi(n)^T theta + e (247), (252):

    y_hat  = phi^T theta_hat                                   (253)
    K      = P phi / (lambda + phi^T P phi)                    (254)
    theta  = theta + K (y - y_hat)                             (255)
    P      = (I - K phi^T) P / lambda                          (256, corrected)

The thesis prints (256) as P = (I - K theta^T) P; the update that makes P the inverse of the
(weighted) information matrix is (I - K phi^T) P (a slip in the text: theta for phi).
P is symmetrised after every update, (P + P^T) / 2, so round-off never makes it asymmetric.
lambda = 1 is the thesis's algorithm; 0 < lambda < 1 discounts old data (forgetting factor).

Covariance. P is not a covariance by itself: with lambda = 1 and P0 = p0 I,
P_n = (p0^-1 I + sum phi phi^T)^-1, and the covariance of theta_hat under white equation
noise of variance sigma^2 is sigma^2 P_n. The estimator keeps the weighted loss
V_n = sum (y - phi^T theta_n)^2 recursively (V += e^2 / (1 + phi^T P phi / lambda) for the a
priori error e, exact for lambda = 1 and the prior term of P0) and reports
sigma_hat^2 = V_n / (n - p) and :meth:`RecursiveLeastSquares.covariance` = sigma_hat^2 P.
The thesis's Table 4 lists diag(P) itself.

Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError

FloatArray = NDArray[np.float64]

__all__ = ["RecursiveLeastSquares", "RlsStep"]


@dataclass(frozen=True, slots=True)
class RlsStep:
    """What one update did.

    Attributes:
        prediction: y_hat = phi^T theta before the update (253).
        error: A priori error y - y_hat.
        gain: K of (254), shape (p,).
    """

    prediction: float
    error: float
    gain: FloatArray


class RecursiveLeastSquares:
    """RLS estimator of p parameters (eqs. 253-256, covariance update corrected).

    Args:
        n_params: Number of parameters p.
        theta0: Initial estimate, shape (p,) (default zeros).
        p0: Initial P: a scalar (P0 = p0 I), a vector (diagonal) or a (p, p) SPD matrix.
            A large P0 means little confidence in theta0 (default 1e6).
        forgetting: Forgetting factor lambda in (0, 1]; 1.0 = the thesis's algorithm.

    Raises:
        ModelError: Bad shapes, a non-positive P0, or lambda outside (0, 1].
    """

    def __init__(
        self,
        n_params: int,
        theta0: ArrayLike | None = None,
        p0: float | ArrayLike = 1e6,
        forgetting: float = 1.0,
    ) -> None:
        if n_params < 1:
            raise ModelError(f"n_params = {n_params}", hint="estimate at least one parameter")
        if not 0.0 < forgetting <= 1.0:
            raise ModelError(
                f"forgetting factor {forgetting} outside (0, 1]",
                hint="use 1.0 (no forgetting) or e.g. 0.999",
            )
        self.n_params = n_params
        self.forgetting = float(forgetting)
        theta = (
            np.zeros(n_params) if theta0 is None else np.array(theta0, dtype=np.float64).reshape(-1)
        )
        if theta.shape != (n_params,) or not np.all(np.isfinite(theta)):
            raise ModelError(
                f"theta0 must be {n_params} finite numbers",
                hint="pass one initial value per parameter",
            )
        p = np.asarray(p0, dtype=np.float64)
        if p.ndim == 0:
            p = float(p) * np.eye(n_params)
        elif p.ndim == 1:
            p = np.diag(p)
        if p.shape != (n_params, n_params) or not np.all(np.isfinite(p)):
            raise ModelError(
                f"P0 must be a scalar, {n_params} values or a {n_params}x{n_params} matrix",
                hint="e.g. p0=1e6",
            )
        p = 0.5 * (p + p.T)
        if np.linalg.eigvalsh(p).min() <= 0.0:
            raise ModelError(
                "P0 is not positive definite", hint="use a positive scalar such as 1e6"
            )
        self._theta0 = theta.copy()
        self._p0 = p.copy()
        self.theta: FloatArray = theta
        self.P: FloatArray = p
        self.updates = 0
        self.loss = 0.0

    def reset(self) -> None:
        """Back to theta0 and P0, no data."""
        self.theta = self._theta0.copy()
        self.P = self._p0.copy()
        self.updates = 0
        self.loss = 0.0

    def update(self, phi: ArrayLike, y: float) -> RlsStep:
        """One RLS step with regressor ``phi`` (p,) and measurement ``y``.

        The caller guards the data (finite, exciting): this method trusts its input.
        """
        phi = np.asarray(phi, dtype=np.float64)
        P = self.P
        lam = self.forgetting
        pphi = P @ phi
        denom = lam + float(phi @ pphi)
        gain = pphi / denom  # (254)
        y_hat = float(phi @ self.theta)  # (253)
        err = float(y) - y_hat
        self.theta = self.theta + gain * err  # (255)
        P = (P - np.outer(gain, pphi)) / lam  # (256) corrected: (I - K phi^T) P = P - K (P phi)^T
        self.P = 0.5 * (P + P.T)
        self.loss = lam * self.loss + err * err * lam / denom
        self.updates += 1
        return RlsStep(y_hat, err, gain)

    @property
    def noise_variance(self) -> float:
        """sigma_hat^2 = V_n / (n - p), the equation-noise variance (nan until n > p)."""
        dof = self.updates - self.n_params
        return self.loss / dof if dof > 0 else float("nan")

    def covariance(self) -> FloatArray:
        """sigma_hat^2 P: the covariance of theta under white equation noise (nan until n > p)."""
        return self.noise_variance * self.P

    def std(self) -> FloatArray:
        """Standard deviations sqrt(diag(sigma_hat^2 P))."""
        return np.sqrt(np.clip(np.diag(self.covariance()), 0.0, None))
