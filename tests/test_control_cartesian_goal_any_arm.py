"""cartesian_goal on any arm group of a robot file (numerical IK in the URDF root frame), driven in-process and through a lockstep stack."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pybullet_data
import pytest
import yaml

from mobman.control.cartesian_goal import CartesianGoalController
from mobman.control.context import ControllerContext
from mobman.control.interface import JointStateView
from mobman.description import load_robot_file
from mobman.description.package_path import cmeel_share
from mobman.models.arm_ik import JointLimits
from mobman.models.urdf_kinematics import quaternion_xyzw
from mobman.msgs.types import CartesianTarget

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "robots"
KUKA_JOINTS = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]
DT = 1e-3


def kuka_robot_file(folder: Path) -> Path:
    """A robot file of pybullet_data's kuka_iiwa: one arm group, joints 1-7, tool at link 7."""
    path = folder / "kuka_iiwa.yaml"
    urdf = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    body = {
        "name": "kuka_iiwa",
        "urdf": str(urdf),
        "groups": {"arm": {"kind": "arm", "joints": KUKA_JOINTS, "tool_frame": "lbr_iiwa_link_7"}},
    }
    path.write_text(yaml.safe_dump(body))
    return path


def robot_path(name: str, folder: Path) -> Path:
    """The robot file of ``name`` (skips the example-robot-data arms when it is missing)."""
    if name == "kuka_iiwa":
        return kuka_robot_file(folder)
    share = cmeel_share()
    if share is None or not (share / "example-robot-data").is_dir():
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return EXAMPLES / f"{name}.yaml"


def active_controller(path: Path) -> tuple[CartesianGoalController, np.ndarray]:
    """cartesian_goal configured on the robot file's arm group and active at its initial pose."""
    robot = load_robot_file(path)
    c = CartesianGoalController("cart")
    c.configure({}, ControllerContext(robot=robot, group="arm"))
    q0 = np.array(robot.initial_pose("arm"), dtype=float)
    c.activate(state(c, q0))
    return c, q0


def state(
    c: CartesianGoalController, q: np.ndarray, qd: np.ndarray | None = None
) -> JointStateView:
    """The arm's joint state at q (at rest unless qd is given)."""
    n = len(q)
    return JointStateView(c.joints, q, np.zeros(n) if qd is None else qd, np.zeros(n))


def target_of(pose: np.ndarray) -> CartesianTarget:
    """The CartesianTarget of a 4×4 tool pose."""
    return CartesianTarget(
        position_m=tuple(float(v) for v in pose[:3, 3]),
        quaternion_xyzw=tuple(float(v) for v in quaternion_xyzw(pose[:3, :3])),
    )


def reachable_pose(c: CartesianGoalController, q0: np.ndarray, seed: int) -> np.ndarray:
    """The tool pose of a seeded configuration within 0.4 rad per joint of q0, inside the limits."""
    limits = JointLimits.of_model(c._ik_model)
    rng = np.random.default_rng(seed)
    q = np.clip(q0 + rng.uniform(-0.4, 0.4, len(q0)), limits.lower, limits.upper)
    return c._ik_model.tool_pose_in_root(q)


ARMS = ("ur5", "panda", "kuka_iiwa")


@pytest.mark.parametrize("name", ARMS)
def test_a_reachable_target_is_accepted_and_its_trajectory_ends_at_the_pose(name, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A reachable CartesianTarget is accepted; FK at the trajectory's end is the target within 1e-6 m and 1e-5 rad, inside the joint limits."""
    c, q0 = active_controller(robot_path(name, tmp_path))
    goal = reachable_pose(c, q0, seed=5)
    res = c.update(0, 0.0, DT, state(c, q0), target_of(goal))
    assert res.ok, res.error
    assert c.accepted_references == 1 and c.rejected_references == 0, c.last_reference_error
    assert c.trajectory is not None
    q_end = np.asarray(c.trajectory.at_time(c.trajectory.duration)[0])
    reached = c._ik_model.tool_pose_in_root(q_end)
    assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) <= 1e-6 + 1e-9
    assert np.linalg.norm(pin.log3(reached[:3, :3].T @ goal[:3, :3])) <= 1e-5 + 1e-9
    limits = JointLimits.of_model(c._ik_model)
    assert np.all(q_end >= limits.lower) and np.all(q_end <= limits.upper)


