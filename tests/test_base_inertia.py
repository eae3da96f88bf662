"""The base's inertial parameters (#18): the chassis in the whole-body model, its identifier, the gate.

The chassis (the whole-body model's root body) is what the base controllers' scheduled K(q_arm)
and :class:`mobman.ident.base_inertia.BaseInertiaIdentifier` share. The identifier's data here are
the model's own inverse dynamics (a known chassis and payload): it must recover them; against the
simulator, see the scenario ``adaptive --world twil_wam``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mobman.control.linearization import ArmGainSchedule, TwilBaseParams
from mobman.ident.adaptation import controller_parameters
from mobman.ident.base_inertia import BaseInertiaIdentifier
from mobman.models.twil import ARM_INITIAL_Q, ARM_JOINTS, LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT
from mobman.models.whole_body_dynamics import WholeBodyModel

CHASSIS_SCALE = (0.8, 1.2)  # the "true" chassis of these tests: mass × 0.8, yaw inertia × 1.2
PAYLOAD = (2.0, (0.05, 0.0, 0.03))


@pytest.fixture(scope="module")
def model() -> WholeBodyModel:
    return WholeBodyModel()


@pytest.fixture(scope="module")
def truth(model: WholeBodyModel) -> WholeBodyModel:
    m, i = CHASSIS_SCALE
    return model.with_chassis(
        m * model.chassis_mass_kg, i * model.chassis_inertia_kgm2
    ).with_payload(*PAYLOAD)


def test_with_chassis_sets_mass_and_yaw_inertia_and_keeps_the_payload(
    model: WholeBodyModel,
) -> None:
    """with_chassis sets the root body's mass and yaw inertia, and a later payload keeps them."""
    out = model.with_chassis(10.0, 0.3).with_payload(*PAYLOAD)
    assert out.chassis_mass_kg == pytest.approx(10.0)
    assert out.chassis_inertia_kgm2 == pytest.approx(0.3)
    assert np.allclose(out.chassis_com_in_base_m, model.chassis_com_in_base_m)
    assert out.payload.mass_kg == pytest.approx(2.0)


def test_lighter_chassis_raises_k7_and_k8(model: WholeBodyModel) -> None:
    """0.7 × the chassis's mass and yaw inertia raise K7 and K8 (1/H_vv, b/(r H_ωω)) by over 10 %."""
    light = model.with_chassis(0.7 * model.chassis_mass_kg, 0.7 * model.chassis_inertia_kgm2)
    k, k_light = model.base_constants(ARM_INITIAL_Q), light.base_constants(ARM_INITIAL_Q)
    assert k_light.K7 > 1.1 * k.K7
    assert k_light.K8 > 1.1 * k.K8


def test_regression_holds_on_the_models_inverse_dynamics(
    model: WholeBodyModel, truth: WholeBodyModel
) -> None:
    """Φ θ_true = y to round-off on τ = inverse dynamics of a known chassis and payload."""
    ident = BaseInertiaIdentifier(model)
    rng = np.random.default_rng(3)
    for _ in range(5):
        qa, u, ud = rng.uniform(-1, 1, 7), rng.normal(size=9), rng.normal(size=9)
        tau = truth.torque(truth.configuration((0, 0, 0), qa), u, ud)
        phi, y = ident.regression(qa, u, ud, tau)
        theta_chassis = [truth.chassis_mass_kg, truth.chassis_inertia_kgm2]
        y_chassis = phi[:, :2] @ theta_chassis
        # the payload's part: the rest of y, which the joint-7 columns must explain
        residual = y - y_chassis
        theta_p, *_ = np.linalg.lstsq(phi[:, 2:], residual, rcond=None)
        assert np.allclose(phi[:, 2:] @ theta_p, residual, atol=1e-8)


