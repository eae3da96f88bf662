"""The payload model: URDF and Pinocchio views of one point mass at the WAM's tool."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mobman.errors import ModelError
from mobman.models.payload import (
    Payload,
    add_payload,
    payload_from_parameters,
    payload_parameters_in_link7,
    urdf_with_payload,
)
from mobman.models.wam_pinocchio import WAM_URDF_PATH, WamPinocchioModel

PAYLOAD = Payload(3.0, (0.04, 0.01, -0.02))


def test_add_payload_equals_the_model_of_the_payload_urdf() -> None:
    """Pinocchio's model of urdf_with_payload has the same joint-7 inertia as add_payload's."""
    from_urdf = pin.buildModelFromXML(urdf_with_payload(WAM_URDF_PATH.read_text(), PAYLOAD))
    added = add_payload(WamPinocchioModel().model, PAYLOAD)
    np.testing.assert_allclose(
        from_urdf.inertias[7].toDynamicParameters(),
        added.inertias[7].toDynamicParameters(),
        atol=1e-12,
    )


def test_add_payload_leaves_the_original_model_alone() -> None:
    """add_payload returns a copy: the model passed in keeps its joint-7 mass."""
    model = WamPinocchioModel().model
    before = model.inertias[7].mass
    add_payload(model, PAYLOAD)
    assert model.inertias[7].mass == before


def test_parameters_round_trip_to_the_payload() -> None:
    """payload_from_parameters inverts payload_parameters_in_link7 (mass and COM in the tool frame)."""
    back = payload_from_parameters(payload_parameters_in_link7(PAYLOAD))
    assert back.mass_kg == pytest.approx(PAYLOAD.mass_kg)
    np.testing.assert_allclose(back.com_in_tool_m, PAYLOAD.com_in_tool_m, atol=1e-12)


def test_regressor_columns_of_joint_7_give_the_payload_torques() -> None:
    """Joint-7's 10 columns of Pinocchio's torque regressor times the payload's parameters = RNEA difference."""
    model = WamPinocchioModel()
    loaded = add_payload(model.model, PAYLOAD)
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7)
    y = pin.computeJointTorqueRegressor(model.model, model.data, q, qd, qdd)[:, -10:]
    np.testing.assert_allclose(
        y @ payload_parameters_in_link7(PAYLOAD),
        pin.rnea(loaded, loaded.createData(), q, qd, qdd) - model.rnea(q, qd, qdd),
        atol=1e-10,
    )


def test_urdf_with_payload_refuses_a_urdf_without_the_tool() -> None:
    """A URDF with no wam_tool link is refused with a ModelError."""
    with pytest.raises(ModelError):
        urdf_with_payload('<robot name="x"><link name="a"/></robot>', PAYLOAD)
