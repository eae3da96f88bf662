"""Gain scheduling of the base controllers (issue 18, an extension).

K5…K8 and the coupling H_vω from the whole-body model at the arm's configuration, refreshed every
``schedule_period_s``.
"""

from __future__ import annotations

import numpy as np
import pytest

from mobman.control.backstepping import NonSmoothBacksteppingController
from mobman.control.interface import JointStateView
from mobman.control.linearization import (
    LinearizingController,
    TwilDynamicsParams,
    linearizing_torque,
    model_acceleration,
)
from mobman.models.differential_drive import wheel_speeds_to_u
from mobman.models.twil import ARM_JOINTS, LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT
from mobman.models.whole_body_dynamics import WholeBodyModel
from mobman.msgs import BaseAcceleration

Q_ARM = np.array([0.4, -1.2, 0.3, 2.1, -0.5, 0.8, 0.2])  # far from the zero and initial poses
WHEELS = (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)


@pytest.fixture(scope="module")
def whole_body() -> WholeBodyModel:
    return WholeBodyModel()


def arm_state(q: np.ndarray, stamp_ns: int = 0, tick: int = 0) -> JointStateView:
    return JointStateView.from_arrays(ARM_JOINTS, q, stamp_ns=stamp_ns, tick=tick)


def linearizing(**params: object) -> LinearizingController:
    c = LinearizingController("lin")
    c.configure({"urdf": "twil_wam.urdf", "gain_schedule": True, "effort_limits": 1e6, **params})
    c.activate(JointStateView.from_arrays(WHEELS, (0.0, 0.0)))
    return c


def torque_at(
    c: LinearizingController, qd: tuple[float, float], a: tuple[float, float]
) -> np.ndarray:
    state = JointStateView.from_arrays(WHEELS, (0.0, 0.0), qd, tick=1, stamp_ns=1_000_000)
    result = c.update(
        1, 1e-3, 1e-3, state, BaseAcceleration(v_dot_m_s2=a[0], omega_dot_rad_s2=a[1])
    )
    assert result.ok, result.error
    return result.efforts


def test_scheduled_torque_is_the_k_form_of_the_model_at_q_arm(whole_body: WholeBodyModel) -> None:
    """Without coupling, the torque is (195) with the model's K5…K8 at the arm state offered."""
    c = linearizing(schedule_coupling=False)
    c.accept_auxiliary_state("wam", arm_state(Q_ARM))
    bc = whole_body.base_constants(Q_ARM)
    qd, a = (3.0, 1.0), (0.4, -0.7)
    v, w = wheel_speeds_to_u(*qd, c.radius_m, c.half_track_m)
    expected = linearizing_torque(v, w, *a, TwilDynamicsParams(bc.K5, bc.K6, bc.K7, bc.K8))
    assert torque_at(c, qd, a) == pytest.approx(expected, rel=1e-12)


def test_coupled_torque_is_the_whole_body_inverse_dynamics_with_the_arm_still(
    whole_body: WholeBodyModel,
) -> None:
    """With the coupling, the wheel torques are those of H u̇ + f = G τ at q_arm with the arm still."""
    c = linearizing()
    c.accept_auxiliary_state("wam", arm_state(Q_ARM))
    qd, a = (3.0, 1.0), (0.4, -0.7)
    v, w = wheel_speeds_to_u(*qd, c.radius_m, c.half_track_m)
    q = whole_body.configuration((0.0, 0.0, 0.0), Q_ARM)
    tau = whole_body.torque(q, np.r_[v, w, np.zeros(7)], np.r_[a, np.zeros(7)])
    assert torque_at(c, qd, a) == pytest.approx(tau[:2], rel=1e-9, abs=1e-12)


def test_coupled_model_acceleration_inverts_the_coupled_torque() -> None:
    """model_acceleration of the torque linearizing_torque gives returns the acceleration asked for."""
    k = TwilDynamicsParams(-0.1, 2.5, 0.24, 0.9, coupling_v_m=0.02, coupling_omega_1_m=0.3)
    tau = linearizing_torque(0.5, -0.8, 0.3, 1.1, k)
    assert model_acceleration(0.5, -0.8, *tau, k) == pytest.approx((0.3, 1.1), rel=1e-12)


