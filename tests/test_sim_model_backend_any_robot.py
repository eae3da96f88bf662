"""The model backend on any robot file: third-party arms and bases, and the packaged worlds unchanged.

ModelBackend (services/sim/model_backend.py) builds from a robot file as the PyBullet world does.
Arms: pybullet_data's KUKA iiwa (URDF damping 0.5) and example-robot-data's UR5, against
PyBulletBackend on the same file; URDF friction on a copy of the iiwa; a base carrying an arm:
example-robot-data's TIAGo (fixed casters; its URDF's arm friction in one test). The packaged
worlds are compared with numbers the model backend gave before it took robot files (02f725c).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from mobman.description import RobotFile, load_robot_file
from mobman.description.robot_file import simulated_urdf
from mobman.models.arm_pinocchio import ArmPinocchioModel
from mobman.models.payload import Payload
from mobman.resources import robots_dir
from services.sim.model_backend import ModelBackend, coulomb_impulses
from services.sim.world import PyBulletBackend

DT_S = 0.001
EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "robots"
KUKA_URDF = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
KUKA_JOINTS = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
#: measured 3e-16 (iiwa) and 3e-16 (UR5): the same rigid-body dynamics and the same Euler step
ACCELERATION_REL = 1e-6
#: measured 5e-5 rad after 0.5 s (PyBullet's iterative motor solver lets held joints creep)
FRICTION_AGREEMENT_RAD = 5e-4


def _kuka_file(folder: Path, urdf: Path = KUKA_URDF) -> Path:
    path = folder / "kuka_iiwa.yaml"
    path.write_text(
        "name: kuka_iiwa\n"
        f"urdf: {urdf}\n"
        "groups:\n"
        "  arm:\n"
        "    kind: arm\n"
        f"    joints: [{', '.join(KUKA_JOINTS)}]\n"
        "    tool_frame: lbr_iiwa_link_7\n"
    )
    return path


def _kuka_with_friction(folder: Path, friction_nm: float) -> RobotFile:
    """The iiwa with ``<dynamics friction>`` on every joint (meshes from pybullet_data)."""
    text = KUKA_URDF.read_text()
    assert text.count('<dynamics damping="0.5"/>') == 7
    text = text.replace(
        '<dynamics damping="0.5"/>', f'<dynamics damping="0.5" friction="{friction_nm}"/>'
    ).replace('filename="meshes/', f'filename="{KUKA_URDF.parent}/meshes/')
    urdf = folder / "model.urdf"
    urdf.write_text(text)
    return load_robot_file(_kuka_file(folder, urdf))


def _arm_robot(name: str, folder: Path) -> RobotFile:
    if name == "kuka_iiwa":
        return load_robot_file(_kuka_file(folder))
    return load_robot_file(EXAMPLES / f"{name}.yaml")


def _gravity_model(robot: RobotFile) -> ArmPinocchioModel:
    """Pinocchio's model of the arm the simulators load (held joints welded, bare links massed)."""
    arm = robot.arms[0]
    return ArmPinocchioModel(
        simulated_urdf(robot), arm.joints, arm.tool_frame, robot.locked_positions()
    )


def _start(robot: RobotFile, seed: int) -> dict[str, float]:
    """The arm's initial pose moved by a seeded offset within ±0.3 rad."""
    arm = robot.arms[0]
    rng = np.random.default_rng(seed)
    q0 = np.array(robot.initial_pose(arm.name)) + rng.uniform(-0.3, 0.3, len(arm.joints))
    return dict(zip(arm.joints, q0.tolist()))


@pytest.mark.parametrize("name", ["kuka_iiwa", "ur5", "tiago"])
def test_interfaces_are_pybullets(name: str, tmp_path: Path) -> None:
    """The model backend offers the PyBullet world's joints, order, groups, limits and bases."""
    robot = _arm_robot(name, tmp_path)
    model, world = ModelBackend(robot), PyBulletBackend(robot)
    try:
        assert model.joint_names == world.joint_names
        assert model.actuated_names == world.actuated_names
        assert model.effort_limits == world.effort_limits
        assert model.robots == world.robots
        assert model.bases == world.bases
        assert model.initial_positions == world.initial_positions
        dynamics = [(j.damping, j.friction) for j in model.joints]
        assert dynamics == [(j.damping, j.friction) for j in world.joints]
    finally:
        world.close()


