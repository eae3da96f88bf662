"""The simulator's payload at the WAM's tool: PyBullet's dynamics change by exactly the payload's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pybullet as pb
import pytest

from mobman.errors import ConfigError
from mobman.models.payload import Payload, add_payload
from mobman.models.wam_pinocchio import WamPinocchioModel
from services.sim.config import load_sim_config
from services.sim.world import World

PAYLOAD = Payload(2.0, (0.05, -0.02, 0.03))
POSE = np.array([0.3, 0.8, -0.4, 1.6, 0.5, 0.9, -0.7])


@pytest.fixture(scope="module")
def worlds() -> tuple[World, World]:
    bare, loaded = World("wam"), World("wam", payload=PAYLOAD)
    yield bare, loaded
    bare.close()
    loaded.close()


def _pb_gravity(world: World, q: np.ndarray) -> np.ndarray:
    return np.array(
        pb.calculateInverseDynamics(
            world.body, list(q), [0.0] * 7, [0.0] * 7, physicsClientId=world.cid
        )
    )


def test_gravity_torques_change_by_the_payloads(worlds: tuple[World, World]) -> None:
    """PyBullet's gravity torques with the payload minus without equal Pinocchio's with it added."""
    bare, loaded = worlds
    model = WamPinocchioModel()
    with_payload = add_payload(model.model, PAYLOAD)
    expected = pin.computeGeneralizedGravity(
        with_payload, with_payload.createData(), POSE
    ) - model.gravity(POSE)
    assert np.abs(expected).max() > 1.0
    np.testing.assert_allclose(
        _pb_gravity(loaded, POSE) - _pb_gravity(bare, POSE), expected, atol=1e-9
    )


def test_inverse_dynamics_with_payload_match_pinocchio(worlds: tuple[World, World]) -> None:
    """PyBullet's inverse dynamics of the loaded arm at a moving state equal Pinocchio's RNEA with the payload."""
    _, loaded = worlds
    rng = np.random.default_rng(3)
    qd, qdd = rng.uniform(-1.0, 1.0, 7), rng.uniform(-3.0, 3.0, 7)
    model = add_payload(WamPinocchioModel().model, PAYLOAD)
    model.gravity = WamPinocchioModel().model.gravity
    tau_pb = pb.calculateInverseDynamics(
        loaded.body, list(POSE), list(qd), list(qdd), physicsClientId=loaded.cid
    )
    np.testing.assert_allclose(
        tau_pb, pin.rnea(model, model.createData(), POSE, qd, qdd), atol=1e-9
    )


def test_pinocchio_gravity_with_payload_holds_the_simulated_arm(
    worlds: tuple[World, World],
) -> None:
    """Stepping the loaded world with Pinocchio's gravity torques (payload added) keeps the arm still."""
    _, loaded = worlds
    model = add_payload(WamPinocchioModel().model, PAYLOAD)
    model.gravity = WamPinocchioModel().model.gravity
    data = model.createData()
    loaded.set_initial_state(dict(zip(loaded.joint_names, POSE.tolist())))
    for _ in range(500):
        q = np.array(loaded.read_joints()[0])
        loaded.step(pin.computeGeneralizedGravity(model, data, q).tolist())
    assert np.abs(np.array(loaded.read_joints()[0]) - POSE).max() < 1e-6


def test_payload_config_keys_and_twil_refusal() -> None:
    """``payload.mass_kg``/``payload.com_in_tool_m`` load as overrides; a payload on twil is refused."""
    cfg = load_sim_config(
        None,
        {"world": "wam", "payload.mass_kg": 2.0, "payload.com_in_tool_m": [0.05, 0.0, 0.01]},
        environ={},
    )
    assert (cfg.payload.mass_kg, cfg.payload.com_in_tool_m) == (2.0, (0.05, 0.0, 0.01))
    with pytest.raises(ConfigError):
        load_sim_config(None, {"world": "twil", "payload.mass_kg": 1.0}, environ={})
