"""The WAM's inverse dynamics on a 6-DOF moving chassis (mobman.models.floating_base).

The PyBullet part runs the simulator's own world (services.sim.world.World("twil_wam"), 1 ms step):
the arm swings fast enough that the chassis rocks on its wheels and castor while the wheels push,
and the arm's applied torques are compared with the model's at PyBullet's measured motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from mobman.models.floating_base import FloatingBaseArm, base_acceleration, base_twist
from mobman.models.payload import Payload
from mobman.models.twil import ARM_JOINTS, LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT
from mobman.models.wam_pinocchio import WamPinocchioModel

DT_S = 1e-3
STEPS = 1500
Q0_ARM = np.array([0.0, 0.3, 0.0, 1.5, 0.0, 0.6, 0.0])
#: The arm's swing: the chassis pitches 1.3 mrad and rolls 2.6 mrad on its wheels and castor
#: (measured; twice the amplitude and frequency tip it over).
AMPLITUDE_RAD = np.array([0.25, 0.15, 0.25, 0.2, 0.4, 0.35, 0.6])
FREQUENCY_HZ = np.array([0.4, 0.45, 0.35, 0.5, 0.55, 0.65, 0.75])
WHEEL_TORQUES_NM = (0.5, 0.3)


@pytest.fixture(scope="module")
def arm() -> FloatingBaseArm:
    return FloatingBaseArm()


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _xyzw(rotation: np.ndarray) -> tuple[float, float, float, float]:
    quat = pin.Quaternion(rotation)
    return (quat.x, quat.y, quat.z, quat.w)


def test_level_still_base_gives_the_fixed_base_arm(arm: FloatingBaseArm) -> None:
    """With the chassis level and still, the arm's torques and Y_7 equal the fixed-base WAM model's."""
    fixed = WamPinocchioModel().model
    data = fixed.createData()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1, 1, 7), rng.uniform(-3, 3, 7)
        zero = np.zeros(6)
        position = tuple(rng.uniform(-2.0, 2.0, 3))
        orientation = _xyzw(_rz(rng.uniform(-math.pi, math.pi)))
        np.testing.assert_allclose(
            arm.arm_torques(position, orientation, q, zero, qd, zero, qdd),
            pin.rnea(fixed, data, q, qd, qdd),
            atol=1e-9,
        )
        torques, regressor = arm.arm_rows(position, orientation, q, zero, qd, zero, qdd)
        np.testing.assert_allclose(torques, pin.rnea(fixed, data, q, qd, qdd), atol=1e-9)
        np.testing.assert_allclose(
            regressor,
            pin.computeJointTorqueRegressor(fixed, data, q, qd, qdd)[:, -10:],
            atol=1e-9,
        )


def test_regressor_rows_times_the_parameters_are_rnea(arm: FloatingBaseArm) -> None:
    """On a tilted, moving, accelerating chassis, arm_rows' torques (Y π) equal RNEA's arm rows."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-1.5, 1.5, 7), rng.uniform(-1, 1, 7), rng.uniform(-3, 3, 7)
        rotation = _rz(rng.uniform(-3, 3)) @ _ry(rng.uniform(-0.2, 0.2))
        twist, acc = rng.uniform(-1, 1, 6), rng.uniform(-2, 2, 6)
        position = tuple(rng.uniform(-1, 1, 3))
        torques, _ = arm.arm_rows(position, _xyzw(rotation), q, twist, qd, acc, qdd)
        np.testing.assert_allclose(
            torques,
            arm.arm_torques(position, _xyzw(rotation), q, twist, qd, acc, qdd),
            atol=1e-9,
        )