@pytest.mark.parametrize("name", ["kuka_iiwa", "ur5"])
def test_gravity_torques_hold_the_arm(name: str, tmp_path: Path) -> None:
    """Given ArmPinocchioModel's g(q0), the arm stays at q0 for 1 s (drift < 1e-9 rad)."""
    robot = _arm_robot(name, tmp_path)
    start = _start(robot, seed=1)
    q0 = np.array(list(start.values()))
    g = _gravity_model(robot).gravity(q0)
    backend = ModelBackend(robot)
    backend.set_initial_state(start)
    slots = [backend.joint_names.index(j) for j in start]
    for _ in range(1000):
        backend.step(g.tolist())
    drift = np.abs(np.array(backend.read_joints()[0])[slots] - q0).max()
    assert drift < 1e-9


@pytest.mark.parametrize("name", ["kuka_iiwa", "ur5"])
def test_torque_step_accelerations_match_pybullet(name: str, tmp_path: Path) -> None:
    """g(q0) plus a seeded torque step: the mean accelerations over 50 ms are PyBullet's."""
    robot = _arm_robot(name, tmp_path)
    start = _start(robot, seed=2)
    g = _gravity_model(robot).gravity(np.array(list(start.values())))
    rng = np.random.default_rng(3)
    step = rng.uniform(-1.0, 1.0, len(g)) * 0.05 * np.array(robot_limits(robot))
    accelerations = {}
    for backend in (ModelBackend(robot), PyBulletBackend(robot)):
        backend.set_initial_state(start)
        slots = [backend.joint_names.index(j) for j in start]
        for _ in range(50):
            backend.step((g + step).tolist())
        accelerations[backend.backend] = np.array(backend.read_joints()[1])[slots] / 0.05
        backend.close()
    model, pybullet = accelerations["model"], accelerations["pybullet"]
    assert np.linalg.norm(pybullet) > 1.0
    assert np.linalg.norm(model - pybullet) <= ACCELERATION_REL * np.linalg.norm(pybullet)


def robot_limits(robot: RobotFile) -> list[float]:
    """The arm's effort limits [N·m], in its joints' order."""
    return [robot.effort_limits[j] for j in robot.arms[0].joints]


def test_friction_holds_an_arm_it_can_balance(tmp_path: Path) -> None:
    """With 3 N·m URDF friction, g(q0) plus torques below it leave the iiwa exactly at q0."""
    robot = _kuka_with_friction(tmp_path, 3.0)
    start = _start(robot, seed=4)
    q0 = np.array(list(start.values()))
    model = _gravity_model(robot)
    backend = ModelBackend(robot)
    backend.set_initial_state(start)
    amplitude = np.array([2.9, 2.9, 2.0, 2.0, 1.0, 1.0, 0.5])
    for k in range(500):
        q = np.array(backend.read_joints()[0])
        backend.step((model.gravity(q) + amplitude * math.sin(0.01 * k)).tolist())
    assert backend.read_joints()[0] == q0.tolist()


def test_friction_agrees_with_pybullet(tmp_path: Path) -> None:
    """With 3 N·m URDF friction and torques that make joints stick and slip, PyBullet's motion."""
    robot = _kuka_with_friction(tmp_path, 3.0)
    start = _start(robot, seed=5)
    model = _gravity_model(robot)
    amplitude = np.array([6.0, 6.0, 5.0, 5.0, 4.0, 4.0, 3.5])
    finals = {}
    for backend in (ModelBackend(robot), PyBulletBackend(robot)):
        backend.set_initial_state(start)
        for k in range(500):
            q = np.array(backend.read_joints()[0])
            backend.step((model.gravity(q) + amplitude * math.sin(0.01 * k)).tolist())
        finals[backend.backend] = np.array(backend.read_joints()[0])
        backend.close()
    moved = np.abs(finals["model"] - np.array(list(start.values())))
    assert moved.max() > 0.05
    assert np.abs(finals["model"] - finals["pybullet"]).max() < FRICTION_AGREEMENT_RAD


