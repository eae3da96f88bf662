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


# ---- feedback inertia floor: holding a payload the model does not know ---------------------
#: Λ of the twil_wam payload scenario [kg·m²].
FLOOR = (0.0, 0.5, 0.0, 0.3, 0.01, 0.01, 0.001)
#: The payload scenario's start on twil_wam (shoulder tilted back 0.6 rad) [rad].
MOBILE_START = np.array([0.0, 0.15, 0.0, 1.5, 0.0, 0.9, 0.0])


def _closed_loop(floor, plant_payload_kg: float, q0: np.ndarray, seconds: float = 3.0):  # type: ignore[no-untyped-def]
    """(max, final) |qr − q| [rad] of computed torque (Kp 400, Kd 40) holding MOBILE_START on a Pinocchio plant.

    The plant carries ``plant_payload_kg`` at (0.05, 0, 0.03) m that the controller does not know;
    1 kHz, the torque of tick k applied at tick k+1 (the simulator's one-tick delay), semi-implicit
    Euler, the WAM's torque limits.
    """
    from mobman.models.wam import EFFORT_LIMITS_NM

    c = ComputedTorqueController("ct")
    c.configure({"kp": 400.0, "kd": 40.0, "feedback_inertia_floor_kgm2": list(floor)})
    plant = WamPinocchioModel().model
    if plant_payload_kg:
        plant = add_payload(plant, Payload(plant_payload_kg, (0.05, 0.0, 0.03)))
    data = plant.createData()
    c.activate(JointStateView(WAM_JOINTS, MOBILE_START, np.zeros(7), np.zeros(7)))
    q, qd = q0.copy(), np.zeros(7)
    tau = np.zeros(7)
    worst = 0.0
    for tick in range(int(seconds * 1000)):
        qdd = pin.aba(plant, data, q, qd, np.clip(tau, -EFFORT_LIMITS_NM, EFFORT_LIMITS_NM))
        res = c.update(tick, tick * 1e-3, 1e-3, JointStateView(WAM_JOINTS, q, qd, np.zeros(7)))
        assert res.ok, res.error
        tau = np.asarray(res.efforts)
        qd = qd + 1e-3 * qdd
        q = q + 1e-3 * qd
        worst = max(worst, float(np.max(np.abs(MOBILE_START - q))))
        if not np.isfinite(worst) or worst > 10.0:
            return float("inf"), float("inf")
    return worst, float(np.max(np.abs(MOBILE_START - q)))


def test_the_floor_adds_lambda_times_the_feedback_and_leaves_the_feedforward() -> None:
    """With Λ the torque grows by exactly Λ (Kd ė + Kp e); with e = ė = 0 and q̈r ≠ 0 it is (257)'s."""
    from mobman.control.computed_torque import computed_torque

    model = WamPinocchioModel()
    rng = np.random.default_rng(7)
    q, qd = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
    q_r, qd_r, qdd_r = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
    kp, kd, lam = np.full(7, 400.0), np.full(7, 40.0), np.array(FLOOR)
    bare = computed_torque(model, q, qd, q_r, qd_r, qdd_r, kp, kd)
    floored = computed_torque(model, q, qd, q_r, qd_r, qdd_r, kp, kd, lam)
    np.testing.assert_allclose(floored - bare, lam * (kd * (qd_r - qd) + kp * (q_r - q)), atol=1e-9)
    np.testing.assert_allclose(
        computed_torque(model, q, qd, q, qd, qdd_r, kp, kd, lam),
        computed_torque(model, q, qd, q, qd, qdd_r, kp, kd),
        atol=1e-12,
    )


def test_the_floor_holds_an_unknown_4_kg_that_plain_computed_torque_drops() -> None:
    """4 kg unknown to the model at MOBILE_START: within 0.1 rad with Λ, > 0.5 rad without (the wrist falls)."""
    with_floor, _ = _closed_loop(FLOOR, 4.0, MOBILE_START)
    without, _ = _closed_loop((0.0,) * 7, 4.0, MOBILE_START)
    assert with_floor < 0.1, with_floor
    assert without > 0.5, without


def test_the_floor_keeps_the_unloaded_arm_stable() -> None:
    """No payload, Λ on: from 0.05 rad off on every joint the sampled loop settles within 1e-4 rad in 1.5 s."""
    worst, final = _closed_loop(FLOOR, 0.0, MOBILE_START + 0.05, seconds=1.5)
    assert worst < 0.2 and final < 1e-4, (worst, final)


def test_a_negative_floor_is_refused_at_configure() -> None:
    """feedback_inertia_floor_kgm2 < 0 raises ControllerError naming the key."""
    c = ComputedTorqueController("ct")
    with pytest.raises(ControllerError, match="feedback_inertia_floor_kgm2"):
        c.configure({"feedback_inertia_floor_kgm2": -0.1})
