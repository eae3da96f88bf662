"""Forward kinematics of the WAM: the DH model against mobman.models.wam's FK checks and Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from mobman.errors import ModelError
from mobman.models import wam
from mobman.models.dh import dh_transform, dh_transforms, invert_transform
from mobman.models.wam_pinocchio import WamPinocchioModel

HALF_PI = np.pi / 2

# The forward-kinematics checks of the mobman.models.wam docstring (tool = DH frame 7 with d7 = 0.06, in the shoulder frame 0).
FK_TABLE = [
    (np.zeros(7), (0.0, 0.0, 0.91), (0.0, 0.0, 0.85)),
    (np.array([0, HALF_PI, 0, 0, 0, 0, 0]), (0.91, 0.0, 0.0), None),
    (np.array([0, 0, 0, HALF_PI, 0, 0, 0]), (0.405, 0.0, 0.595), (0.345, 0.0, 0.595)),
    (np.array([0, -2.0, 0, 3.13, 0, 0, 0]), (-0.21245, 0.0, 0.00633), (-0.26672, 0.0, -0.01927)),
]


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    t = np.eye(4)
    i, j = {"x": (1, 2), "z": (0, 1)}[axis]
    t[i, i], t[i, j], t[j, i], t[j, j] = c, -s, s, c
    return t


def _trans(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


@pytest.fixture(scope="module")
def pinocchio_model() -> WamPinocchioModel:
    return WamPinocchioModel()


def _random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD, size=(n, 7))


def test_dh_transform_is_rz_tz_tx_rx_product() -> None:
    """dh_transform equals the product Rz(θ)Tz(d)Tx(a)Rx(α) of eqs. (124)–(127)."""
    rng = np.random.default_rng(1234)
    for theta, a, alpha, d in rng.uniform(-2.0, 2.0, size=(20, 4)):
        expected = _rot("z", theta) @ _trans(0, 0, d) @ _trans(a, 0, 0) @ _rot("x", alpha)
        np.testing.assert_allclose(dh_transform(theta, a, alpha, d), expected, atol=1e-15)


def test_vectorised_dh_transforms_match_single() -> None:
    """dh_transforms stacks the same matrices dh_transform gives one at a time."""
    rng = np.random.default_rng(1234)
    rows = rng.uniform(-2.0, 2.0, size=(7, 4))
    stacked = dh_transforms(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3])
    for i, (theta, a, alpha, d) in enumerate(rows):
        np.testing.assert_array_equal(stacked[i], dh_transform(theta, a, alpha, d))


def test_invert_transform_is_matrix_inverse() -> None:
    """invert_transform agrees with the numerical matrix inverse (eq. 129 in general form)."""
    rng = np.random.default_rng(1234)
    t = dh_transform(*rng.uniform(-2.0, 2.0, size=4))
    np.testing.assert_allclose(invert_transform(t), np.linalg.inv(t), atol=1e-14)


@pytest.mark.parametrize(("q", "tool", "wrist"), FK_TABLE)
def test_dh_fk_reproduces_the_fk_checks(
    q: np.ndarray, tool: tuple[float, ...], wrist: tuple[float, ...] | None
) -> None:
    """The DH tool position (and wrist centre) match the FK-check row to its 5 decimals."""
    np.testing.assert_allclose(wam.forward_kinematics(q)[:3, 3], tool, atol=5e-6)
    if wrist is not None:
        np.testing.assert_allclose(wam.wrist_centre(q), wrist, atol=5e-6)


def test_dh_fk_rotations_of_table_rows() -> None:
    """The tool rotation is I at q = 0 and rows [0 0 1; 0 1 0; −1 0 0] at q4 = π/2 (the FK checks)."""
    np.testing.assert_allclose(wam.forward_kinematics(np.zeros(7))[:3, :3], np.eye(3), atol=1e-15)
    expected = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(wam.forward_kinematics(FK_TABLE[2][0])[:3, :3], expected, atol=1e-15)


def test_d7_moves_the_tool_along_z7_only() -> None:
    """Changing d7 (0.06 → 0.0609) shifts the tool by 0.0009 m along its own z axis."""
    rng = np.random.default_rng(1234)
    q = _random_q(rng, 1)[0]
    thesis = wam.forward_kinematics(q, d7=wam.D7_THESIS_M)
    libbarrett = wam.forward_kinematics(q, d7=wam.D7_LIBBARRETT_M)
    np.testing.assert_allclose(libbarrett[:3, :3], thesis[:3, :3], atol=1e-15)
    np.testing.assert_allclose(
        libbarrett[:3, 3] - thesis[:3, 3], 0.0009 * thesis[:3, 2], atol=1e-15
    )


def test_joint_frames_end_in_the_tool_frame() -> None:
    """joint_frames starts at the identity (frame 0) and its last entry is forward_kinematics."""
    rng = np.random.default_rng(1234)
    q = _random_q(rng, 1)[0]
    frames = wam.joint_frames(q)
    assert frames.shape == (8, 4, 4)
    np.testing.assert_array_equal(frames[0], np.eye(4))
    np.testing.assert_allclose(frames[-1], wam.forward_kinematics(q), atol=1e-15)


def test_fk_in_mount_applies_eq_131() -> None:
    """forward_kinematics_in_mount = T_SHOULDER_IN_MOUNT · forward_kinematics, a pure translation."""
    rng = np.random.default_rng(1234)
    q = _random_q(rng, 1)[0]
    np.testing.assert_array_equal(wam.T_SHOULDER_IN_MOUNT[:3, :3], np.eye(3))
    np.testing.assert_array_equal(wam.T_SHOULDER_IN_MOUNT[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(
        wam.forward_kinematics_in_mount(q)[:3, 3],
        wam.forward_kinematics(q)[:3, 3] + (0.22, 0.14, 0.346),
        atol=1e-15,
    )


def test_fk_rejects_wrong_shape() -> None:
    """A joint vector that is not 7 long raises ModelError with a hint."""
    with pytest.raises(ModelError) as info:
        wam.forward_kinematics(np.zeros(6))
    assert info.value.hint


def test_pinocchio_shoulder_frame_is_dh_frame_0(pinocchio_model: WamPinocchioModel) -> None:
    """In Pinocchio's world (mount) frame, wam_link_base sits at T_SHOULDER_IN_MOUNT for any q."""
    rng = np.random.default_rng(1234)
    for q in _random_q(rng, 5):
        np.testing.assert_allclose(
            pinocchio_model.frame_pose_in_mount("wam_link_base", q),
            wam.T_SHOULDER_IN_MOUNT,
            atol=1e-15,
        )


