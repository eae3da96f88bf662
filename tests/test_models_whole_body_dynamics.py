"""The coupled base + arm dynamics (mobman.models.whole_body_dynamics).

Structure, the thesis's base model as its arm-still special case, energy, and PyBullet with base and
arm moving at once.

The PyBullet part runs the simulator's own world (services.sim.world.World("twil_wam"): 1 ms step,
inertias from the URDF, damping 0, velocity motors off, torques re-applied every step, the
simulator's contact parameters). The base settles for 0.3 s with the arm held by stiff velocity
motors, which are then released; for 0.5 s the wheels get constant torques (3, 1) N·m while the arm
tracks q0 + A (1 - cos 2πt)/2 under gravity compensation + PD scaled by the arm's inertia (the same
torque law, evaluated on each system's own state, drives the model). Wheel contact is where
PyBullet and the model differ: the model's wheels roll without slipping and never leave the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

from mobman import ROBOTS_DIR
from mobman.errors import ModelError
from mobman.models import wam
from mobman.models.differential_drive import integrate_pose, wrap_angles
from mobman.models.twil import (
    ARM_INITIAL_Q,
    ARM_JOINTS,
    LEFT_WHEEL_JOINT,
    RIGHT_WHEEL_JOINT,
    generic_base,
    twil_parameters_from_urdf,
)
from mobman.models.whole_body_dynamics import N_INPUTS, WholeBodyModel

URDF = ROBOTS_DIR / "twil_wam.urdf"
DT_S = 1e-3


@pytest.fixture(scope="module")
def model() -> WholeBodyModel:
    return WholeBodyModel()


def _random_state(model: WholeBodyModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random configuration within the arm's limits and a random u (base ±1 m/s, ±2 rad/s)."""
    q_arm = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
    q = model.configuration(rng.uniform(-2, 2, 3), q_arm, rng.uniform(-np.pi, np.pi, 2))
    u = np.r_[
        rng.uniform(-1, 1),
        rng.uniform(-2, 2),
        rng.uniform(-wam.VELOCITY_LIMITS_RAD_S, wam.VELOCITY_LIMITS_RAD_S),
    ]
    return q, u