def test_coulomb_impulses_meet_the_friction_conditions() -> None:
    """Seeded random problems: each joint is held inside its bound or slides at it, braked."""
    rng = np.random.default_rng(6)
    for _ in range(500):
        n = int(rng.integers(1, 10))
        root = rng.normal(size=(n, n))
        delassus = root @ root.T + 0.01 * np.eye(n)
        rates = rng.normal(size=n) * rng.uniform(0.1, 10.0)
        bounds = rng.uniform(0.01, 2.0, size=n)
        lam = coulomb_impulses(rates, delassus, bounds)
        after = rates + delassus @ lam
        assert np.all(np.abs(lam) <= bounds)
        held = np.abs(lam) < bounds
        assert np.abs(after[held]).max(initial=0.0) < 1e-9
        assert np.all(after[~held] * np.sign(lam[~held]) <= 1e-9)


# ---------------------------------------------------------------------------- TIAGo
def _tiago_with_friction(folder: Path) -> RobotFile:
    """The TIAGo with its URDF's arm friction (1 N·m), which its example robot file leaves out."""
    spec = (EXAMPLES / "tiago.yaml").read_text()
    assert "joint_friction: false" in spec
    path = folder / "tiago.yaml"
    path.write_text(spec.replace("joint_friction: false", "joint_friction: true"))
    return load_robot_file(path)


def _tiago_run(
    wheel_torques: tuple[float, float], steps: int = 1000, robot: RobotFile | None = None
) -> ModelBackend:
    """The TIAGo given wheel torques, its arm g(q) (PyBullet's robot), for ``steps`` steps."""
    robot = robot or load_robot_file(EXAMPLES / "tiago.yaml")
    model = _gravity_model(robot)
    backend = ModelBackend(robot)
    names = backend.actuated_names
    wheels = [names.index(w) for w in robot.bases[0].wheels]
    arm = robot.arms[0].joints
    arm_inputs = [names.index(j) for j in arm]
    arm_slots = [backend.joint_names.index(j) for j in arm]
    for _ in range(steps):
        tau = np.zeros(len(names))
        tau[wheels] = wheel_torques
        tau[arm_inputs] = model.gravity(np.array(backend.read_joints()[0])[arm_slots])
        backend.step(tau.tolist())
    return backend


def test_tiago_has_its_base_and_arm_groups() -> None:
    """The TIAGo's base group has its wheels, its arm group its 7 joints; held joints are welded."""
    robot = load_robot_file(EXAMPLES / "tiago.yaml")
    backend = ModelBackend(robot)
    groups = {r: tuple(backend.joint_names[i] for i in s) for r, s in backend.robots.items()}
    assert groups == {"base": robot.bases[0].wheels, "arm": robot.arms[0].joints}
    assert backend.bases == {"base": 0}
    assert not set(robot.hold) & set(backend.joint_names)


def test_tiago_wheel_torques_drive_it_forward() -> None:
    """1 N·m on both wheels for 1 s: the TIAGo rolls forward, more than 10 cm, nearly straight."""
    x, y, theta, v, _ = _tiago_run((1.0, 1.0)).base_pose()
    assert x > 0.1 and v > 0.1
    assert abs(y) < 0.1 * x and abs(theta) < 0.2


def test_tiago_opposite_torques_turn_it() -> None:
    """+1 N·m right, −1 N·m left for 1 s: the TIAGo turns left on the spot."""
    x, y, theta, _, omega = _tiago_run((1.0, -1.0)).base_pose()
    assert theta > 1.0 and omega > 1.0
    assert math.hypot(x, y) < 0.01


def test_two_tiago_runs_with_friction_are_bit_identical(tmp_path: Path) -> None:
    """The whole-body model with the arm's URDF friction is deterministic: two runs, one state."""
    robot = _tiago_with_friction(tmp_path)
    assert any(j.friction > 0.0 for j in ModelBackend(robot).actuated)
    first, second = _tiago_run((0.7, -0.2), 300, robot), _tiago_run((0.7, -0.2), 300, robot)
    assert first.read_joints() == second.read_joints()
    assert first.base_pose() == second.base_pose()


