"""Synthetic Twil joint states for the identification tests (not a test module)."""

from __future__ import annotations

import numpy as np

from mobman import ROBOTS_DIR
from mobman.ident.estimator import JointStateRecord
from mobman.models.differential_drive import u_to_wheel_speeds
from mobman.models.twil import TwilParameters, twil_parameters_from_urdf

ROBOTS = ROBOTS_DIR
NAMES = ("twil_castor_swivel_joint", "twil_wheel_right_joint", "twil_wheel_left_joint")
PERIOD_NS = 1_000_000


#: The synthetic states' type (the identifier's own plain record).
State = JointStateRecord


def twil_model() -> TwilParameters:
    """The Twil model from robots/twil.urdf."""
    return twil_parameters_from_urdf(ROBOTS / "twil.urdf")


def exciting_torques(n: int, rng: np.random.Generator, hold: int = 50) -> np.ndarray:
    """(n, 2) torques (tau_r, tau_l).

    PRBS-like random levels held ``hold`` ticks, plus feedback-free mean zero; amplitudes about 1
    N·m.
    """
    levels = rng.uniform(-1.0, 1.0, size=(n // hold + 1, 2))
    return np.repeat(levels, hold, axis=0)[:n]


def simulate(
    p: TwilParameters,
    torques: np.ndarray,
    rng: np.random.Generator,
    noise_rad_s: float = 0.0,
    u0: tuple[float, float] = (0.2, 1.0),
    substeps: int = 2,
) -> list[State]:
    """States of the K-model driven by ``torques`` (tau of row k applied over tick k-1 -> k), integrated with RK4; wheel velocities with Gaussian noise [rad/s]."""
    dt = PERIOD_NS * 1e-9 / substeps
    u = np.array(u0, dtype=float)
    phi = np.zeros(2)
    states = []
    tau_prev = np.zeros(2)
    for k in range(len(torques)):
        if k > 0:
            tau = torques[k - 1]
            for _ in range(substeps):
                k1 = p.acceleration(u, tau)
                k2 = p.acceleration(u + 0.5 * dt * k1, tau)
                k3 = p.acceleration(u + 0.5 * dt * k2, tau)
                k4 = p.acceleration(u + dt * k3, tau)
                u = u + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                phi = phi + dt * np.array(u_to_wheel_speeds(u[0], u[1], p.radius_m, p.half_track_m))
            tau_prev = tau
        wheels = np.array(
            u_to_wheel_speeds(u[0], u[1], p.radius_m, p.half_track_m)
        ) + noise_rad_s * rng.standard_normal(2)
        states.append(
            State(
                k,
                k * PERIOD_NS,
                NAMES,
                (0.0, float(phi[0]), float(phi[1])),
                (0.0, float(wheels[0]), float(wheels[1])),
                (0.0, float(tau_prev[0]), float(tau_prev[1])),
            )
        )
    return states