@pytest.mark.parametrize("name", ARMS)
def test_an_unreachable_target_is_rejected_with_a_reason_and_the_arm_keeps_its_trajectory(
    name, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    """A target 2 m beyond the tool is rejected (UnreachableError and its residuals); the trajectory under way is unchanged."""
    c, q0 = active_controller(robot_path(name, tmp_path))
    c.update(0, 0.0, DT, state(c, q0), target_of(reachable_pose(c, q0, seed=9)))
    before, end_before = c.trajectory, c.goal_position().copy()
    far = c._ik_model.tool_pose_in_root(q0)
    far[:3, 3] += (2.0, 0.0, 0.0)
    res = c.update(1, DT, DT, state(c, q0), target_of(far))
    assert res.ok, res.error
    assert c.rejected_references == 1
    assert c.last_reference_error.startswith("UnreachableError: no joint angles")
    assert " m and " in c.last_reference_error
    assert c.trajectory is before and np.array_equal(c.goal_position(), end_before)


def test_an_arm_angle_is_refused_on_an_arm_without_the_wams_ik(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """arm_angle_rad (the WAM's φ) on the kuka_iiwa is rejected, naming it; no trajectory is started."""
    c, q0 = active_controller(kuka_robot_file(tmp_path))
    goal = reachable_pose(c, q0, seed=3)
    ref = CartesianTarget(
        position_m=tuple(goal[:3, 3]),
        quaternion_xyzw=tuple(quaternion_xyzw(goal[:3, :3])),
        arm_angle_rad=0.3,
    )
    c.update(0, 0.0, DT, state(c, q0), ref)
    assert c.rejected_references == 1 and "arm_angle_rad" in c.last_reference_error
    assert c.trajectory is None


@pytest.mark.parametrize("robot", ["wam", "twil_wam"])
def test_the_thesis_wam_keeps_the_analytic_ik_at_the_requested_arm_angle(robot) -> None:  # type: ignore[no-untyped-def]
    """On the packaged wam and twil_wam robot files the solution has the requested arm angle φ (the analytic IK, shoulder frame)."""
    from mobman.models import wam, wam_ik

    c = CartesianGoalController("cart")
    c.configure({}, ControllerContext(robot=load_robot_file(robot), group="wam"))
    c.activate(state(c, wam.INITIAL.copy()))
    phi = wam_ik.arm_angle(wam.INITIAL) + 0.2
    pose = wam.forward_kinematics(wam.INITIAL + 0.05)
    ref = CartesianTarget(
        position_m=tuple(pose[:3, 3]),
        quaternion_xyzw=tuple(quaternion_xyzw(pose[:3, :3])),
        arm_angle_rad=phi,
    )
    c.update(0, 0.0, DT, state(c, wam.INITIAL.copy()), ref)
    assert c.accepted_references == 1, c.last_reference_error
    assert math.remainder(wam_ik.arm_angle(c.goal_position()) - phi, 2 * math.pi) == pytest.approx(
        0.0, abs=1e-9
    )
    np.testing.assert_allclose(wam.forward_kinematics(c.goal_position()), pose, atol=1e-9)


def test_the_kuka_tool_reaches_the_target_in_closed_loop(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """On a plant of its own model (1 ms, semi-implicit Euler) the kuka_iiwa's tool ends within 0.1 mm and 1 mrad of the target."""
    c, q0 = active_controller(kuka_robot_file(tmp_path))
    plant = c._ik_model
    goal = reachable_pose(c, q0, seed=21)
    q, qd = q0.copy(), np.zeros(len(q0))
    steps = 0
    while steps < 20000:
        res = c.update(
            steps, steps * DT, DT, state(c, q, qd), target_of(goal) if steps == 0 else None
        )
        assert res.ok, res.error
        qdd = np.linalg.solve(plant.mass_matrix(q), res.efforts - plant.nonlinear_effects(q, qd))
        qd = qd + DT * qdd
        q = q + DT * qd
        steps += 1
        if c.trajectory is not None and steps * DT > c.trajectory.duration + 1.0:
            break
    assert c.rejected_references == 0, c.last_reference_error
    reached = plant.tool_pose_in_root(q)
    assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) < 1e-4
    assert np.linalg.norm(pin.log3(reached[:3, :3].T @ goal[:3, :3])) < 1e-3


def test_the_kuka_tool_reaches_the_target_through_a_lockstep_stack(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A CartesianTarget published to an arm_cartesian controller of a generated host (PyBullet, lockstep) brings the kuka_iiwa's tool within 0.1 mm and 1 mrad of it."""
    from mobman.control.generate import controllers_for_robot, host_of_group
    from mobman.msgs import JointEffortCommand
    from mobman.scenarios.harness import HostSpec, Stack, claims_for, joint_rows

    path = kuka_robot_file(tmp_path)
    robot = load_robot_file(path)
    config = controllers_for_robot(robot)
    config["arm_cartesian"] = {**config["arm_trajectory"], "type": "cartesian_goal"}
    config_path = tmp_path / "controllers.yaml"
    config_path.write_text(yaml.safe_dump(config, sort_keys=False))
    c, q0 = active_controller(path)  # the same arm model, for the target and the check
    goal = reachable_pose(c, q0, seed=13)
    stack = Stack(str(path), [], {}, log_dir=tmp_path / "logs")
    assert stack.log_dir is not None
    stack.log_dir.mkdir(parents=True, exist_ok=True)
    stack.hosts = [
        HostSpec(
            "services.ctrl",
            host_of_group("arm"),
            ("arm_cartesian",),
            config_path,
            ("--robot", "arm", "--robot-file", str(path), "--status-every", "1", "--no-preload"),
        )
    ]
    stack.claims.update(claims_for("arm_cartesian", robot.group("arm").actuated))
    with stack as s:
        s.set_initial_state(dict(zip(robot.group("arm").joints, (float(v) for v in q0))))
        states = s.joint_states("arm")
        commands = s.collect(s.keys.effort_command("arm", "arm_cartesian"), JointEffortCommand)
        s.step(1)
        s.publish(s.keys.reference("arm", "arm_cartesian"), target_of(goal))
        time.sleep(0.05)
        for _ in range(3):  # 6 s in chunks, drained
            s.step(2000)
            states.messages()
            commands.messages()
        time.sleep(0.1)
        _, q, _, _ = joint_rows(states.messages(), robot.group("arm").joints)
    reached = c._ik_model.tool_pose_in_root(q[-1])
    assert np.linalg.norm(reached[:3, 3] - goal[:3, 3]) < 1e-4
    assert np.linalg.norm(pin.log3(reached[:3, :3].T @ goal[:3, :3])) < 1e-3