# ---------------------------------------------------------------------------- root off the axle
ROOT_OFFSET_M = (0.3, 0.05, 0.1)


def _with_root_off_the_axle(world: str, folder: Path) -> Path:
    """A packaged world whose URDF has a 1 pg root link ``ROOT_OFFSET_M`` below-behind the axle."""
    cx, cy, cz = ROOT_OFFSET_M
    root = (
        '<link name="footprint"><inertial><mass value="1e-12"/>'
        '<inertia ixx="1e-15" iyy="1e-15" izz="1e-15" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="footprint_joint" type="fixed"><parent link="footprint"/>'
        f'<child link="twil_base_link"/><origin xyz="{cx} {cy} {cz}" rpy="0 0 0"/></joint>'
    )
    text = (robots_dir() / f"{world}.urdf").read_text()
    head = text.index(">", text.index("<robot")) + 1
    (folder / f"{world}.urdf").write_text(text[:head] + root + text[head:])
    spec = (robots_dir() / f"{world}.yaml").read_text()
    spec = spec.replace("model_urdf: wam.urdf", "").replace(f"name: {world}", "name: offset")
    path = folder / f"{world}.yaml"
    path.write_text(spec)
    return path


@pytest.mark.parametrize("world", ["twil", "twil_wam"])
def test_a_root_off_the_axle_reports_the_roots_motion(world: str, tmp_path: Path) -> None:
    """Ground truth is the root link's: the same motion as the packaged world, moved by the offset."""
    cx, cy, cz = ROOT_OFFSET_M
    plain = ModelBackend(world)
    offset = ModelBackend(str(_with_root_off_the_axle(world, tmp_path)))
    theta0 = 0.4
    plain.set_initial_state(None, (1.0, 2.0, theta0))
    c, s = math.cos(theta0), math.sin(theta0)
    offset.set_initial_state(None, (1.0 - c * cx + s * cy, 2.0 - s * cx - c * cy, theta0))
    rng = np.random.default_rng(8)
    scale = np.array([2.0, 2.0, 5.0, 5.0, 3.0, 3.0, 1.0, 1.0, 0.2])[: len(plain.actuated)]
    for _ in range(300):
        tau = (rng.uniform(-1.0, 1.0, len(scale)) * scale).tolist()
        plain.step(tau)
        offset.step(tau)
    x, y, theta, v, omega = plain.base_pose()
    xo, yo, thetao, vo, omegao = offset.base_pose()
    c, s = math.cos(thetao), math.sin(thetao)
    assert (xo + c * cx - s * cy, yo + s * cx + c * cy) == pytest.approx((x, y), abs=1e-9)
    assert (thetao, vo, omegao) == pytest.approx((theta, v + cy * omega, omega), abs=1e-9)
    (_, _, height), _, velocity, _ = offset.base_state()
    assert height == pytest.approx(plain.wheel_radius_m - cz, abs=1e-12)
    expected = (v * math.cos(theta) - omega * (yo - y), v * math.sin(theta) + omega * (xo - x))
    assert velocity[:2] == pytest.approx(expected, abs=1e-9)


