"""The simulator's backends: the Backend protocol, and the model backend's dynamics.

ModelBackend (services/sim/model_backend.py) integrates the project's own models; these tests
check it against the models' analytic accelerations, its determinism and its energy balance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mobman.errors import ConfigError
from mobman.models.twil import twil_parameters_from_urdf
from mobman.models.wam_pinocchio import WamPinocchioModel
from mobman.models.whole_body_dynamics import WholeBodyModel
from mobman.resources import robots_dir
from services.sim.backend import Backend, describe, make_backend
from services.sim.config import load_sim_config
from services.sim.model_backend import ModelBackend

DT_S = 0.001


def _run(backend: ModelBackend, efforts: np.ndarray) -> list[tuple]:
    out = []
    for tau in efforts:
        backend.step(tau.tolist())
        position, velocity, _ = backend.read_joints()
        out.append((tuple(position), tuple(velocity), backend.base_pose() if backend.bases else ()))
    return out


@pytest.mark.parametrize("world", ["twil", "wam", "twil_wam"])
def test_model_backend_is_a_backend(world: str) -> None:
    """ModelBackend satisfies the Backend protocol and offers the PyBullet world's interfaces."""
    backend = ModelBackend(world)
    assert isinstance(backend, Backend)
    d = describe(backend)
    assert d.backend == "model" and d.world == world
    assert len(d.command_interfaces) == len(backend.actuated) > 0
    assert len(d.state_interfaces) == 3 * len(backend.joints)
    assert (d.bases == ()) == (world == "wam")


@pytest.mark.parametrize("world", ["twil", "twil_wam"])
def test_two_runs_are_bit_identical(world: str) -> None:
    """Two model backends given the same seeded random efforts produce bit-identical states."""
    rng = np.random.default_rng(7)
    n = len(ModelBackend(world).actuated)
    efforts = rng.uniform(-1.0, 1.0, size=(300, n))
    first = _run(ModelBackend(world), efforts)
    second = _run(ModelBackend(world), efforts)
    assert first == second


def test_twil_torque_step_gives_the_models_acceleration() -> None:
    """From rest, one step of torques changes (v, ω) by Δt·G τ of (123), exactly."""
    p = twil_parameters_from_urdf(robots_dir() / "twil.urdf")
    backend = ModelBackend("twil")
    tau = np.array([0.7, -0.3])  # (right, left): URDF actuated order is (right, left)
    assert backend.actuated_names == ("twil_wheel_right_joint", "twil_wheel_left_joint")
    backend.step(tau.tolist())
    _, _, _, v, w = backend.base_pose()
    expected = DT_S * p.acceleration(np.zeros(2), tau)
    assert (v, w) == pytest.approx(tuple(expected), rel=1e-12, abs=1e-15)


def test_twil_follows_the_k_model_over_a_second() -> None:
    """Over 1 s of seeded random torques (v, ω) follow (121) integrated by the same Euler step."""
    p = twil_parameters_from_urdf(robots_dir() / "twil.urdf")
    rng = np.random.default_rng(3)
    efforts = rng.uniform(-0.5, 0.5, size=(1000, 2))
    backend = ModelBackend("twil")
    u = np.zeros(2)
    for tau in efforts:
        backend.step(tau.tolist())
        u = u + DT_S * p.acceleration(u, tau)
    assert backend.base_pose()[3:] == pytest.approx(tuple(u), rel=1e-9, abs=1e-12)


def test_wheel_rates_obey_the_rolling_constraint() -> None:
    """The wheel joint velocities are (v ± b ω)/r of the ground truth: rolling, no slip (16)."""
    backend = ModelBackend("twil")
    for _ in range(200):
        backend.step([0.4, 0.1])
    _, velocity, _ = backend.read_joints()
    _, _, _, v, w = backend.base_pose()
    r, b = backend.wheel_radius_m, backend.half_track_m
    right = backend.joint_names.index("twil_wheel_right_joint")
    left = backend.joint_names.index("twil_wheel_left_joint")
    assert velocity[right] == pytest.approx((v + b * w) / r, rel=1e-12)
    assert velocity[left] == pytest.approx((v - b * w) / r, rel=1e-12)


def test_wam_gravity_torques_hold_the_arm() -> None:
    """The arm given Pinocchio's gravity torques g(q) at its pose stays there (to 1e-9 rad)."""
    q0 = {f"wam_joint_{i}": a for i, a in enumerate((0.3, 0.8, -0.2, 1.4, 0.1, 0.5, 0.0), 1)}
    backend = ModelBackend("wam")
    backend.set_initial_state(q0)
    model = WamPinocchioModel(robots_dir() / "wam.urdf")
    g = model.gravity(np.array(list(q0.values())))
    for _ in range(500):
        backend.step(g.tolist())
    position, _, _ = backend.read_joints()
    assert position == pytest.approx(list(q0.values()), abs=1e-9)


def test_wam_torque_step_gives_the_models_acceleration() -> None:
    """From rest, one step of τ moves the arm's velocity by Δt·M⁻¹(τ − g) of Pinocchio."""
    rng = np.random.default_rng(11)
    q = rng.uniform(-0.5, 0.5, size=7)
    tau = rng.uniform(-5.0, 5.0, size=7)
    backend = ModelBackend("wam")
    backend.set_initial_state({f"wam_joint_{i + 1}": float(a) for i, a in enumerate(q)})
    backend.step(tau.tolist())
    _, velocity, _ = backend.read_joints()
    model = WamPinocchioModel(robots_dir() / "wam.urdf")
    expected = DT_S * np.linalg.solve(model.mass_matrix(q), tau - model.gravity(q))
    assert velocity == pytest.approx(expected.tolist(), rel=1e-9, abs=1e-12)