def test_body_acceleration_is_the_derivative_of_the_body_twist() -> None:
    """base_acceleration equals d/dt of base_twist along a rotating, translating chassis (central differences)."""

    def motion(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rotation = _rz(0.7 * t + 0.2 * t**2) @ _ry(0.3 * math.sin(2.0 * t))
        velocity = np.array([math.cos(t), 0.5 * math.sin(3 * t), 0.2 * t])
        return rotation, velocity, np.zeros(3)

    def angular_velocity(t: float, h: float = 1e-6) -> np.ndarray:
        r0, r1 = motion(t - h)[0], motion(t + h)[0]
        skew = (r1 - r0) / (2 * h) @ motion(t)[0].T
        return np.array([skew[2, 1], skew[0, 2], skew[1, 0]])

    def twist(t: float) -> np.ndarray:
        rotation, velocity, _ = motion(t)
        return base_twist(_xyzw(rotation), velocity, angular_velocity(t))

    h = 1e-4
    for t in (0.1, 0.8, 1.7):
        rotation, velocity, _ = motion(t)
        acc_world = (motion(t + h)[1] - motion(t - h)[1]) / (2 * h)
        alpha_world = (angular_velocity(t + h) - angular_velocity(t - h)) / (2 * h)
        got = base_acceleration(
            _xyzw(rotation), velocity, angular_velocity(t), acc_world, alpha_world
        )
        np.testing.assert_allclose(got, (twist(t + h) - twist(t - h)) / (2 * h), atol=1e-5)


@dataclass
class RockingRun:
    """PyBullet's measured motion and the applied arm torques along one run."""

    applied: np.ndarray  # (STEPS, 7) the arm's torques of step k → k+1 [N·m]
    floating: np.ndarray  # (STEPS, 7) FloatingBaseArm's torques at the measured motion
    fixed: np.ndarray  # (STEPS, 7) the fixed-base WAM model's
    pitch_roll_rad: np.ndarray  # (STEPS + 1, 2) the chassis's pitch and roll


def rocking_run(payload: Payload | None = None) -> tuple[RockingRun, list[tuple]]:  # type: ignore[type-arg]
    """Swing the arm (gravity + PD about a sinusoid) while the wheels push; return the run and its samples.

    The samples are (q, q̇, q̈, τ, base) of each step, ``base`` as
    :meth:`mobman.ident.payload.PayloadIdentifier.sample` takes it.
    """
    from services.sim.world import World

    arm = FloatingBaseArm()
    fixed = WamPinocchioModel()
    world = World("twil_wam", physics_dt_s=DT_S, payload=payload)
    try:
        world.set_initial_state(dict(zip(ARM_JOINTS, Q0_ARM)))
        names, actuated = list(world.joint_names), list(world.actuated_names)
        j_arm = [names.index(n) for n in ARM_JOINTS]
        slots = [actuated.index(n) for n in ARM_JOINTS]
        wheel_slots = [actuated.index(RIGHT_WHEEL_JOINT), actuated.index(LEFT_WHEEL_JOINT)]
        limits = np.array(world.effort_limits)

        def read() -> tuple[np.ndarray, np.ndarray, tuple]:  # type: ignore[type-arg]
            pos, vel, _ = world.read_joints()
            return np.array(pos)[j_arm], np.array(vel)[j_arm], world.base_state()

        w = 2 * np.pi * FREQUENCY_HZ
        states = [read()]
        applied, samples = [], []
        for k in range(STEPS):
            q, qd, _ = states[-1]
            t = k * DT_S
            ref = Q0_ARM + AMPLITUDE_RAD * np.sin(w * t)
            ref_rate = AMPLITUDE_RAD * w * np.cos(w * t)
            tau_arm = fixed.rnea(q, qd, 400.0 * (ref - q) + 40.0 * (ref_rate - qd))
            efforts = np.zeros(len(actuated))
            efforts[slots] = tau_arm
            efforts[wheel_slots] = WHEEL_TORQUES_NM
            efforts = np.clip(efforts, -limits, limits)
            world.step(efforts.tolist())
            states.append(read())
            applied.append(efforts[slots])
    finally:
        world.close()
    floating, fixed_tau, tilt = [], [], []
    for k in range(STEPS):
        q, qd, (p, orn, v, om) = states[k]
        _, qd1, (_, _, v1, om1) = states[k + 1]
        qdd = (qd1 - qd) / DT_S
        twist = base_twist(orn, v, om)
        acc = base_acceleration(
            orn, v, om, (np.subtract(v1, v)) / DT_S, (np.subtract(om1, om)) / DT_S
        )
        floating.append(arm.arm_torques(p, orn, q, twist, qd, acc, qdd))
        fixed_tau.append(fixed.rnea(q, qd, qdd))
        samples.append((q, qd, qdd, applied[k], (p, orn, twist, acc)))
    for _, _, (_, orn, _, _) in states:
        roll, pitch, _ = pin.rpy.matrixToRpy(pin.Quaternion(orn[3], *orn[:3]).toRotationMatrix())
        tilt.append((pitch, roll))
    return (
        RockingRun(np.array(applied), np.array(floating), np.array(fixed_tau), np.array(tilt)),
        samples,
    )


@pytest.fixture(scope="module")
def run() -> RockingRun:
    return rocking_run()[0]


def test_the_chassis_rocks_in_the_run(run: RockingRun) -> None:
    """The run is a test of the 6-DOF part: the chassis pitches or rolls by more than 1 mrad, and does not tip over (< 0.1 rad)."""
    swing = run.pitch_roll_rad.max(axis=0) - run.pitch_roll_rad.min(axis=0)
    assert 1e-3 < float(swing.max()) < 0.1, swing


def test_arm_torques_match_pybullet_on_the_rocking_chassis(run: RockingRun) -> None:
    """At PyBullet's measured motion the model gives the applied arm torques within 0.1 % of their range (measured 0.015 %); the fixed-base model misses by more than 10 times that."""
    scale = run.applied.max(axis=0) - run.applied.min(axis=0)
    error = np.abs(run.floating - run.applied).max(axis=0) / scale
    error_fixed = np.abs(run.fixed - run.applied).max(axis=0) / scale
    assert float(error.max()) < 1e-3, error
    assert float(error_fixed.max()) > 10 * float(error.max()), (error_fixed, error)
