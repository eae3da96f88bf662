"""robots/wam.urdf: generated from mobman.models.wam, and read the same way by PyBullet and Pinocchio."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from types import ModuleType

import numpy as np
import pybullet as p
import pytest

from mobman import ROBOTS_DIR
from mobman.errors import ModelError
from mobman.models import wam
from mobman.models.wam_pinocchio import WAM_URDF_PATH, WamPinocchioModel


def _generator() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_wam_urdf", ROBOTS_DIR / "make_wam_urdf.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def urdf_root() -> ET.Element:
    return ET.parse(WAM_URDF_PATH).getroot()


@pytest.fixture(scope="module")
def bullet() -> Iterator[tuple[int, int]]:
    client = p.connect(p.DIRECT)
    p.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    body = p.loadURDF(
        str(WAM_URDF_PATH),
        useFixedBase=True,
        flags=p.URDF_USE_INERTIA_FROM_FILE,
        physicsClientId=client,
    )
    yield client, body
    p.disconnect(client)


def _bullet_joint_indices(client: int, body: int) -> list[int]:
    names = [
        p.getJointInfo(body, j, physicsClientId=client)[1].decode()
        for j in range(p.getNumJoints(body, physicsClientId=client))
    ]
    return [names.index(name) for name in wam.JOINT_NAMES]


def test_regenerating_gives_the_checked_in_urdf() -> None:
    """Python robots/make_wam_urdf.py would write exactly the checked-in robots/wam.urdf."""
    assert _generator().build_wam_urdf() == WAM_URDF_PATH.read_text()


def test_urdf_joint_limits_and_zero_damping(urdf_root: ET.Element) -> None:
    """Each WAM joint has the limits of mobman.models.wam (effort = OpenRAVE peak) and damping = friction = 0."""
    joints = {j.get("name"): j for j in urdf_root.iter("joint")}
    for i, name in enumerate(wam.JOINT_NAMES):
        limit = joints[name].find("limit")
        dynamics = joints[name].find("dynamics")
        assert limit is not None and dynamics is not None
        assert float(limit.get("lower")) == wam.POSITION_LOWER_RAD[i]
        assert float(limit.get("upper")) == wam.POSITION_UPPER_RAD[i]
        assert float(limit.get("velocity")) == wam.VELOCITY_LIMITS_RAD_S[i]
        assert float(limit.get("effort")) == wam.EFFORT_LIMITS_NM[i]
        assert float(dynamics.get("damping")) == 0.0 and float(dynamics.get("friction")) == 0.0


def test_urdf_inertials_are_barrett_data_moved_into_link_frames() -> None:
    """Link i's URDF COM is R·c + p with (R, p) = (Rx(α_i), (a_i, 0, d_i)), i.e. DH frame i seen from link i."""
    generator = _generator()
    for i in range(1, 8):
        _, com, inertia = generator.urdf_inertial(i)
        row = wam.WAM_DH[i - 1]
        # DH frame i in URDF link i is Tz(d)Tx(a)Rx(α); check by mapping the COM back.
        c, s = np.cos(row.alpha), np.sin(row.alpha)
        rotation = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        np.testing.assert_allclose(
            rotation.T @ (com - (row.a, 0.0, row.d)), wam.LINK_COMS_IN_DH_M[i - 1], atol=1e-15
        )
        np.testing.assert_allclose(
            rotation.T @ inertia @ rotation,
            wam.LINK_INERTIAS_ABOUT_COM_IN_DH_KG_M2[i - 1],
            atol=1e-15,
        )


def test_pybullet_sees_barrett_masses_and_no_phantom_links(bullet: tuple[int, int]) -> None:
    """PyBullet reads each arm link's AC-02 mass, and zero mass for wam_tool (no 1 kg default)."""
    client, body = bullet
    masses = {
        p.getJointInfo(body, j, physicsClientId=client)[12].decode(): p.getDynamicsInfo(
            body, j, physicsClientId=client
        )[0]
        for j in range(p.getNumJoints(body, physicsClientId=client))
    }
    for i, mass in enumerate(wam.LINK_MASSES_KG):
        assert masses[f"wam_link_{i + 1}"] == pytest.approx(mass, rel=1e-12)
    assert masses["wam_tool"] == 0.0


def test_pybullet_joint_damping_and_friction_are_zero(bullet: tuple[int, int]) -> None:
    """PyBullet loads zero joint damping and friction for every WAM joint."""
    client, body = bullet
    for j in _bullet_joint_indices(client, body):
        info = p.getJointInfo(body, j, physicsClientId=client)
        assert info[6] == 0.0 and info[7] == 0.0


def test_pybullet_inverse_dynamics_equals_pinocchio_gravity(bullet: tuple[int, int]) -> None:
    """PyBullet calculateInverseDynamics at rest equals Pinocchio's gravity torque at 10 random q (1e-6 rel)."""
    client, body = bullet
    model = WamPinocchioModel()
    rng = np.random.default_rng(1234)
    zeros = [0.0] * 7
    for q in rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD, size=(10, 7)):
        torque = np.array(
            p.calculateInverseDynamics(body, q.tolist(), zeros, zeros, physicsClientId=client)
        )
        expected = model.gravity(q)
        np.testing.assert_allclose(torque, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())


def test_pinocchio_model_from_xml_equals_from_file() -> None:
    """Building from the URDF text (buildModelFromXML) gives the same dynamics as from the file."""
    from_file = WamPinocchioModel()
    from_xml = WamPinocchioModel(urdf_xml=WAM_URDF_PATH.read_text())
    q = np.random.default_rng(1234).uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
    np.testing.assert_array_equal(from_xml.mass_matrix(q), from_file.mass_matrix(q))
    np.testing.assert_array_equal(from_xml.gravity(q), from_file.gravity(q))


def test_pinocchio_model_uses_thesis_gravity() -> None:
    """The Pinocchio model's gravity is (0, 0, −9.81) m/s² in the mount frame."""
    np.testing.assert_array_equal(WamPinocchioModel().model.gravity.linear, [0.0, 0.0, -9.81])


def test_pinocchio_model_rejects_a_non_wam_urdf() -> None:
    """A URDF without the WAM joints raises ModelError with a hint."""
    xml = (
        '<robot name="x"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    with pytest.raises(ModelError) as info:
        WamPinocchioModel(urdf_xml=xml)
    assert info.value.hint
