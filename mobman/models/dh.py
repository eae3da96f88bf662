"""Standard Denavit–Hartenberg transforms (thesis §2.3.1, eqs. 124–129).

A DH row (a, α, d) and a joint angle θ give the homogeneous transform from frame i to frame i−1:

    ⁱ⁻¹Tᵢ = Rz(θ) · Tz(d) · Tx(a) · Rx(α)          (eq. 128)

Only revolute joints are needed for the WAM; the prismatic case would swap the roles of θ and d.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DHRow", "dh_transform", "dh_transforms", "chain_frames", "invert_transform"]


class DHRow(NamedTuple):
    """One row of a standard DH table (revolute joint; θ is the joint variable).

    Attributes:
        a: Link length along xᵢ [m].
        alpha: Link twist about xᵢ [rad].
        d: Link offset along zᵢ₋₁ [m].
    """

    a: float
    alpha: float
    d: float


def dh_transform(theta: float, a: float, alpha: float, d: float) -> NDArray[np.float64]:
    """Transform ⁱ⁻¹Tᵢ = Rz(θ)Tz(d)Tx(a)Rx(α) of one standard DH row (eq. 128).

    Args:
        theta: Joint angle θᵢ [rad].
        a: Link length aᵢ [m].
        alpha: Link twist αᵢ [rad].
        d: Link offset dᵢ [m].

    Returns:
        4×4 homogeneous transform taking frame-i coordinates to frame-(i−1) coordinates.
    """
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -ca * st, sa * st, a * ct],
            [st, ca * ct, -sa * ct, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_transforms(
    theta: ArrayLike,
    a: ArrayLike,
    alpha: ArrayLike,
    d: ArrayLike,
    out: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """All n link transforms ⁱ⁻¹Tᵢ of a chain at once (eq. 128, vectorised).

    Args:
        theta: Joint angles, shape (n,) [rad].
        a: Link lengths, shape (n,) [m].
        alpha: Link twists, shape (n,) [rad].
        d: Link offsets, shape (n,) [m].
        out: Optional (n, 4, 4) array to write into (avoids an allocation on hot paths).

    Returns:
        Array (n, 4, 4); entry i−1 is ⁱ⁻¹Tᵢ.
    """
    theta = np.asarray(theta, dtype=float)
    a = np.asarray(a, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    d = np.asarray(d, dtype=float)
    n = theta.shape[0]
    if out is None:
        out = np.zeros((n, 4, 4))
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    out[:, 0, 0] = ct
    out[:, 0, 1] = -ca * st
    out[:, 0, 2] = sa * st
    out[:, 0, 3] = a * ct
    out[:, 1, 0] = st
    out[:, 1, 1] = ca * ct
    out[:, 1, 2] = -sa * ct
    out[:, 1, 3] = a * st
    out[:, 2, 0] = 0.0
    out[:, 2, 1] = sa
    out[:, 2, 2] = ca
    out[:, 2, 3] = d
    out[:, 3, :3] = 0.0
    out[:, 3, 3] = 1.0
    return out


def chain_frames(link_transforms: NDArray[np.float64]) -> NDArray[np.float64]:
    """Compose link transforms into the frames of the chain relative to frame 0 (eq. 130).

    Args:
        link_transforms: Array (n, 4, 4) of ⁱ⁻¹Tᵢ, i = 1..n.

    Returns:
        Array (n+1, 4, 4); entry i is ⁰Tᵢ (entry 0 is the identity).
    """
    n = link_transforms.shape[0]
    frames = np.empty((n + 1, 4, 4))
    frames[0] = np.eye(4)
    for i in range(n):
        np.matmul(frames[i], link_transforms[i], out=frames[i + 1])
    return frames


def invert_transform(transform: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of a homogeneous transform, using Rᵀ (eq. 129 is the DH special case).

    Args:
        transform: 4×4 homogeneous transform (rotation part orthonormal).

    Returns:
        The 4×4 inverse transform.
    """
    inverse = np.eye(4)
    rotation_t = transform[:3, :3].T
    inverse[:3, :3] = rotation_t
    inverse[:3, 3] = -rotation_t @ transform[:3, 3]
    return inverse
