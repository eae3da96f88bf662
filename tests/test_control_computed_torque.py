"""Computed torque (thesis 257-259), its never-raising update, and gravity_hold."""

from __future__ import annotations

import math

import numpy as np

from mobman.control.computed_torque import ComputedTorqueController, LagrangeEulerWamModel
from mobman.control.gravity_hold import GravityHoldController
from mobman.control.interface import JointStateView
from mobman.msgs.types import JointTarget

G = 9.81


class TwoLink:
    """Planar 2R arm in a vertical plane (textbook closed form): M(q), h + c."""

    def __init__(self, m=(2.0, 1.5), l1=0.5, lc=(0.25, 0.2), inertia=(0.05, 0.03)) -> None:
        m1, m2 = m
        self.a = inertia[0] + inertia[1] + m1 * lc[0] ** 2 + m2 * (l1**2 + lc[1] ** 2)
        self.b = m2 * l1 * lc[1]
        self.d = inertia[1] + m2 * lc[1] ** 2
        self.g1 = (m1 * lc[0] + m2 * l1) * G
        self.g2 = m2 * lc[1] * G

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        c2 = math.cos(q[1])
        return np.array(
            [[self.a + 2 * self.b * c2, self.d + self.b * c2], [self.d + self.b * c2, self.d]]
        )

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        s2 = math.sin(q[1])
        h = np.array([-self.b * s2 * (2 * qd[0] * qd[1] + qd[1] ** 2), self.b * s2 * qd[0] ** 2])
        c = np.array(
            [
                self.g1 * math.cos(q[0]) + self.g2 * math.cos(q[0] + q[1]),
                self.g2 * math.cos(q[0] + q[1]),
            ]
        )
        return h + c

    def forward(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.linalg.solve(self.mass_matrix(q), tau - self.nonlinear_effects(q, qd))


JOINTS = ("j1", "j2")


def _simulate(controller, model, q0, qd0, steps, dt=1e-3, reference=None):
    q, qd = np.array(q0, float), np.array(qd0, float)
    state = JointStateView(controller.joints, q, qd, np.zeros(len(q)))
    controller.activate(state)
    errors = []
    for tick in range(steps):
        state = JointStateView(controller.joints, q, qd, np.zeros(len(q)))
        res = controller.update(tick, tick * dt, dt, state, reference if tick == 0 else None)
        assert res.ok, res.error
        tau = res.efforts

        def f(x, q=q, tau=tau):
            n = len(q)
            return np.concatenate([x[n:], model.forward(x[:n], x[n:], tau)])

        x = np.concatenate([q, qd])
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q, qd = x[: len(q)], x[len(q) :]
        errors.append(controller.status()["error_norm"])
    return q, qd, np.array(errors)


def test_computed_torque_error_follows_the_critically_damped_law() -> None:
    """With a perfect 2-link model the joint error follows e(t) = e0 (1 + 5t) exp(-5t) (Kp=25, Kd=10)."""
    model = TwoLink()
    c = ComputedTorqueController("ct", model=model)
    c.configure({"joints": JOINTS, "effort_limits": 1e6})
    target = np.array([0.4, -0.3])
    ref = JointTarget(position=tuple(target))
    q, _, errors = _simulate(c, model, [0.0, 0.0], [0.0, 0.0], 2000, reference=ref)
    t = np.arange(1, 2001) * 1e-3
    e0 = float(np.linalg.norm(target))
    expected = e0 * (1 + 5 * (t - 1e-3)) * np.exp(-5 * (t - 1e-3))
    np.testing.assert_allclose(errors, expected, atol=5e-3 * e0)
    assert np.linalg.norm(q - target) < 3e-3


def test_computed_torque_on_wam_converges_with_pinocchio_plant() -> None:
    """The WAM under computed torque with the thesis's Lagrange-Euler model, simulated by Pinocchio's ABA, converges to a 0.05 rad step on every joint (thesis 5.6)."""
    import pinocchio as pin

    from mobman.models.wam_pinocchio import WamPinocchioModel

    plant = WamPinocchioModel()

    class Plant:
        def forward(self, q, qd, tau):
            return pin.aba(plant.model, plant.data, q, qd, tau)

    c = ComputedTorqueController("ct", model=LagrangeEulerWamModel())
    c.configure({})
    target = np.full(7, 0.05)
    q, qd, errors = _simulate(
        c, Plant(), np.zeros(7), np.zeros(7), 1500, reference=JointTarget(position=tuple(target))
    )
    assert errors[0] > 0.1
    assert np.abs(q - target).max() < 2e-3 and np.abs(qd).max() < 1e-2


class RaisingModel:
    def mass_matrix(self, q):
        raise RuntimeError("model exploded")

    def nonlinear_effects(self, q, qd):
        raise RuntimeError("model exploded")


def test_update_never_raises_and_commands_zero_on_failure() -> None:
    """A raising model, a NaN state or a missing joint give zero efforts and ok=False, no exception."""
    bad_model = ComputedTorqueController("ct", model=RaisingModel())
    bad_model.configure({"joints": JOINTS})
    state = JointStateView(JOINTS, np.zeros(2), np.zeros(2), np.zeros(2))
    bad_model.activate(state)
    res = bad_model.update(0, 0.0, 1e-3, state)
    assert not res.ok and "model exploded" in res.error
    np.testing.assert_array_equal(res.efforts, 0.0)

    good = ComputedTorqueController("ct2", model=TwoLink())
    good.configure({"joints": JOINTS})
    good.activate(state)
    nan_state = JointStateView(JOINTS, np.array([np.nan, 0.0]), np.zeros(2), np.zeros(2))
    res = good.update(1, 1e-3, 1e-3, nan_state)
    assert not res.ok and np.all(res.efforts == 0.0)
    missing = JointStateView(("j1",), np.zeros(1), np.zeros(1), np.zeros(1))
    res = good.update(2, 2e-3, 1e-3, missing)
    assert not res.ok and np.all(res.efforts == 0.0)
    assert good.update(3, 3e-3, 1e-3, state).ok  # recovers on a good state


def test_computed_torque_rejects_a_reference_for_other_joints() -> None:
    """A JointTarget naming other joints is rejected and counted; the hold command stays valid."""
    c = ComputedTorqueController("ct", model=TwoLink())
    c.configure({"joints": JOINTS})
    state = JointStateView(JOINTS, np.array([0.1, 0.2]), np.zeros(2), np.zeros(2))
    c.activate(state)
    res = c.update(0, 0.0, 1e-3, state, JointTarget(position=(1.0, 1.0), names=("a", "b")))
    assert res.ok and c.rejected_references == 1 and "not the joints" in c.last_reference_error
    np.testing.assert_allclose(
        res.efforts, TwoLink().nonlinear_effects(state.position, state.velocity)
    )


def test_gravity_hold_keeps_the_activation_pose() -> None:
    """gravity_hold started at rest off-equilibrium keeps the 2-link arm within 1 mrad of that pose."""
    model = TwoLink()
    c = GravityHoldController("hold", model=model)
    c.configure({"joints": JOINTS})
    q0 = np.array([0.7, -1.1])
    q, _, errors = _simulate(c, model, q0, [0.3, -0.2], 3000)
    assert np.abs(q - q0).max() < 1e-3
    assert errors.max() < 0.1
