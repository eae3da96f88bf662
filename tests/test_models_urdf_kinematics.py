"""URDF joint-tree kinematics (mobman.models.urdf_kinematics) against the thesis's DH model of the WAM."""

from __future__ import annotations

import numpy as np
import pytest

from mobman import ROBOTS_DIR
from mobman.errors import ModelError
from mobman.models.urdf_kinematics import UrdfKinematics, quaternion_xyzw, rotation_about_axis
from mobman.models.wam import JOINT_NAMES, forward_kinematics, forward_kinematics_in_mount


def _matrix_of_quaternion(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.mark.parametrize("urdf", ["wam.urdf", "twil_wam.urdf"])
def test_tool_pose_equals_dh_forward_kinematics(urdf: str) -> None:
    """Composing the URDF joints from the shoulder to wam_tool gives the DH tool pose ⁰T₇ (and ᵐᵒᵘⁿᵗT₇) for random q."""
    kinematics = UrdfKinematics.from_file(ROBOTS_DIR / urdf)
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(-2.5, 2.5, 7)
        poses = kinematics.link_poses_in_root(dict(zip(JOINT_NAMES, q)))
        tool_in_shoulder = np.linalg.inv(poses["wam_link_base"]) @ poses["wam_tool"]
        tool_in_mount = np.linalg.inv(poses["wam_mount"]) @ poses["wam_tool"]
        np.testing.assert_allclose(tool_in_shoulder, forward_kinematics(q), atol=1e-12)
        np.testing.assert_allclose(tool_in_mount, forward_kinematics_in_mount(q), atol=1e-12)


def test_quaternion_round_trips_every_rotation() -> None:
    """quaternion_xyzw gives a unit quaternion (w ≥ 0) of the same rotation, including angles near π."""
    rng = np.random.default_rng(3)
    angles = np.concatenate([rng.uniform(-np.pi, np.pi, 300), [np.pi, -np.pi, np.pi - 1e-9, 0.0]])
    for angle in angles:
        axis = rng.normal(size=3)
        rotation = rotation_about_axis(axis / np.linalg.norm(axis), angle)
        q = quaternion_xyzw(rotation)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12 and q[3] >= 0.0
        np.testing.assert_allclose(_matrix_of_quaternion(q), rotation, atol=1e-12)


def test_tree_structure_of_twil_wam() -> None:
    """twil_wam.urdf: root twil_base_link, the arm hangs below wam_mount, drive wheels put the axle 0.1 m above the floor."""
    kinematics = UrdfKinematics.from_file(ROBOTS_DIR / "twil_wam.urdf")
    assert kinematics.root_link == "twil_base_link"
    chain = [j.name for j in kinematics.chain("wam_tool")]
    assert chain == ["twil_wam_mount_joint", "wam_mount_to_base", *JOINT_NAMES, "wam_tool_joint"]
    assert kinematics.base_height_m() == pytest.approx(0.1)
    assert UrdfKinematics.from_file(ROBOTS_DIR / "wam.urdf").base_height_m() == 0.0


def test_unsupported_joint_is_refused_with_a_hint() -> None:
    """A floating joint is a ModelError that says which types are supported."""
    text = '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="floating"><parent link="a"/><child link="b"/></joint></robot>'
    with pytest.raises(ModelError, match="floating") as info:
        UrdfKinematics(text)
    assert "revolute" in info.value.hint