def test_refresh_period_is_honoured() -> None:
    """Arm states every 1 ms refresh the K's only once per schedule_period_s (20 ms here), at 0, 20, 40 ms."""
    c = linearizing(schedule_period_s=0.02)
    models = []
    for k in range(50):
        c.accept_auxiliary_state(
            "wam", arm_state(Q_ARM * (1.0 + 0.01 * k), stamp_ns=k * 1_000_000, tick=k)
        )
        models.append(c.model)
    assert c.schedule is not None and c.schedule.refreshes == 3
    changes = [k for k in range(1, 50) if models[k] != models[k - 1]]
    assert changes == [20, 40]


def test_a_state_from_before_the_last_refresh_refreshes_at_once() -> None:
    """After a simulator reset (time goes back) the next arm state refreshes the K's at once."""
    c = linearizing(schedule_period_s=0.02)
    c.accept_auxiliary_state("wam", arm_state(Q_ARM, stamp_ns=50_000_000))
    c.accept_auxiliary_state("wam", arm_state(np.zeros(7), stamp_ns=1_000_000))
    assert c.schedule is not None and c.schedule.refreshes == 2


def test_the_controller_asks_for_the_arm_only_when_it_schedules() -> None:
    """auxiliary_robots is ('wam',) with the schedule on twil_wam, () off, on twil.urdf, or with every K given."""
    on = LinearizingController("a")
    on.configure({"urdf": "twil_wam.urdf", "gain_schedule": True})
    off = LinearizingController("b")
    off.configure({"urdf": "twil_wam.urdf"})
    bare = LinearizingController("c")
    bare.configure({"urdf": "twil.urdf", "gain_schedule": True})
    given = LinearizingController("d")
    given.configure(
        {
            "urdf": "twil_wam.urdf",
            "gain_schedule": True,
            "k5": -0.1,
            "k6": 2.0,
            "k7": 0.2,
            "k8": 1.0,
        }
    )
    assert (
        on.auxiliary_robots,
        off.auxiliary_robots,
        bare.auxiliary_robots,
        given.auxiliary_robots,
    ) == (("wam",), (), (), ())


def test_k_given_explicitly_stay_as_given(whole_body: WholeBodyModel) -> None:
    """A K set in the parameters replaces the scheduled one; the others follow the arm."""
    c = linearizing(k7=0.5)
    c.accept_auxiliary_state("wam", arm_state(Q_ARM))
    bc = whole_body.base_constants(Q_ARM)
    assert (c.model.k7, c.model.k8) == (0.5, pytest.approx(bc.K8, rel=1e-12))


def test_new_parameters_keep_the_arms_k() -> None:
    """set_parameters recomputes the scheduled K's at the last arm state instead of dropping them."""
    c = linearizing()
    c.accept_auxiliary_state("wam", arm_state(Q_ARM))
    before = c.model
    c.set_parameters({"effort_limits": 10.0})
    assert c.model == before


def test_backstepping_drives_with_the_scheduled_k(whole_body: WholeBodyModel) -> None:
    """nonsmooth_backstepping inherits the schedule: its model is K(q_arm) once the arm state is taken."""
    c = NonSmoothBacksteppingController("bs")
    c.configure({"urdf": "twil_wam.urdf", "gain_schedule": True, "schedule_coupling": False})
    c.accept_auxiliary_state("wam", arm_state(Q_ARM))
    bc = whole_body.base_constants(Q_ARM)
    assert (c.model.k5, c.model.k6, c.model.k8) == pytest.approx((bc.K5, bc.K6, bc.K8), rel=1e-12)


def test_a_pushed_payload_enters_the_scheduled_k(whole_body: WholeBodyModel) -> None:
    """set_parameters with a tool payload makes the scheduled K's those of the model carrying it (#18)."""
    c = linearizing(schedule_coupling=False)
    c.accept_auxiliary_state("wam", arm_state(Q_ARM))
    unloaded = c.model
    c.set_parameters({"payload_mass_kg": 4.0, "payload_com_in_tool_m": (0.05, 0.0, 0.03)})
    bc = whole_body.with_payload(4.0, (0.05, 0.0, 0.03)).base_constants(Q_ARM)
    assert (c.model.k5, c.model.k6, c.model.k7, c.model.k8) == pytest.approx(
        (bc.K5, bc.K6, bc.K7, bc.K8), rel=1e-12
    )
    assert abs(c.model.k8 / unloaded.k8 - 1.0) > 0.05  # 4 kg at the tool: a real change
    c.set_parameters({"payload_mass_kg": 0.0})
    assert c.model == unloaded