def test_identifier_recovers_chassis_and_payload(
    model: WholeBodyModel, truth: WholeBodyModel
) -> None:
    """RLS on 300 samples of the model's inverse dynamics recovers m_c, I_c and the payload's mass within 0.1 %."""
    ident = BaseInertiaIdentifier(model)
    rng = np.random.default_rng(0)
    for _ in range(300):
        qa, u, ud = rng.uniform(-1, 1, 7), rng.normal(size=9), rng.normal(size=9)
        ident.sample(qa, u, ud, truth.torque(truth.configuration((0, 0, 0), qa), u, ud))
    m_c, i_c, m_p = ident.values[:3]
    assert m_c == pytest.approx(truth.chassis_mass_kg, rel=1e-3)
    assert i_c == pytest.approx(truth.chassis_inertia_kgm2, rel=1e-3)
    assert m_p == pytest.approx(PAYLOAD[0], rel=1e-3)


def _states(tick: int, wheel_rates: tuple[float, float], q_arm: np.ndarray) -> tuple:
    stamp = tick * 1_000_000
    twil = SimpleNamespace(
        tick=tick,
        stamp_ns=stamp,
        names=(RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT),
        position=(0.0, 0.0),
        velocity=wheel_rates,
        effort=(1.0, 1.0),
    )
    wam = SimpleNamespace(
        tick=tick,
        stamp_ns=stamp,
        names=ARM_JOINTS,
        position=tuple(q_arm),
        velocity=(0.0,) * 7,
        effort=(0.0,) * 7,
    )
    return twil, wam


def test_base_rows_wait_for_a_moving_base(model: WholeBodyModel) -> None:
    """States of a base slower than min_speed_m_s are flagged slow and leave the chassis's estimate at 0."""
    ident = BaseInertiaIdentifier(model, min_speed_m_s=0.05)
    q = np.array(ARM_INITIAL_Q)
    for tick in range(5):
        twil, wam = _states(tick, (0.01 * tick, 0.01 * tick), q)  # v = r φ̇ < 0.05 m/s
        ident.update(twil)
        ident.update_arm(wam)
    assert ident.counts["slow"] == 4
    assert ident.values[0] == 0.0 and ident.values[1] == 0.0


def test_wheel_state_waits_for_the_arm_state_of_its_tick(model: WholeBodyModel) -> None:
    """A wheel state is used only once the arm's state of the same tick has come, in either order."""
    ident = BaseInertiaIdentifier(model, min_speed_m_s=0.0)
    q = np.array(ARM_INITIAL_Q)
    a0, b0 = _states(0, (1.0, 1.0), q)
    a1, b1 = _states(1, (1.1, 1.1), q)
    ident.update(a0)
    ident.update(a1)
    assert ident.samples == 0
    ident.update_arm(b0)
    ident.update_arm(b1)
    assert ident.samples == 1 and ident.counts["unpaired"] == 0


def test_gate_passes_chassis_names_to_the_controller() -> None:
    """The gate's candidate chassis_mass_kg / chassis_inertia_kgm2 become the controller's parameters of the same names."""
    out = controller_parameters({"chassis_mass_kg": 20.0, "chassis_inertia_kgm2": 0.5})
    assert out == {"chassis_mass_kg": 20.0, "chassis_inertia_kgm2": 0.5}


def test_schedule_uses_the_chassis_parameters(model: WholeBodyModel) -> None:
    """ArmGainSchedule.set_chassis changes the scheduled K7 to that of the given chassis, payload kept."""
    schedule = ArmGainSchedule(model, 0.01, True)
    schedule.set_payload(*PAYLOAD)
    m, i = 0.7 * model.chassis_mass_kg, 0.7 * model.chassis_inertia_kgm2
    assert schedule.set_chassis(m, i)
    expected = model.with_chassis(m, i).with_payload(*PAYLOAD).base_constants(ARM_INITIAL_Q)
    assert schedule.constants(ARM_INITIAL_Q).k7 == pytest.approx(expected.K7)
    assert not schedule.set_chassis(m, i)


def test_non_positive_chassis_parameter_is_refused() -> None:
    """A chassis mass of 0 kg is a parameter error."""
    with pytest.raises(ValueError, match="chassis_mass_kg"):
        TwilBaseParams(chassis_mass_kg=0.0)
