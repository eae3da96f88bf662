"""The arm controllers' payload parameters: Pinocchio's model with the payload at joint 7."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mobman.control.computed_torque import WAM_JOINTS, ComputedTorqueController
from mobman.control.gravity_hold import GravityHoldController
from mobman.control.interface import JointStateView
from mobman.errors import ControllerError
from mobman.models.payload import Payload, add_payload
from mobman.models.wam_pinocchio import WamPinocchioModel

Q = np.array([0.2, 0.7, -0.3, 1.4, 0.4, 0.8, -0.5])
PAYLOAD = Payload(2.0, (0.05, 0.0, 0.02))
PARAMS = {
    "payload_mass_kg": PAYLOAD.mass_kg,
    "payload_com_in_tool_m": list(PAYLOAD.com_in_tool_m),
    "effort_limits": 1e6,
}


def _gravity_with_payload(q: np.ndarray) -> np.ndarray:
    model = add_payload(WamPinocchioModel().model, PAYLOAD)
    return pin.computeGeneralizedGravity(model, model.createData(), q)


def _hold_torque(controller: ComputedTorqueController) -> np.ndarray:
    state = JointStateView(WAM_JOINTS, Q, np.zeros(7), np.zeros(7))
    if controller.state.name != "ACTIVE":
        controller.activate(state)
    res = controller.update(0, 0.0, 1e-3, state)
    assert res.ok, res.error
    return np.asarray(res.efforts)


def test_configured_payload_is_in_the_holding_torque() -> None:
    """computed_torque configured with a payload holds the arm with Pinocchio's gravity of arm + payload."""
    c = ComputedTorqueController("ct")
    c.configure(PARAMS)
    np.testing.assert_allclose(_hold_torque(c), _gravity_with_payload(Q), atol=1e-9)


def test_set_parameters_while_active_swaps_the_payload() -> None:
    """set_parameters with a payload while active changes the torque by the payload's gravity torques."""
    c = ComputedTorqueController("ct")
    c.configure({"effort_limits": 1e6})
    bare = _hold_torque(c)
    np.testing.assert_allclose(bare, WamPinocchioModel().gravity(Q), atol=1e-9)
    c.set_parameters({k: v for k, v in PARAMS.items() if k.startswith("payload")})
    np.testing.assert_allclose(_hold_torque(c), _gravity_with_payload(Q), atol=1e-9)
    c.set_parameters({"payload_mass_kg": 0.0})
    np.testing.assert_allclose(_hold_torque(c), bare, atol=1e-9)


def test_gravity_hold_takes_the_payload_too() -> None:
    """gravity_hold's compensation includes a configured payload."""
    g = GravityHoldController("gh")
    g.configure(PARAMS)
    np.testing.assert_allclose(_hold_torque(g), _gravity_with_payload(Q), atol=1e-9)


def test_payload_with_the_lagrange_euler_model_is_refused() -> None:
    """The lagrange_euler model takes no payload: configure raises a ControllerError."""
    with pytest.raises(ControllerError):
        ComputedTorqueController("ct").configure({**PARAMS, "model": "lagrange_euler"})


def test_negative_payload_mass_is_refused() -> None:
    """A negative payload mass is refused with a ControllerError."""
    with pytest.raises(ControllerError):
        ComputedTorqueController("ct").configure({"payload_mass_kg": -1.0})
