"""Differential-drive kinematics (mobman.models.differential_drive): wrap, (113)-(116), (91)."""

from __future__ import annotations

import math

import numpy as np

from mobman.control.odometry import Odometry
from mobman.models.differential_drive import (
    integrate_pose,
    u_to_wheel_speeds,
    wheel_arc_step,
    wheel_speeds_to_u,
    wrap_angle,
    wrap_angles,
)

RADIUS_M = 0.1
HALF_TRACK_M = 0.161


def test_wrap_angle_lies_in_half_open_interval_and_keeps_the_angle_mod_2pi() -> None:
    """wrap_angle(a) is in (-pi, pi] and differs from a by a whole number of turns."""
    rng = np.random.default_rng(7)
    angles = np.concatenate(
        [rng.uniform(-50.0, 50.0, 2000), [0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi]]
    )
    for a in angles:
        w = wrap_angle(float(a))
        assert -math.pi < w <= math.pi
        turns = (a - w) / (2 * math.pi)
        assert abs(turns - round(turns)) < 1e-9


def test_wrap_angle_keeps_pi_and_maps_minus_pi_to_pi() -> None:
    """The boundary: +pi stays +pi, -pi becomes +pi (the controller's convention)."""
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == math.pi


def test_wrap_angles_is_wrap_angle_element_wise() -> None:
    """The array form gives the scalar form's values, bit for bit."""
    rng = np.random.default_rng(11)
    a = np.concatenate([rng.uniform(-30.0, 30.0, 500), [math.pi, -math.pi, 0.0]])
    assert np.array_equal(wrap_angles(a), np.array([wrap_angle(float(x)) for x in a]))


def test_u_to_wheels_to_u_is_the_identity() -> None:
    """(v, omega) -> wheel speeds (115)-(116) -> (v, omega) (113)-(114) round trip."""
    rng = np.random.default_rng(1234)
    for v, w in rng.normal(size=(100, 2)):
        right, left = u_to_wheel_speeds(v, w, RADIUS_M, HALF_TRACK_M)
        assert np.allclose(wheel_speeds_to_u(right, left, RADIUS_M, HALF_TRACK_M), (v, w))


def test_equal_wheel_speeds_drive_straight_and_right_faster_turns_left() -> None:
    """Sign convention: equal speeds give omega = 0; right faster than left gives omega > 0."""
    v, w = wheel_speeds_to_u(2.0, 2.0, RADIUS_M, HALF_TRACK_M)
    assert v == 2.0 * RADIUS_M and w == 0.0
    assert wheel_speeds_to_u(2.0, 1.0, RADIUS_M, HALF_TRACK_M)[1] > 0.0


def test_exact_pose_integration_matches_fine_euler() -> None:
    """The arc integration of (91) agrees with many small Euler steps."""
    pose = np.array([0.3, -0.2, 0.5])
    v, w, dt = 0.7, 1.3, 0.5
    fine = pose.copy()
    n = 20000
    for _ in range(n):
        fine = fine + dt / n * np.array([v * np.cos(fine[2]), v * np.sin(fine[2]), w])
    assert np.allclose(integrate_pose(pose, v, w, dt), fine, atol=1e-4)


def test_wheel_dead_reckoning_is_the_arc_of_the_wheel_speeds() -> None:
    """wheel_arc_step on increments equals integrate_pose with the matching (v, omega)."""
    rng = np.random.default_rng(3)
    for dphi_r, dphi_l in rng.normal(scale=0.5, size=(50, 2)):
        pose = rng.normal(size=3)
        v, w = wheel_speeds_to_u(dphi_r, dphi_l, RADIUS_M, HALF_TRACK_M)
        got = wheel_arc_step(*pose, dphi_r, dphi_l, RADIUS_M, HALF_TRACK_M)
        assert np.allclose(got, integrate_pose(pose, v, w, 1.0), atol=1e-12)


def test_host_odometry_integrates_with_the_shared_dead_reckoning() -> None:
    """Odometry.update over wheel angles lands where wheel_arc_step steps lead."""
    rng = np.random.default_rng(5)
    odom = Odometry(RADIUS_M, HALF_TRACK_M)
    phi = np.zeros(2)
    odom.update(0.0, 0.0)
    pose = (0.0, 0.0, 0.0)
    for d in rng.normal(scale=0.05, size=(200, 2)):
        phi = phi + d
        odom.update(float(phi[0]), float(phi[1]))
        pose = wheel_arc_step(*pose, float(d[0]), float(d[1]), RADIUS_M, HALF_TRACK_M)
    assert np.allclose(odom.pose, pose, atol=1e-9)
