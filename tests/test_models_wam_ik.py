"""Analytic WAM inverse kinematics (mobman.models.wam_ik), thesis §2.3.3.

Checked against forward kinematics: ``mobman.models.wam.forward_kinematics`` and, independently,
a minimal DH product written here from thesis Table 3 (validated on the forward-kinematics
checks of the :mod:`mobman.models.wam` docstring). The arm angle's definition is checked against Appendix F's printed formula (298)–(301).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from mobman.errors import ModelError, UnreachableError
from mobman.models import wam
from mobman.models import wam_ik as ik
from mobman.models.differential_drive import wrap_angles

N_ROUNDTRIP = 1000
TOL = 1e-9

# Thesis Table 3 (libbarrett wam7w.conf): (a [m], alpha [rad], d [m]); d7 set per call.
_DH_A = (0.0, 0.0, 0.045, -0.045, 0.0, 0.0, 0.0)
_DH_ALPHA = (-math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, 0.0)
_DH_D = (0.0, 0.0, 0.55, 0.0, 0.3, 0.0)
_LOWER = np.array([-2.6, -2.0, -2.8, -0.9, -4.8, -1.6, -2.2])
_UPPER = np.array([2.6, 2.0, 2.8, 3.1, 1.3, 1.6, 2.2])
_L_U = math.hypot(0.55, 0.045)
_L_F = math.hypot(0.3, 0.045)
_PHI_OFF = math.atan(0.045 / 0.55) + math.atan(0.045 / 0.3)


def own_dh_frames(q: np.ndarray, d7: float = 0.06) -> list[np.ndarray]:
    """Frames 0..7 in frame 0 from T_i = Rz(θi)·Tz(di)·Tx(ai)·Rx(αi), written independently."""
    frames = [np.eye(4)]
    for a, alpha, d, theta in zip(_DH_A, _DH_ALPHA, (*_DH_D, d7), q):
        rz = np.eye(4)
        rz[:2, :2] = [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
        tz = np.eye(4)
        tz[2, 3] = d
        tx = np.eye(4)
        tx[0, 3] = a
        rx = np.eye(4)
        rx[1:3, 1:3] = [[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]]
        frames.append(frames[-1] @ rz @ tz @ tx @ rx)
    return frames


def pose_error(q: np.ndarray, target: np.ndarray, d7: float = 0.06) -> tuple[float, float]:
    """(position error [m], max rotation-matrix entry error) of FK(q) against a target pose."""
    pose = wam.forward_kinematics(q, d7)
    return float(np.linalg.norm(pose[:3, 3] - target[:3, 3])), float(
        np.abs(pose[:3, :3] - target[:3, :3]).max()
    )


def wrapped_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest joint difference modulo 2π [rad]."""
    return float(np.abs(wrap_angles(np.asarray(a) - np.asarray(b))).max())


def appendix_f_rotation(p: np.ndarray, p_n: np.ndarray) -> np.ndarray:
    """R_n with p_n ∝ R_n p, literally eqs. (296)–(301)."""
    p1, p2 = p / np.linalg.norm(p), p_n / np.linalg.norm(p_n)
    cos_phi = float(p1 @ p2)
    cross = np.cross(p1, p2)
    sin_phi = float(np.linalg.norm(cross))
    rx, ry, rz = cross / sin_phi
    v = 1.0 - cos_phi
    return np.array(
        [
            [rx * rx * v + cos_phi, rx * ry * v - rz * sin_phi, rx * rz * v + ry * sin_phi],
            [rx * ry * v + rz * sin_phi, ry * ry * v + cos_phi, ry * rz * v - rx * sin_phi],
            [rx * rz * v - ry * sin_phi, ry * rz * v + rx * sin_phi, rz * rz * v + cos_phi],
        ]
    )