def test_twil_wam_power_balance() -> None:
    """Whole body: the energy change over 0.5 s equals the work of the torques within 0.5 %.

    Gravity compensation plus sines, small on the light wrist so that no joint reaches a limit
    (a stop dissipates energy); measured 0.27 % (the Euler step's error).
    """
    backend = ModelBackend("twil_wam")
    model = WholeBodyModel(robots_dir() / "twil_wam.urdf")
    q_arm = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)
    backend.set_initial_state({f"wam_joint_{i}": a for i, a in enumerate(q_arm, 1)})
    amplitude = np.array([1.0, 1.0, 2.0, 5.0, 1.0, 2.0, 0.05, 0.05, 0.01])
    names = backend.actuated_names
    order = ["twil_wheel_right_joint", "twil_wheel_left_joint"] + [
        f"wam_joint_{i}" for i in range(1, 8)
    ]
    index = [names.index(n) for n in order]

    def energy() -> float:
        q = backend._q_body[0]
        u = np.concatenate([backend._u[0], backend.read_joints()[1][-7:]])
        return model.kinetic_energy(q, u) + model.potential_energy(q)

    e0, work = energy(), 0.0
    for k in range(500):
        tau_model = model.arm_gravity(backend._q_body[0])
        tau = np.concatenate([[0.0, 0.0], tau_model]) + amplitude * math.sin(0.02 * k)
        efforts = np.zeros(9)
        efforts[index] = tau
        _, before, _ = backend.read_joints()
        backend.step(efforts.tolist())
        _, after, _ = backend.read_joints()
        rates = 0.5 * (np.array(before) + np.array(after))
        actuated = [backend.joint_names.index(n) for n in order]
        work += float(np.dot(tau, rates[actuated])) * DT_S
    assert energy() - e0 == pytest.approx(work, rel=5e-3, abs=1e-4)


def test_make_backend_picks_the_configured_one() -> None:
    """SimConfig.backend = model builds a ModelBackend in the configured initial state."""
    cfg = load_sim_config(
        None, {"world": "twil", "backend": "model", "initial_base_pose": [1.0, 2.0, 0.5]}
    )
    backend = make_backend(cfg)
    assert isinstance(backend, ModelBackend)
    assert backend.base_pose()[:3] == pytest.approx((1.0, 2.0, 0.5))


def test_unknown_backend_is_a_config_error() -> None:
    """A backend name that is neither pybullet nor model is refused naming the key."""
    with pytest.raises(ConfigError, match="backend"):
        load_sim_config(None, {"backend": "gazebo"})


def test_model_backend_copies_are_independent() -> None:
    """With two copies, torques on copy 2 move copy 2 only."""
    backend = ModelBackend("twil", copies=2)
    assert backend.bases == {"twil": 0, "twil_2": 1}
    backend.step([0.0, 0.0, 0.5, 0.5])
    assert backend.base_pose(0)[3] == 0.0
    assert backend.base_pose(1)[3] > 0.0
    assert backend.base_pose(1)[1] == pytest.approx(2.0)


def test_twil_wam_coupling_agrees_with_pybullet() -> None:
    """Wheels driven, arm swung under PD: the model's base follows PyBullet's within 2 mm.

    Measured 0.2 mm, 0.6 mrad, ω 0.05 % of its 1.5 rad/s range over 1 s. The swing is kept
    moderate: at 3.3× it the two ended 30 cm apart (not analysed; ARCHITECTURE.md measured a
    wheel slipping at larger swings, which the model's exact constraints cannot do).
    """
    from services.sim.world import PyBulletBackend

    model = WholeBodyModel(robots_dir() / "twil_wam.urdf")
    q0 = np.array((0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0))
    kp = np.array([200.0, 200.0, 100.0, 100.0, 2.0, 2.0, 0.2])
    kd = np.array([20.0, 20.0, 10.0, 10.0, 0.05, 0.05, 0.005])  # stable for the light wrist
    amplitude = np.array([0.24, 0.0, 0.0, 0.15, 0.0, 0.0, 0.0])
    finals, omegas = {}, {}
    for backend in (PyBulletBackend("twil_wam"), ModelBackend("twil_wam")):
        backend.set_initial_state({f"wam_joint_{i}": a for i, a in enumerate(q0, 1)})
        arm = [backend.joint_names.index(f"wam_joint_{i}") for i in range(1, 8)]
        omega = []
        for k in range(1000):
            position, velocity, _ = backend.read_joints()
            q, qd = np.array(position)[arm], np.array(velocity)[arm]
            reference = q0 + amplitude * math.sin(2.0 * math.pi * k / 1000)
            g = model.arm_gravity(model.configuration((0.0, 0.0, 0.0), q))
            backend.step([1.0, 0.6, *(g + kp * (reference - q) - kd * qd)])
            omega.append(backend.base_pose()[4])
        finals[backend.backend] = backend.base_pose()
        omegas[backend.backend] = np.ptp(omega)
        backend.close()
    pb, mb = finals["pybullet"], finals["model"]
    assert math.dist(pb[:2], mb[:2]) < 2e-3
    assert abs(pb[2] - mb[2]) < 5e-3
    assert abs(pb[4] - mb[4]) < 0.01 * omegas["pybullet"]