def _rk4_step(
    model: WholeBodyModel, q: np.ndarray, u: np.ndarray, tau: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of (q, u) with constant τ (configuration stages on Pinocchio's group)."""
    k1 = model.acceleration(q, u, tau)
    u2 = u + 0.5 * dt * k1
    k2 = model.acceleration(model.integrate(q, u, 0.5 * dt), u2, tau)
    u3 = u + 0.5 * dt * k2
    k3 = model.acceleration(model.integrate(q, u2, 0.5 * dt), u3, tau)
    u4 = u + dt * k3
    k4 = model.acceleration(model.integrate(q, u3, dt), u4, tau)
    q_next = model.integrate(q, (u + 2 * u2 + 2 * u3 + u4) / 6.0, dt)
    return q_next, u + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


# ----------------------------------------------------------------------------- structure
def test_inertia_matrix_symmetric_positive_definite(model: WholeBodyModel) -> None:
    """H(q) is symmetric and positive definite at 50 random configurations."""
    rng = np.random.default_rng(18)
    for _ in range(50):
        q, _ = _random_state(model, rng)
        h = model.mass_matrix(q)
        np.testing.assert_allclose(h, h.T, rtol=0, atol=1e-12)
        assert np.linalg.eigvalsh(h).min() > 1e-6


def test_no_lateral_velocity_along_motion(model: WholeBodyModel) -> None:
    """Along 0.2 s of motion under random torques, the axle centre never moves sideways (17)."""
    rng = np.random.default_rng(1)
    q, u = _random_state(model, rng)
    tau = rng.uniform(-3, 3, N_INPUTS)
    frame = model.model.getFrameId("twil_base_link")
    for _ in range(200):
        q, u = _rk4_step(model, q, u, tau, DT_S)
        pin.forwardKinematics(model.model, model.data, q, model.velocity(u))
        pin.updateFramePlacements(model.model, model.data)
        v_world = pin.getFrameVelocity(
            model.model, model.data, frame, pin.LOCAL_WORLD_ALIGNED
        ).linear
        theta = model.base_pose(q)[2]
        assert abs(-np.sin(theta) * v_world[0] + np.cos(theta) * v_world[1]) < 1e-12


def test_wheels_roll_without_slipping(model: WholeBodyModel) -> None:
    """At random states, the contact point of each drive wheel (r below its centre) has zero velocity (16)."""
    rng = np.random.default_rng(2)
    r = model.wheel_radius_m
    for _ in range(20):
        q, u = _random_state(model, rng)
        pin.forwardKinematics(model.model, model.data, q, model.velocity(u))
        pin.updateFramePlacements(model.model, model.data)
        for link in ("twil_wheel_right_link", "twil_wheel_left_link"):
            twist = pin.getFrameVelocity(
                model.model, model.data, model.model.getFrameId(link), pin.LOCAL_WORLD_ALIGNED
            )
            contact = twist.linear + np.cross(twist.angular, [0.0, 0.0, -r])
            np.testing.assert_allclose(contact, 0.0, atol=1e-12)


def test_configuration_model_matches_pinocchio_motion(model: WholeBodyModel) -> None:
    """S(q) of (94) extended gives the same (ẋ, ẏ, θ̇, φ̇_r, φ̇_l, q̇_a) as Pinocchio's ν = S_ν u (finite differences)."""
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(10):
        q, u = _random_state(model, rng)

        def coords(qq: np.ndarray) -> np.ndarray:
            return np.r_[model.base_pose(qq), model.wheel_angles(qq), model.arm_positions(qq)]

        dq = coords(model.integrate(q, u, h)) - coords(model.integrate(q, u, -h))
        dq[2:5] = wrap_angles(dq[2:5])
        np.testing.assert_allclose(
            dq / (2 * h), model.configuration_model(model.base_pose(q)[2]) @ u, atol=1e-6
        )


def test_torque_inverts_acceleration(model: WholeBodyModel) -> None:
    """τ = G⁻¹(H u̇ + f) returns the torques that produced u̇ (random states)."""
    rng = np.random.default_rng(4)
    for _ in range(10):
        q, u = _random_state(model, rng)
        tau = rng.uniform(-5, 5, N_INPUTS)
        np.testing.assert_allclose(
            model.torque(q, u, model.acceleration(q, u, tau)), tau, atol=1e-9
        )


# ----------------------------------------------------------------------------- the thesis's base model
def test_arm_still_base_block_equals_generic_wmr_model(model: WholeBodyModel) -> None:
    """With the arm still, H_bb, f_b and G_b equal the numerical WMR model (86) of the base with the arm lumped at q_a."""
    rng = np.random.default_rng(5)
    for _ in range(10):
        q_arm = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
        base = generic_base(
            twil_parameters_from_urdf(URDF, q_arm)
        )  # castor massless, lumped in the body
        q_base = np.zeros(base.n_q)
        q_base[3] = np.pi / 2  # castor trailing (swivel 0), as locked in the whole-body model
        u_base = rng.uniform(-1, 1, 2)
        ref = base.configuration_dynamics(q_base, u_base)
        q = model.configuration((0.0, 0.0, 0.0), q_arm)
        u = np.r_[u_base, np.zeros(7)]
        np.testing.assert_allclose(model.mass_matrix(q)[:2, :2], ref.H, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(model.velocity_terms(q, u)[:2], ref.f, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(model.input_matrix[:2, :2], ref.G[:, :2], atol=1e-12)


@pytest.mark.parametrize("pose", ["zero", "initial", "random"])
def test_base_constants_equal_frozen_pose_constants(model: WholeBodyModel, pose: str) -> None:
    """K5…K8(q_a) equal twil_parameters_from_urdf's constants at the pose the arm is frozen at today (1e-10 relative)."""
    q_arm = {
        "zero": np.zeros(7),
        "initial": np.array(ARM_INITIAL_Q),
        "random": np.random.default_rng(6).uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD),
    }[pose]
    k = model.base_constants(q_arm)
    p = twil_parameters_from_urdf(URDF, q_arm)
    got = [
        k.K5,
        k.K6,
        k.K7,
        k.K8,
        k.effective_mass_kg,
        k.effective_inertia_kgm2,
        k.inertia_coupling_kgm,
    ]
    want = [
        p.K5,
        p.K6,
        p.K7,
        p.K8,
        p.effective_mass_kg,
        p.effective_inertia_kgm2,
        -p.body_mass_kg * p.com_y_m,
    ]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_base_constants_are_the_k_form_of_h_and_f(model: WholeBodyModel) -> None:
    """With the arm still, the diagonal of H_bb and f_b reproduce (121): v̇ = K5 ω² + K7 Στ, ω̇ = K6 v ω + K8 Δτ."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        q_arm = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
        q = model.configuration((0.0, 0.0, 0.0), q_arm)
        v, w = rng.uniform(-1, 1, 2)
        tau = rng.uniform(-3, 3, 2)
        h_bb = model.mass_matrix(q)[:2, :2]
        rhs = (
            model.input_matrix[:2, :2] @ tau - model.velocity_terms(q, np.r_[v, w, np.zeros(7)])[:2]
        )
        k = model.base_constants(q_arm)
        expected = [
            k.K5 * w * w + k.K7 * (tau[0] + tau[1]),
            k.K6 * v * w + k.K8 * (tau[0] - tau[1]),
        ]
        np.testing.assert_allclose(rhs / np.diag(h_bb), expected, rtol=1e-9, atol=1e-12)


def test_base_constants_inertias_equal_reduced_mass_matrix(model: WholeBodyModel) -> None:
    """base_constants' H_vv, H_ωω, H_vω (one CRBA, closed form) equal the (v, ω) block of S_νᵀ M S_ν at random poses."""
    rng = np.random.default_rng(15)
    for _ in range(10):
        q_arm = rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
        k = model.base_constants(q_arm)
        h_bb = model.mass_matrix(model.configuration(q_arm=q_arm))[:2, :2]
        got = [k.effective_mass_kg, k.effective_inertia_kgm2, k.inertia_coupling_kgm]
        np.testing.assert_allclose(
            got, [h_bb[0, 0], h_bb[1, 1], h_bb[0, 1]], rtol=1e-12, atol=1e-12
        )


def test_k7_does_not_depend_on_the_arm(model: WholeBodyModel) -> None:
    """K7 = 1/(r m_e) is the same at every arm pose (the mass does not move with the arm)."""
    rng = np.random.default_rng(8)
    k7 = [
        model.base_constants(rng.uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)).K7
        for _ in range(20)
    ]
    np.testing.assert_allclose(k7, k7[0], rtol=1e-12)


# ----------------------------------------------------------------------------- the arm's reaction
def test_extended_base_equation_holds(model: WholeBodyModel) -> None:
    """For the full model's u̇, H_bb u̇_b + f_b(q, (u_b, 0)) = G_b τ_w + w_arm (the extended (121))."""
    rng = np.random.default_rng(9)
    for _ in range(10):
        q, u = _random_state(model, rng)
        tau = rng.uniform(-5, 5, N_INPUTS)
        u_dot = model.acceleration(q, u, tau)
        u_base = np.r_[u[:2], np.zeros(7)]
        lhs = model.mass_matrix(q)[:2, :2] @ u_dot[:2] + model.velocity_terms(q, u_base)[:2]
        rhs = model.input_matrix[:2, :2] @ tau[:2] + model.arm_reaction_on_base(q, u, u_dot[2:])
        np.testing.assert_allclose(lhs, rhs, rtol=1e-9, atol=1e-9)


def test_base_acceleration_given_arm_motion_matches_full_model(model: WholeBodyModel) -> None:
    """base_acceleration(q, u, τ_w, q̈_a) with the full model's q̈_a returns the full model's (v̇, ω̇)."""
    rng = np.random.default_rng(10)
    for _ in range(10):
        q, u = _random_state(model, rng)
        tau = rng.uniform(-5, 5, N_INPUTS)
        u_dot = model.acceleration(q, u, tau)
        np.testing.assert_allclose(
            model.base_acceleration(q, u, tau[:2], u_dot[2:]), u_dot[:2], rtol=1e-9, atol=1e-9
        )


def test_arm_reaction_vanishes_with_arm_still(model: WholeBodyModel) -> None:
    """w_arm = 0 when q̇_a = 0 and q̈_a = 0, whatever the base does."""
    rng = np.random.default_rng(11)
    q, u = _random_state(model, rng)
    u[2:] = 0.0
    np.testing.assert_allclose(model.arm_reaction_on_base(q, u, np.zeros(7)), 0.0, atol=1e-12)


# ----------------------------------------------------------------------------- energy
def test_power_balance_instantaneous(model: WholeBodyModel) -> None:
    """d/dt (T + V) along the model's motion equals the input power uᵀ G τ (random states, 1e-6 relative)."""
    rng = np.random.default_rng(12)
    h = 1e-6
    for _ in range(10):
        q, u = _random_state(model, rng)
        tau = rng.uniform(-5, 5, N_INPUTS)
        u_dot = model.acceleration(q, u, tau)

        def energy_at(qq: np.ndarray, u: np.ndarray = u) -> float:
            return model.kinetic_energy(qq, u) + model.potential_energy(qq)

        d_energy = (energy_at(model.integrate(q, u, h)) - energy_at(model.integrate(q, u, -h))) / (
            2 * h
        )
        d_energy += u @ model.mass_matrix(q) @ u_dot
        power = u @ model.input_matrix @ tau
        assert abs(d_energy - power) < 1e-6 * max(1.0, abs(power))


def test_energy_balance_integrated(model: WholeBodyModel) -> None:
    """Over 0.2 s of RK4 motion under constant torques, ΔT + ΔV equals ∫ uᵀ G τ dt (1e-4 relative)."""
    rng = np.random.default_rng(13)
    q, u = _random_state(model, rng)
    u *= 0.3
    tau = rng.uniform(-3, 3, N_INPUTS)
    dt = 2.5e-4
    e0 = model.kinetic_energy(q, u) + model.potential_energy(q)
    g_tau = model.input_matrix @ tau
    work, p_prev = 0.0, u @ g_tau
    for _ in range(800):
        q, u = _rk4_step(model, q, u, tau, dt)
        p = u @ g_tau
        work += 0.5 * dt * (p_prev + p)
        p_prev = p
    e1 = model.kinetic_energy(q, u) + model.potential_energy(q)
    assert abs((e1 - e0) - work) < 1e-4 * max(1.0, abs(work))


def test_kinetic_energy_is_quadratic_form_of_h(model: WholeBodyModel) -> None:
    """T = ½ uᵀ H u: Pinocchio's kinetic energy of ν = S_ν u equals the reduced quadratic form."""
    rng = np.random.default_rng(14)
    q, u = _random_state(model, rng)
    assert model.kinetic_energy(q, u) == pytest.approx(
        0.5 * u @ model.mass_matrix(q) @ u, rel=1e-12
    )


# ----------------------------------------------------------------------------- errors
def test_urdf_without_arm_is_refused() -> None:
    """A URDF without the arm joints (twil.urdf) raises ModelError naming them."""
    with pytest.raises(ModelError, match="wam_joint_1"):
        WholeBodyModel(ROBOTS_DIR / "twil.urdf")


def test_wrong_arm_length_is_refused(model: WholeBodyModel) -> None:
    """base_constants with 6 arm angles raises ModelError."""
    with pytest.raises(ModelError):
        model.base_constants(np.zeros(6))


# ----------------------------------------------------------------------------- against PyBullet
WHEEL_TORQUES_NM = np.array([3.0, 1.0])
ARM_AMPLITUDE_RAD = 0.4 * np.array([0.5, 0.3, 0.4, 0.5, 0.4, 0.4, 0.4])
ARM_FREQUENCY_HZ = 1.0
ARM_BANDWIDTH_RAD_S = 20.0
STEPS = 500


@dataclass
class PyBulletRun:
    """One PyBullet run and the model's predictions along it."""

    u_measured: np.ndarray  # (STEPS+1, 9)
    pose_measured: np.ndarray  # (STEPS+1, 3)
    u_dot_measured: np.ndarray  # (STEPS, 9): (u[k+1] - u[k]) / dt, Bullet's semi-implicit step
    u_dot_model: np.ndarray  # (STEPS, 9): model at the measured states
    u_model: np.ndarray  # (STEPS+1, 9): model integrated from the measured start
    pose_model: np.ndarray
    u_frozen_k: np.ndarray  # (STEPS+1, 2): the constant-K base model (arm frozen at q0)
    pose_frozen_k: np.ndarray
    wheel_slip_m_s: np.ndarray  # (STEPS, 2): |v ± b ω - r φ̇|
    wheel_normal_force_n: np.ndarray  # (STEPS, 2)


@pytest.fixture(scope="module")
def pybullet_run(model: WholeBodyModel) -> PyBulletRun:
    import pybullet as pb

    from services.sim.world import World

    q0_arm = np.array(ARM_INITIAL_Q)
    world = World("twil_wam", physics_dt_s=DT_S)
    try:
        world.set_initial_state(dict(zip(ARM_JOINTS, q0_arm)))
        names = list(world.joint_names)
        actuated = list(world.actuated_names)
        j_right, j_left = names.index(RIGHT_WHEEL_JOINT), names.index(LEFT_WHEEL_JOINT)
        j_arm = [names.index(n) for n in ARM_JOINTS]
        slots = [actuated.index(RIGHT_WHEEL_JOINT), actuated.index(LEFT_WHEEL_JOINT)] + [
            actuated.index(n) for n in ARM_JOINTS
        ]
        arm_indices = [world.joint_indices[j] for j in j_arm]
        wheel_links = [world.joint_indices[j_right], world.joint_indices[j_left]]

        def state() -> tuple[np.ndarray, np.ndarray]:
            pos, vel, _ = world.read_joints()
            x, y, theta, v, w = world.base_pose()
            q = model.configuration(
                (x, y, theta), np.array(pos)[j_arm], (pos[j_right], pos[j_left])
            )
            return q, np.r_[v, w, np.array(vel)[j_arm]]

        def step(tau: np.ndarray) -> None:
            efforts = [0.0] * len(actuated)
            for slot, value in zip(slots, tau):
                efforts[slot] = float(value)
            world.step(efforts)

        def hold_arm(force_n_m: float) -> None:
            pb.setJointMotorControlArray(
                world.body,
                arm_indices,
                pb.VELOCITY_CONTROL,
                targetVelocities=[0.0] * 7,
                forces=[force_n_m] * 7,
                physicsClientId=world.cid,
            )

        hold_arm(1e4)
        for _ in range(300):
            step(np.zeros(N_INPUTS))
        hold_arm(0.0)

        arm_inertia = np.diag(model.mass_matrix(model.configuration(q_arm=q0_arm)))[2:]
        wn, two_pi_f = ARM_BANDWIDTH_RAD_S, 2 * np.pi * ARM_FREQUENCY_HZ

        def torque_law(k: int, q: np.ndarray, u: np.ndarray) -> np.ndarray:
            t = k * DT_S
            ref = q0_arm + ARM_AMPLITUDE_RAD * 0.5 * (1 - np.cos(two_pi_f * t))
            ref_rate = ARM_AMPLITUDE_RAD * 0.5 * two_pi_f * np.sin(two_pi_f * t)
            pd = wn**2 * (ref - model.arm_positions(q)) + 2 * wn * (ref_rate - u[2:])
            return np.r_[WHEEL_TORQUES_NM, model.arm_gravity(q) + arm_inertia * pd]

        states = [state()]
        slip, normal = [], []
        r, b = model.wheel_radius_m, model.half_track_m
        for k in range(STEPS):
            step(torque_law(k, *states[-1]))
            states.append(state())
            _, vel, _ = world.read_joints()
            v, w = states[-1][1][:2]
            slip.append((abs(v + b * w - r * vel[j_right]), abs(v - b * w - r * vel[j_left])))
            forces = {link: 0.0 for link in wheel_links}
            for contact in pb.getContactPoints(world.body, world.floor, physicsClientId=world.cid):
                if contact[3] in forces:
                    forces[contact[3]] += contact[9]
            normal.append([forces[link] for link in wheel_links])
    finally:
        world.close()

    u_meas = np.array([s[1] for s in states])
    u_dot_model = np.array(
        [model.acceleration(q, u, torque_law(k, q, u)) for k, (q, u) in enumerate(states[:-1])]
    )
    q, u = states[0][0].copy(), states[0][1].copy()
    frozen = twil_parameters_from_urdf(URDF, q0_arm)
    u_k, pose_k = u[:2].copy(), model.base_pose(q)
    u_model, pose_model, u_frozen, pose_frozen = (
        [u.copy()],
        [pose_k.copy()],
        [u_k.copy()],
        [pose_k.copy()],
    )
    for k in range(STEPS):  # semi-implicit Euler, as Bullet steps
        u = u + DT_S * model.acceleration(q, u, torque_law(k, q, u))
        q = model.integrate(q, u, DT_S)
        u_k = u_k + DT_S * frozen.acceleration(u_k, WHEEL_TORQUES_NM)
        pose_k = integrate_pose(pose_k, u_k[0], u_k[1], DT_S)
        u_model.append(u.copy())
        pose_model.append(model.base_pose(q))
        u_frozen.append(u_k.copy())
        pose_frozen.append(pose_k.copy())
    return PyBulletRun(
        u_measured=u_meas,
        pose_measured=np.array([model.base_pose(s[0]) for s in states]),
        u_dot_measured=np.diff(u_meas, axis=0) / DT_S,
        u_dot_model=u_dot_model,
        u_model=np.array(u_model),
        pose_model=np.array(pose_model),
        u_frozen_k=np.array(u_frozen),
        pose_frozen_k=np.array(pose_frozen),
        wheel_slip_m_s=np.array(slip),
        wheel_normal_force_n=np.array(normal),
    )


def _error_over_range(predicted: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """Max |predicted - measured| over the run, per component, over the range of the measured change."""
    change = np.max(np.abs(measured - measured[0]), axis=0)
    return np.max(np.abs(predicted - measured), axis=0) / change


def test_pybullet_run_keeps_wheel_contact(pybullet_run: PyBulletRun) -> None:
    """The comparison stays where the model holds: both wheels loaded (> 20 N) and rolling (slip < 1 mm/s)."""
    print(
        "min wheel normal force [N]",
        pybullet_run.wheel_normal_force_n.min(axis=0),
        "max slip [m/s]",
        pybullet_run.wheel_slip_m_s.max(axis=0),
    )
    assert pybullet_run.wheel_normal_force_n.min() > 20.0
    assert pybullet_run.wheel_slip_m_s.max() < 1e-3


def test_pybullet_accelerations_match(pybullet_run: PyBulletRun) -> None:
    """At PyBullet's states, the model's u̇ matches PyBullet's within 10 % RMS per component (measured ≤ 7.8 %)."""

    # measured ≤ 3.9 % with Bullet's cone friction, ≤ 7.8 % (arm joints 1 and 2) with the pyramid
    # friction the simulator now uses: per-step contact noise of the solver, which integrates
    # away (the velocity and pose tests below bound the model to 0.2 % and 0.04 mm)
    def rms(x: np.ndarray) -> np.ndarray:  # skipping the torque-onset contact transient (5 steps)
        return np.sqrt(np.mean(x[5:] ** 2, axis=0))

    relative = rms(pybullet_run.u_dot_model - pybullet_run.u_dot_measured) / rms(
        pybullet_run.u_dot_measured
    )
    print("relative RMS acceleration error (v, ω, q1..q7)", np.round(relative, 4))
    assert np.all(relative < 0.10)


def test_pybullet_integrated_velocities_match(pybullet_run: PyBulletRun) -> None:
    """Integrated open loop for 0.5 s, the model's (v, ω, q̇_a) stay within 1 % of PyBullet's range (measured ≤ 0.16 %)."""
    err = _error_over_range(pybullet_run.u_model, pybullet_run.u_measured)
    print("integrated velocity error / range (v, ω, q1..q7)", np.round(err, 4))
    assert np.all(err < 0.01)


def test_pybullet_integrated_pose_matches(pybullet_run: PyBulletRun) -> None:
    """After 0.5 s the model's base pose is within 1 mm and 1 mrad of PyBullet's (measured 0.04 mm, 0.09 mrad)."""
    err = pybullet_run.pose_model[-1] - pybullet_run.pose_measured[-1]
    print(
        "pose error after 0.5 s (x, y, θ)",
        err,
        "pose change",
        pybullet_run.pose_measured[-1] - pybullet_run.pose_measured[0],
    )
    assert np.all(np.abs(err[:2]) < 1e-3) and abs(err[2]) < 1e-3


def test_frozen_k_misses_the_arm_reaction(pybullet_run: PyBulletRun) -> None:
    """The constant-K base model (arm frozen at q0) misses ω by over 30 % of its range, 100× the coupled model's error."""
    coupled = _error_over_range(pybullet_run.u_model[:, :2], pybullet_run.u_measured[:, :2])
    frozen = _error_over_range(pybullet_run.u_frozen_k, pybullet_run.u_measured[:, :2])
    print(
        "ω error / range: coupled",
        coupled[1],
        "frozen K",
        frozen[1],
        "heading error after 0.5 s [rad]: frozen K",
        pybullet_run.pose_frozen_k[-1, 2] - pybullet_run.pose_measured[-1, 2],
    )
    assert frozen[1] > 0.3 and frozen[1] > 100 * coupled[1]


def test_with_payload_equals_the_urdf_carrying_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """K5…K8 of with_payload(m, c) equal those of twil_wam.urdf with the payload as the tool's inertial (#18)."""
    from mobman.models.payload import Payload, urdf_with_payload
    from mobman.resources import robot_file

    payload = Payload(3.0, (0.04, -0.02, 0.05))
    text = urdf_with_payload(robot_file("twil_wam.urdf").read_text(), payload)
    path = tmp_path / "twil_wam_payload.urdf"
    path.write_text(text)
    q_arm = np.array([0.3, -0.9, 0.2, 1.8, -0.4, 0.7, 0.5])
    plain = WholeBodyModel()
    loaded = plain.with_payload(payload.mass_kg, payload.com_in_tool_m)
    a, b = loaded.base_constants(q_arm), WholeBodyModel(path).base_constants(q_arm)
    got, expected = (a.K5, a.K6, a.K7, a.K8), (b.K5, b.K6, b.K7, b.K8)
    assert np.allclose(got, expected, rtol=1e-9, atol=0.0)
    assert plain.payload.mass_kg == 0.0 and loaded.payload == payload
    assert abs(plain.base_constants(q_arm).K8 / a.K8 - 1.0) > 0.01