def random_q_within_limits(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(_LOWER, _UPPER, size=(n, 7))


@pytest.mark.parametrize(
    ("q", "position"),
    [
        ((0, 0, 0, 0, 0, 0, 0), (0, 0, 0.91)),
        ((0, math.pi / 2, 0, 0, 0, 0, 0), (0.91, 0, 0)),
        ((0, 0, 0, math.pi / 2, 0, 0, 0), (0.405, 0, 0.595)),
        ((0, -2, 0, 3.13, 0, 0, 0), (-0.21245, 0, 0.00633)),
    ],
)
def test_own_dh_helper_matches_the_fk_checks(
    q: tuple[float, ...], position: tuple[float, ...]
) -> None:
    """The test's own DH product reproduces the FK check positions of mobman.models.wam (to 1e-5 m)."""
    np.testing.assert_allclose(own_dh_frames(np.array(q, float))[7][:3, 3], position, atol=1e-5)


def test_wam_fk_agrees_with_own_dh() -> None:
    """mobman.models.wam.forward_kinematics equals the test's own DH product (both d7 values)."""
    rng = np.random.default_rng(1234)
    for q in random_q_within_limits(rng, 50):
        for d7 in (0.06, 0.0609):
            np.testing.assert_allclose(
                wam.forward_kinematics(q, d7), own_dh_frames(q, d7)[7], atol=1e-14
            )


@pytest.fixture(scope="module")
def roundtrip() -> list[tuple[np.ndarray, np.ndarray, list[np.ndarray]]]:
    """(q, FK(q), IK(FK(q), phi=arm_angle(q))) for N_ROUNDTRIP random q within the limits."""
    rng = np.random.default_rng(1234)
    cases = []
    for q in random_q_within_limits(rng, N_ROUNDTRIP):
        target = wam.forward_kinematics(q)
        cases.append((q, target, ik.inverse_kinematics(target, phi=ik.arm_angle(q))))
    return cases


def test_every_solution_reproduces_the_pose(roundtrip: list) -> None:
    """Every returned solution of IK(FK(q), arm_angle(q)) has FK position and rotation error < 1e-9."""
    worst_position, worst_rotation, count = 0.0, 0.0, 0
    for _, target, solutions in roundtrip:
        for solution in solutions:
            position_error, rotation_error = pose_error(solution, target)
            worst_position = max(worst_position, position_error)
            worst_rotation = max(worst_rotation, rotation_error)
            count += 1
    assert count >= N_ROUNDTRIP
    assert worst_position < TOL and worst_rotation < TOL


def test_input_configuration_is_among_the_solutions(roundtrip: list) -> None:
    """For every sampled q, one solution of IK(FK(q), arm_angle(q)) equals q to 1e-9 (mod 2π)."""
    misses = [
        q for q, _, solutions in roundtrip if min(wrapped_distance(s, q) for s in solutions) > TOL
    ]
    assert misses == []


def test_input_configuration_is_among_the_solutions_libbarrett_d7() -> None:
    """The round trip also holds with libbarrett's tool offset d7 = 0.0609 m."""
    rng = np.random.default_rng(1234)
    for q in random_q_within_limits(rng, 100):
        solutions = ik.inverse_kinematics(
            wam.forward_kinematics(q, 0.0609), phi=ik.arm_angle(q, 0.0609), d7=0.0609
        )
        assert min(wrapped_distance(s, q) for s in solutions) < TOL


def test_elbow_point_lies_at_the_arm_angle_on_the_elbow_circle() -> None:
    """Each solution's elbow point (frame-3 origin) is R_nᵀ·C_n(R_C, d_C, φ), with R_n from App. F."""
    rng = np.random.default_rng(1234)
    for q in random_q_within_limits(rng, 200):
        phi = rng.uniform(-math.pi, math.pi)
        target = own_dh_frames(q)[7]
        wrist = target[:3, 3] - 0.06 * target[:3, 2]
        d = float(np.linalg.norm(wrist))
        # Law of cosines in the triangle shoulder-elbow point-wrist centre.
        cos_gamma1 = (d * d + _L_U**2 - _L_F**2) / (2 * d * _L_U)
        elbow_normalised = _L_U * np.array(
            [
                math.sqrt(1 - cos_gamma1**2) * math.cos(phi),
                math.sqrt(1 - cos_gamma1**2) * math.sin(phi),
                cos_gamma1,
            ]
        )
        expected = appendix_f_rotation(wrist, np.array([0.0, 0.0, 1.0])).T @ elbow_normalised
        for solution in ik.inverse_kinematics(target, phi=phi, within_limits=False):
            np.testing.assert_allclose(own_dh_frames(solution)[3][:3, 3], expected, atol=1e-9)


def test_elbow_out_and_elbow_in_both_returned() -> None:
    """At a pose where both are within limits, solutions with θ4 = φ_off ± δ (the |SW| law of mobman.models.wam) are returned."""
    q = np.array([0.3, 0.6, 1.4, 0.9, 0.5, 0.7, -0.3])
    target = wam.forward_kinematics(q)
    wrist = target[:3, 3] - 0.06 * target[:3, 2]
    d = float(np.linalg.norm(wrist))
    delta = math.acos((d * d - _L_U**2 - _L_F**2) / (2 * _L_U * _L_F))
    solutions = ik.inverse_kinematics(target, phi=ik.arm_angle(q))
    theta4 = np.array([s[3] for s in solutions])
    assert np.any(np.abs(theta4 - (_PHI_OFF + delta)) < TOL)
    assert np.any(np.abs(theta4 - (_PHI_OFF - delta)) < TOL)
    for solution in solutions:
        assert max(pose_error(solution, target)) < TOL


def test_unreachable_target_raises_with_distance_and_limit() -> None:
    """A wrist centre 1.0 m from the shoulder raises UnreachableError naming 1.000000 m and 0.855194 m."""
    target = np.eye(4)
    target[:3, 3] = (0.6, 0.0, 0.8 + 0.06)  # wrist centre (0.6, 0, 0.8), |SW| = 1.0
    with pytest.raises(UnreachableError) as info:
        ik.inverse_kinematics(target)
    assert "1.000000" in str(info.value) and "0.855194" in str(info.value)
    assert info.value.data["distance_m"] == pytest.approx(1.0)
    assert info.value.hint


def test_too_close_target_raises() -> None:
    """A wrist centre 0.1 m from the shoulder (inside the folded-arm sphere) raises UnreachableError."""
    target = np.eye(4)
    target[:3, 3] = (0.1, 0.0, 0.06)
    with pytest.raises(UnreachableError, match="0.100000"):
        ik.inverse_kinematics(target)


def test_reachable_target_outside_joint_limits_raises_a_different_error() -> None:
    """A reachable wrist centre below the shoulder (θ2 would exceed ±2) raises UnreachableError about the joint limits."""
    target = np.diag([1.0, -1.0, -1.0, 1.0])
    target[:3, 3] = (0.05, 0.0, -0.8 - 0.06)
    assert len(ik.inverse_kinematics(target, within_limits=False)) > 0
    with pytest.raises(UnreachableError, match="joint limits") as info:
        ik.inverse_kinematics(target)
    assert "reach limit" not in str(info.value)


def test_solutions_respect_the_joint_limits() -> None:
    """With within_limits=True every returned solution lies within the joint limits (± 1e-9 rad)."""
    rng = np.random.default_rng(1234)
    returned = 0
    for _ in range(300):
        q = rng.uniform(-math.pi, math.pi, size=7)
        try:
            solutions = ik.inverse_kinematics(
                wam.forward_kinematics(q), phi=rng.uniform(-math.pi, math.pi)
            )
        except UnreachableError:
            continue
        for solution in solutions:
            assert np.all(solution >= _LOWER - TOL) and np.all(solution <= _UPPER + TOL)
            returned += 1
    assert returned > 0


def test_without_limits_eight_distinct_solutions_reproduce_the_pose() -> None:
    """With within_limits=False a generic target has 8 distinct solutions per arm angle, all exact."""
    rng = np.random.default_rng(1234)
    for q in random_q_within_limits(rng, 50):
        target = wam.forward_kinematics(q)
        solutions = ik.inverse_kinematics(
            target, phi=rng.uniform(-math.pi, math.pi), within_limits=False
        )
        assert len(solutions) == 8
        assert (
            min(wrapped_distance(a, b) for i, a in enumerate(solutions) for b in solutions[i + 1 :])
            > 1e-3
        )
        for solution in solutions:
            assert max(pose_error(solution, target)) < TOL


def _q_with_wrist_centre_above_shoulder() -> np.ndarray:
    """θ2 putting the wrist centre on +z0 at θ4 = 1.0 (θ1 = θ3 = 0), found by root finding."""

    def wrist_x(theta2: float) -> float:
        return float(own_dh_frames(np.array([0, theta2, 0, 1.0, 0, 0, 0]))[5][0, 3])

    return np.array([0.0, brentq(wrist_x, -1.5, 0.0, xtol=1e-15), 0.0, 1.0, 0.2, 0.3, 0.1])


def _q_with_wrist_centre_below_shoulder() -> np.ndarray:
    """θ4 putting the wrist centre on −z0 at θ2 = 2.8 (θ1 = θ3 = 0), found by root finding.

    Within the joint limits the wrist centre stays more than 0.47 rad away from −z0, so this
    configuration is outside the θ2 limit (the test uses within_limits=False).
    """

    def wrist_x(theta4: float) -> float:
        return float(own_dh_frames(np.array([0, 2.8, 0, theta4, 0, 0, 0]))[5][0, 3])

    return np.array([0.0, 2.8, 0.0, brentq(wrist_x, 0.3, 1.3, xtol=1e-15), 0.3, 0.4, 0.5])


@pytest.mark.parametrize(
    "q",
    [
        pytest.param(np.array([0.4, 0.7, -0.3, 1.2, 0.5, 0.0, -0.6]), id="wrist-theta6-zero"),
        pytest.param(np.array([0.4, 0.0, -0.3, 1.2, 0.5, 0.8, -0.6]), id="shoulder-theta2-zero"),
        pytest.param(np.array([0.4, 0.0, -0.3, 1.2, 0.5, 0.0, -0.6]), id="shoulder-and-wrist"),
        pytest.param(np.zeros(7), id="zero"),
        pytest.param(np.array([0.4, 0.7, -0.3, _PHI_OFF, 0.5, 0.8, -0.6]), id="stretched-elbow"),
        pytest.param(_q_with_wrist_centre_above_shoulder(), id="wrist-centre-on-plus-z0"),
        pytest.param(_q_with_wrist_centre_below_shoulder(), id="wrist-centre-on-minus-z0"),
    ],
)
def test_singular_configurations_still_reproduce_the_pose(q: np.ndarray) -> None:
    """At wrist, shoulder, stretched-elbow and ±z0 singularities every solution (no limits) reproduces the pose."""
    target = wam.forward_kinematics(q)
    solutions = ik.inverse_kinematics(target, phi=ik.arm_angle(q), within_limits=False)
    assert len(solutions) >= 4
    for solution in solutions:
        assert max(pose_error(solution, target)) < TOL


@pytest.mark.parametrize(
    "q",
    [
        pytest.param(np.array([0.4, 0.7, -0.3, _PHI_OFF, 0.5, 0.8, -0.6]), id="stretched-elbow"),
        pytest.param(_q_with_wrist_centre_above_shoulder(), id="wrist-centre-on-plus-z0"),
        pytest.param(_q_with_wrist_centre_below_shoulder(), id="wrist-centre-on-minus-z0"),
    ],
)
def test_configuration_recovered_where_only_the_arm_angle_origin_is_special(q: np.ndarray) -> None:
    """With the arm stretched or the wrist centre on the z0 axis, q is still among IK(FK(q), arm_angle(q))."""
    solutions = ik.inverse_kinematics(
        wam.forward_kinematics(q), phi=ik.arm_angle(q), within_limits=False
    )
    assert min(wrapped_distance(s, q) for s in solutions) < 1e-7


def test_default_arm_angle_is_that_of_the_zero_configuration() -> None:
    """phi=None gives the same solutions as phi=arm_angle(zero configuration)."""
    rng = np.random.default_rng(1234)
    reference = ik.arm_angle(np.zeros(7))
    assert reference == pytest.approx(ik.REFERENCE_ARM_ANGLE_RAD, abs=1e-12)
    for q in random_q_within_limits(rng, 20):
        target = wam.forward_kinematics(q)
        default = ik.inverse_kinematics(target, within_limits=False)
        explicit = ik.inverse_kinematics(target, phi=reference, within_limits=False)
        np.testing.assert_allclose(np.array(default), np.array(explicit), atol=1e-12)


def test_arm_angle_is_periodic() -> None:
    """IK at φ and at φ + 2π returns the same solutions."""
    rng = np.random.default_rng(1234)
    for q in random_q_within_limits(rng, 20):
        target = wam.forward_kinematics(q)
        phi = rng.uniform(-math.pi, math.pi)
        a = ik.inverse_kinematics(target, phi=phi, within_limits=False)
        b = ik.inverse_kinematics(target, phi=phi + 2 * math.pi, within_limits=False)
        assert len(a) == len(b)
        assert max(wrapped_distance(x, y) for x, y in zip(a, b)) < 1e-9


def test_malformed_pose_raises_model_error() -> None:
    """A pose that is not a finite 4x4 array raises ModelError."""
    with pytest.raises(ModelError):
        ik.inverse_kinematics(np.eye(3))