# ---------------------------------------------------------------------------- packaged worlds
WAM_Q0 = {f"wam_joint_{i}": a for i, a in enumerate((0.3, 0.8, -0.2, 1.4, 0.1, 0.5, 0.0), 1)}
ARM_SCALE = [20.0, 20.0, 10.0, 10.0, 2.0, 2.0, 0.5]
#: case → (world, seed, steps, effort scale, initial joints, initial base, copies, payload,
#: substeps), and what the model backend of commit 02f725c gave: the SHA-256 of every step's
#: joints and ground truth, the final joint positions and copy 1's base pose
PACKAGED: dict[str, tuple[tuple, str, list[float], list[float]]] = {
    "twil": (
        ("twil", 1, 400, [1.0, 1.0], None, None, 1, None, 1),
        "563a69e9713d761b2579b33be5608fe4ff44d890561cbf15b6f17e3df2b383a1",
        [-0.02687881337553584, 0.0034621269604217225, 0.0, 0.0],
        [
            -0.0011708210055934292,
            5.476840681910263e-06,
            -0.009422652278247678,
            0.0033535627208171074,
            -0.04312119103168384,
        ],
    ),
    "wam at its limits": (
        ("wam", 4, 300, [80.0, 80.0, 40.0, 40.0, 8.0, 8.0, 2.0], None, None, 1, None, 2),
        "f0941d9c9ce0a749c0037464ac9f9391882851ffb10cc0a40793855380c4910a",
        [
            1.9621169635793252,
            1.976270907056663,
            1.4524671523376274,
            0.47824456973697677,
            1.2520745251111332,
            0.8340312748317376,
            -2.168134577213379,
        ],
        [],
    ),
    "wam with a payload": (
        ("wam", 5, 200, ARM_SCALE, WAM_Q0, None, 1, Payload(1.5, (0.0, 0.0, 0.05)), 1),
        "92abf78f7c6e8bf4a92279e364696544588af13ebe35e8588eb455469949dcc8",
        [
            0.22288365705547186,
            1.0815869588007108,
            0.17702652270584182,
            1.5505330985654044,
            -1.7454253953061352,
            1.4572256348433785,
            -0.47123509306522077,
        ],
        [],
    ),
    "twil_wam": (
        ("twil_wam", 6, 300, [1.0, 1.0, *ARM_SCALE], WAM_Q0, (1.0, 2.0, 0.3), 1, None, 1),
        "08552f3addaf1475b6b562a3db4dbec9e4fe8673084411763badb8a51fde1913",
        [
            -0.015947397156637844,
            -0.12625796689430613,
            0.0,
            0.0,
            0.24441242435725416,
            1.5039001030579582,
            -0.2618108753619682,
            1.5808597046067596,
            0.6168045198928575,
            -0.2292839273166782,
            1.1879621797124633,
        ],
        [
            0.993240727585411,
            1.9977945303319649,
            0.3342579409123192,
            0.002455451098118417,
            0.12039246339133954,
        ],
    ),
    "twil_wam, 2 copies, at its limits": (
        (
            "twil_wam",
            7,
            150,
            [3.0, 3.0, 60.0, 60.0, 30.0, 30.0, 6.0, 6.0, 1.5] * 2,
            None,
            None,
            2,
            None,
            2,
        ),
        "27d92595a4caccd1950ae1a3b6daca195d9591a5f3e6bf70494a0e07949573b8",
        [
            0.1106490579970786,
            0.16896168354470592,
            0.0,
            0.0,
            -0.5751537680535377,
            -0.38449267717140395,
            -0.19533597091339663,
            2.6763468192708486,
            -4.475257975341057,
            -1.271459581915593,
            1.8834090381809105,
            0.10770167907205896,
            -0.1270487687404905,
            0.0,
            0.0,
            -0.7638655302487032,
            -0.10327306860966755,
            -0.3172888935738172,
            1.9693554423549016,
            -1.7453803288886836,
            -1.5966169585766574,
            -0.19081386360643474,
        ],
        [
            0.01397041580223055,
            0.0003829425572793338,
            -0.018109511039635873,
            0.2691763996289082,
            -2.010099935700493,
        ],
    ),
}


@pytest.mark.parametrize("case", list(PACKAGED))
def test_packaged_worlds_give_what_they_gave(case: str) -> None:
    """Seeded random efforts on a packaged world: bit for bit the states of the earlier backend."""
    (world, seed, steps, scale, joints, base, copies, payload, substeps), digest, final, pose = (
        PACKAGED[case]
    )
    backend = ModelBackend(world, copies=copies, payload=payload)
    if joints is not None or base is not None:
        backend.set_initial_state(joints, base)
    rng = np.random.default_rng(seed)
    trace = hashlib.sha256()
    for _ in range(steps):
        tau = rng.uniform(-1.0, 1.0, size=len(backend.actuated)) * np.array(scale)
        backend.step(tau.tolist(), substeps=substeps)
        trace.update(repr(backend.read_joints()).encode())
        for k in range(copies if backend.bases else 0):
            trace.update(repr((backend.base_pose(k), backend.base_state(k))).encode())
    assert backend.read_joints()[0] == final
    assert (list(backend.base_pose()) if backend.bases else []) == pose
    assert trace.hexdigest() == digest
