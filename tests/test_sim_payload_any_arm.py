"""A payload goes on any arm's tool frame, not only the WAM's."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from mobman.description import load_robot_file
from mobman.description.package_path import cmeel_share
from mobman.description.robot_file import simulated_urdf
from mobman.models.arm_pinocchio import ArmPinocchioModel
from mobman.models.payload import Payload, urdf_with_payload
from services.sim.world import PyBulletBackend

UR5 = Path(__file__).resolve().parent.parent / "examples" / "robots" / "ur5.yaml"

pytestmark = pytest.mark.skipif(
    cmeel_share() is None or not (cmeel_share() / "example-robot-data").is_dir(),  # type: ignore[operator]
    reason="example-robot-data is not installed (pip install example-robot-data)",
)


def test_a_payload_at_the_ur5_tool_weighs_on_the_simulated_arm_as_the_model_says():
    """2 kg at tool0 changes PyBullet's gravity torques by what Pinocchio's model of the payload URDF gives (1e-9 N·m)."""
    robot = load_robot_file(UR5)
    arm = robot.arms[0]
    payload = Payload(2.0, (0.0, 0.0, 0.1))
    q = list(robot.initial_pose(arm.name))
    bare = PyBulletBackend(robot)
    loaded = PyBulletBackend(robot, payload=payload)
    try:
        zero = [0.0] * len(q)
        sim_delta = np.subtract(
            pb.calculateInverseDynamics(loaded.body, q, zero, zero, physicsClientId=loaded.cid),
            pb.calculateInverseDynamics(bare.body, q, zero, zero, physicsClientId=bare.cid),
        )
    finally:
        bare.close()
        loaded.close()
    xml = simulated_urdf(robot).read_text()
    with_payload = ArmPinocchioModel(
        "", arm.joints, arm.tool_frame, urdf_xml=urdf_with_payload(xml, payload, arm.tool_frame)
    )
    without = ArmPinocchioModel("", arm.joints, arm.tool_frame, urdf_xml=xml)
    model_delta = with_payload.gravity(q) - without.gravity(q)
    assert np.abs(model_delta).max() > 1.0  # the payload weighs
    np.testing.assert_allclose(sim_delta, model_delta, atol=1e-9)
