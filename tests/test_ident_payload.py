"""The payload identifier: RLS on joint 7's columns of Pinocchio's torque regressor."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from mobman.ident.payload import PAYLOAD_NAMES, PayloadIdentifier
from mobman.models.payload import Payload, add_payload
from mobman.models.wam_pinocchio import WamPinocchioModel

PAYLOAD = Payload(2.0, (0.05, 0.0, 0.0))


@dataclass
class _State:
    tick: int
    stamp_ns: int
    names: tuple[str, ...]
    position: list[float]
    velocity: list[float]
    effort: list[float]


def _synthetic(
    identifier: PayloadIdentifier, payload: Payload, n: int, noise_nm: float, seed: int
) -> None:
    model = WamPinocchioModel().model
    loaded = add_payload(model, payload)
    data = loaded.createData()
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q, qd, qdd = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1.0, 1.0, 7), rng.uniform(-3.0, 3.0, 7)
        tau = pin.rnea(loaded, data, q, qd, qdd) + rng.normal(0.0, noise_nm, 7)
        identifier.sample(q, qd, qdd, tau)


@pytest.mark.parametrize(
    "payload", [PAYLOAD, Payload(1.0, (0.0, 0.03, 0.04)), Payload(4.0, (-0.02, 0.05, 0.08))]
)
def test_recovers_mass_and_com_from_noisy_synthetic_data(payload: Payload) -> None:
    """From 400 seeded noisy samples of Pinocchio with the payload, m within 1 % and the COM within 2 mm."""
    ident = PayloadIdentifier()
    _synthetic(ident, payload, 400, noise_nm=0.05, seed=7)
    est = ident.payload
    assert est.mass_kg == pytest.approx(payload.mass_kg, rel=0.01)
    assert np.linalg.norm(np.subtract(est.com_in_tool_m, payload.com_in_tool_m)) < 0.002


def test_estimate_has_the_payload_names_and_converges() -> None:
    """After enough exact samples the estimate carries the payload names and is converged."""
    ident = PayloadIdentifier()
    _synthetic(ident, PAYLOAD, 1600, noise_nm=0.0, seed=1)
    est = ident.estimate()
    assert est["names"] == PAYLOAD_NAMES and est["converged"]
    assert est["values"][0] == pytest.approx(2.0, rel=1e-6)


def test_guards_refuse_gaps_duplicates_and_nans() -> None:
    """A repeated tick is a duplicate, a skipped tick a gap, a NaN effort nan; none updates the RLS."""
    ident = PayloadIdentifier()
    names = tuple(f"wam_joint_{i}" for i in range(1, 8))
    z = [0.0] * 7
    assert ident.update(_State(0, 0, names, z, z, z)) == ()
    assert ident.update(_State(0, 0, names, z, z, z)) == ("duplicate",)
    assert ident.update(_State(2, 2_000_000, names, z, z, z)) == ("gap",)
    assert ident.update(_State(3, 3_000_000, names, z, z, [float("nan")] * 7)) == ("nan",)
    assert ident.rls.updates == 0


def test_recovers_the_payload_from_a_pybullet_run() -> None:
    """A 1.5 s computed-torque swing (model without payload) of the simulated WAM with a hidden 2 kg payload: m within 1 %, COM within 2 mm."""
    from services.sim.world import World

    world = World("wam", payload=PAYLOAD)
    model = WamPinocchioModel()
    ident = PayloadIdentifier()
    q0 = np.array([0.0, 0.6, 0.0, 1.5, 0.0, 0.6, 0.0])
    world.set_initial_state(dict(zip(world.joint_names, q0.tolist())))
    amplitude = np.array([0.4, 0.3, 0.4, 0.3, 0.6, 0.5, 0.8])
    freq_hz = np.array([0.5, 0.7, 0.6, 0.8, 0.9, 1.1, 1.3])
    try:
        for k in range(1500):
            q, qd, effort = (np.array(v) for v in world.read_joints())
            ident.update(
                _State(
                    k, k * 1_000_000, world.joint_names, q.tolist(), qd.tolist(), effort.tolist()
                )
            )
            t = k * 1e-3
            q_r = q0 + amplitude * np.sin(2 * np.pi * freq_hz * t)
            w = 2 * np.pi * freq_hz
            qd_r = amplitude * w * np.cos(w * t)
            qdd_r = -amplitude * w**2 * np.sin(w * t)
            tau = model.rnea(q, qd, qdd_r + 20.0 * (qd_r - qd) + 100.0 * (q_r - q))
            world.step(
                np.clip(tau, -np.array(world.effort_limits), np.array(world.effort_limits)).tolist()
            )
    finally:
        world.close()
    est = ident.payload
    assert est.mass_kg == pytest.approx(PAYLOAD.mass_kg, rel=0.01)
    assert np.linalg.norm(np.subtract(est.com_in_tool_m, PAYLOAD.com_in_tool_m)) < 0.002


def _swing_onto_the_limits(ident: PayloadIdentifier, payload: Payload) -> None:
    """Sweep the WAM by computed torque without the payload (Kp 25, Kd 10).

    The hidden payload drags the wrist (D_77 ~ 1e-4 kg·m² in the model) onto its limits. The upper arm
    starts upright, so the sagging arm keeps the tool off the floor (floor contact would be
    another force the regression lacks).
    """
    from services.sim.world import World

    world = World("wam", payload=payload)
    model = WamPinocchioModel()
    q0 = np.array([0.0, 0.0, 0.0, 1.2, 0.0, 0.9, 0.0])
    world.set_initial_state(dict(zip(world.joint_names, q0.tolist())))
    amplitude = np.array([0.5, 0.3, 0.5, 0.4, 0.8, 0.7, 1.2])
    freq_hz = np.array([0.5, 0.7, 0.6, 0.8, 0.9, 1.1, 1.3])
    limits = np.array(world.effort_limits)
    try:
        for k in range(3000):
            q, qd, effort = (np.array(v) for v in world.read_joints())
            ident.update(
                _State(
                    k, k * 1_000_000, world.joint_names, q.tolist(), qd.tolist(), effort.tolist()
                )
            )
            w = 2 * np.pi * freq_hz
            t = k * 1e-3
            q_r = q0 + amplitude * np.sin(w * t)
            qd_r = amplitude * w * np.cos(w * t)
            qdd_r = -amplitude * w**2 * np.sin(w * t)
            tau = model.rnea(q, qd, qdd_r + 10.0 * (qd_r - qd) + 25.0 * (q_r - q))
            world.step(np.clip(tau, -limits, limits).tolist())
    finally:
        world.close()


def test_samples_at_a_joint_limit_are_refused_and_leave_the_estimate_unbiased() -> None:
    """A hidden 4 kg payload drags the wrist onto its limits: those samples are flagged 'limit' and the estimate stays within 1 % / 2 mm; used, they bias it."""
    payload = Payload(4.0, (0.05, 0.0, 0.03))
    guarded, unguarded = PayloadIdentifier(), PayloadIdentifier(limit_margin_rad=float("inf"))
    _swing_onto_the_limits(guarded, payload)
    _swing_onto_the_limits(unguarded, payload)
    assert guarded.counts["limit"] > 100, guarded.stats()
    est = guarded.payload
    assert est.mass_kg == pytest.approx(payload.mass_kg, rel=0.01)
    assert np.linalg.norm(np.subtract(est.com_in_tool_m, payload.com_in_tool_m)) < 0.002
    biased = unguarded.payload
    print("guarded", est, "unguarded", biased)
    assert unguarded.counts["limit"] == 0
    assert abs(biased.mass_kg - payload.mass_kg) > 2 * abs(est.mass_kg - payload.mass_kg)


# ----------------------------------------------------------------------------- on a moving base
NAMES = tuple(f"wam_joint_{i}" for i in range(1, 8))


@dataclass
class _BaseState:
    tick: int
    stamp_ns: int
    position_m: tuple[float, ...]
    orientation_xyzw: tuple[float, ...]
    linear_velocity_m_s: tuple[float, ...]
    angular_velocity_rad_s: tuple[float, ...]


def _floating() -> PayloadIdentifier:
    from mobman.models.floating_base import FloatingBaseArm

    return PayloadIdentifier(floating_base=FloatingBaseArm())


def test_recovers_the_payload_on_the_moving_twil_from_pybullet() -> None:
    """Swinging on the Twil (chassis rocking 1-3 mrad, wheels pushing), 4 kg hidden: the floating-base identifier gets m within 0.01 % and the COM within 0.05 mm; the fixed-base one misses the COM by > 1 cm."""
    from test_models_floating_base import rocking_run

    payload = Payload(4.0, (0.05, 0.0, 0.03))
    _, samples = rocking_run(payload)
    floating, fixed = _floating(), PayloadIdentifier()
    for q, qd, qdd, tau, base in samples:
        floating.sample(q, qd, qdd, tau, base)
        fixed.sample(q, qd, qdd, tau)

    def com_error(ident: PayloadIdentifier) -> float:
        return float(
            np.linalg.norm(np.subtract(ident.payload.com_in_tool_m, payload.com_in_tool_m))
        )

    assert floating.payload.mass_kg == pytest.approx(4.0, rel=1e-4)
    assert com_error(floating) < 5e-5
    assert com_error(fixed) > 0.01


def _moving_states(n: int, payload: Payload, seed: int) -> tuple[list[_State], list[_BaseState]]:
    """Joint and base states of a chassis on a random smooth motion, efforts exact from the model."""
    from mobman.models.floating_base import FloatingBaseArm, base_acceleration, base_twist

    model = FloatingBaseArm()
    loaded = FloatingBaseArm()
    from mobman.models.payload import add_payload

    loaded.model = add_payload(model.model, payload)
    loaded.data = loaded.model.createData()
    rng = np.random.default_rng(seed)
    dt = 1e-3
    q, qd = rng.uniform(-0.8, 0.8, 7), rng.uniform(-0.5, 0.5, 7)  # within every joint limit
    position = np.array([0.3, -0.2, 0.1])
    yaw, v, w = 0.4, np.array([0.2, 0.05, 0.01]), np.array([0.01, -0.02, 0.3])
    joints, bases = [], []
    tau = np.zeros(7)
    for k in range(n):
        half = 0.5 * yaw
        orn = (0.0, 0.0, float(np.sin(half)), float(np.cos(half)))
        joints.append(_State(k, k * 1_000_000, NAMES, q.tolist(), qd.tolist(), tau.tolist()))
        bases.append(_BaseState(k, k * 1_000_000, tuple(position), orn, tuple(v), tuple(w)))
        qdd, vd, wd = rng.uniform(-2, 2, 7), rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        tau = loaded.arm_torques(
            position, orn, q, base_twist(orn, v, w), qd, base_acceleration(orn, v, w, vd, wd), qdd
        )
        qd, v, w = qd + dt * qdd, v + dt * vd, w + dt * wd
        q, position, yaw = q + dt * qd, position + dt * v, yaw + dt * w[2]
    return joints, bases


def test_joint_states_wait_for_the_base_state_of_their_tick() -> None:
    """Fed all joint states first, or all base states first, the floating-base identifier uses every sample and gets the same payload."""
    payload = Payload(2.0, (0.02, -0.01, 0.05))
    joints, bases = _moving_states(300, payload, seed=5)
    first, second = _floating(), _floating()
    for state in joints:
        first.update(state)
    assert first.rls.updates == 0  # nothing without the chassis's motion
    for state in bases:
        first.update_base(state)
        second.update_base(state)
    for state in joints:
        second.update(state)
    assert first.samples == second.samples == 299
    np.testing.assert_allclose(first.parameters, second.parameters, rtol=1e-9, atol=1e-12)
    assert first.payload.mass_kg == pytest.approx(2.0, rel=1e-3)


def test_a_missing_base_state_drops_its_joint_state_as_unpaired() -> None:
    """A joint state whose tick has no base state (a later one came) is flagged unpaired, and the chain restarts after it."""
    joints, bases = _moving_states(10, PAYLOAD, seed=6)
    ident = _floating()
    for state in bases[:4] + bases[5:]:
        ident.update_base(state)
    flags = [ident.update(state) for state in joints]
    assert flags[4] == ("unpaired",)
    assert ident.stats()["unpaired"] == 1
    assert ident.samples == 10 - 1 - 2  # k = 1..3, then 6..9 (5 starts the chain again)


def test_a_repeated_state_waiting_for_its_base_state_is_a_duplicate_and_reset_forgets_the_waiting() -> (
    None
):
    """A joint state repeated while its tick waits is flagged duplicate (not kept twice); reset() drops the waiting states and the kept base states."""
    joints, bases = _moving_states(5, PAYLOAD, seed=8)
    ident = _floating()
    assert ident.update(joints[0]) == ()
    assert ident.update(joints[0]) == ("duplicate",)
    ident.reset()
    for state in bases:
        ident.update_base(state)
    ident.reset()
    for state in joints:
        ident.update(state)
    assert ident.samples == 0 and ident.stats()["duplicate"] == 0  # nothing paired after reset