def test_pinocchio_fk_equals_dh_fk(pinocchio_model: WamPinocchioModel) -> None:
    """Pinocchio's wam_tool pose on wam.urdf equals T_SHOULDER_IN_MOUNT·DH FK at 200 random q (1e-9)."""
    rng = np.random.default_rng(1234)
    for q in _random_q(rng, 200):
        np.testing.assert_allclose(
            pinocchio_model.tool_pose_in_mount(q), wam.forward_kinematics_in_mount(q), atol=1e-9
        )
        np.testing.assert_allclose(
            pinocchio_model.tool_pose_in_shoulder(q), wam.forward_kinematics(q), atol=1e-9
        )


def test_pinocchio_link_frames_follow_dh(pinocchio_model: WamPinocchioModel) -> None:
    """URDF link i's frame is DH frame i−1 rotated by q_i about z (the layout the URDF documents)."""
    rng = np.random.default_rng(1234)
    q = _random_q(rng, 1)[0]
    frames = wam.joint_frames(q)
    for i in range(1, 8):
        expected = wam.T_SHOULDER_IN_MOUNT @ frames[i - 1] @ _rot("z", q[i - 1])
        np.testing.assert_allclose(
            pinocchio_model.frame_pose_in_mount(f"wam_link_{i}", q), expected, atol=1e-12
        )


def test_pinocchio_tool_jacobian_matches_finite_difference(
    pinocchio_model: WamPinocchioModel,
) -> None:
    """The tool Jacobian's linear rows equal central differences of the DH tool position."""
    rng = np.random.default_rng(1234)
    q = _random_q(rng, 1)[0]
    step = 1e-6
    numeric = np.empty((3, 7))
    for k in range(7):
        dq = np.zeros(7)
        dq[k] = step
        numeric[:, k] = (
            wam.forward_kinematics(q + dq)[:3, 3] - wam.forward_kinematics(q - dq)[:3, 3]
        ) / (2 * step)
    np.testing.assert_allclose(pinocchio_model.tool_jacobian(q)[:3], numeric, atol=1e-8)
