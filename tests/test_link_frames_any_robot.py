"""Per-link transforms of robot files nobody here wrote: example-robot-data's TIAGo (a base and an arm), UR5 and Panda (fixed arms)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mobman.description.package_path import cmeel_share
from mobman.description.robot_file import load_robot_file, simulated_urdf
from mobman.errors import ConfigError
from mobman.models.urdf_kinematics import UrdfKinematics, pose_from_position_quaternion
from mobman.msgs import BasePose, JointState
from mobman.viz.link_frames import LinkFrameStream, LinkTransform, world_urdf

EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "robots"
TIAGO = EXAMPLES / "tiago.yaml"
UR5 = EXAMPLES / "ur5.yaml"
PANDA = EXAMPLES / "panda.yaml"

pytestmark = pytest.mark.skipif(
    cmeel_share() is None or not (cmeel_share() / "example-robot-data").is_dir(),  # type: ignore[operator]
    reason="example-robot-data is not installed (pip install example-robot-data)",
)


def _state(robot: str, names: tuple[str, ...], positions: tuple[float, ...]) -> JointState:
    return JointState(
        robot=robot,
        tick=0,
        stamp_ns=0,
        names=names,
        position=positions,
        velocity=(0.0,) * len(names),
        effort=(0.0,) * len(names),
    )


def _pose(robot: str, x: float, y: float, theta: float) -> BasePose:
    return BasePose(
        robot=robot,
        frame="world",
        tick=0,
        stamp_ns=0,
        x_m=x,
        y_m=y,
        theta_rad=theta,
        v_m_s=0.0,
        omega_rad_s=0.0,
    )


def _matrix(transform: LinkTransform) -> np.ndarray:
    m = json.loads(transform.payload)
    t, r = m["translation"], m["rotation"]
    assert (m["parent_frame_id"], m["child_frame_id"]) == (
        transform.parent_frame,
        transform.child_frame,
    )
    return pose_from_position_quaternion((t["x"], t["y"], t["z"]), (r["x"], r["y"], r["z"], r["w"]))


def _planar(x: float, y: float, theta: float) -> np.ndarray:
    """A pose on the floor (z = 0)."""
    c, s = math.cos(theta), math.sin(theta)
    out = np.eye(4)
    out[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    out[:3, 3] = (x, y, 0.0)
    return out


def _in_world(transforms: list[LinkTransform], frame: str) -> np.ndarray:
    """``frame`` in ``world``, composed from the transforms (each child once)."""
    by_child = {t.child_frame: t for t in transforms}
    assert len(by_child) == len(transforms)
    pose = np.eye(4)
    while frame != "world":
        t = by_child[frame]
        pose = _matrix(t) @ pose
        frame = t.parent_frame
    return pose


def _below(kinematics: UrdfKinematics, joint: str) -> set[tuple[str, str]]:
    """(parent, child) of ``joint`` and of every joint below its child."""
    first = kinematics.joint_by_name[joint]
    links = {first.child_link}
    out = {(first.parent_link, first.child_link)}
    for j in kinematics.joints:  # parents come before children in the URDF's joint order
        if j.parent_link in links:
            links.add(j.child_link)
            out.add((j.parent_link, j.child_link))
    return out


def _pinocchio_in_root(urdf: Path, q: dict[str, float], frame: str) -> np.ndarray:
    """``frame`` in the root link by Pinocchio's forward kinematics (root welded; other joints at 0)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    config = pin.neutral(model)
    for name, value in q.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:  # continuous: (cos, sin)
            config[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            config[joint.idx_q] = value
    pin.framesForwardKinematics(model, data, config)
    return np.asarray(data.oMf[model.getFrameId(frame)].homogeneous)


def test_world_urdf_is_the_simulated_urdf_of_any_robot_file() -> None:
    """world_urdf of a robot file's path is its simulated URDF (held joints welded) and its base."""
    robot = load_robot_file(TIAGO)
    path, fixed = world_urdf(str(TIAGO))
    assert path == simulated_urdf(robot) and fixed is False
    kinematics = UrdfKinematics.from_file(path)
    assert not kinematics.joint_by_name["torso_lift_joint"].movable
    assert world_urdf(UR5)[1] is True


def test_a_robot_file_that_does_not_load_names_the_key() -> None:
    """An unknown robot name is a ConfigError on the key ``world``."""
    with pytest.raises(ConfigError) as info:
        LinkFrameStream.for_world("no_such_robot")
    assert info.value.key == "world"


def test_tiago_arm_state_gives_exactly_the_arm_links() -> None:
    """A JointState of ``arm`` naming the arm joints gives one transform per link the arm moves (arm_1_link down to the tool frames), frames as in the URDF."""
    stream = LinkFrameStream.for_world(TIAGO)
    arm = load_robot_file(TIAGO).groups["arm"].state_joints
    transforms = stream.add(_state("arm", arm, tuple(0.1 * (i + 1) for i in range(len(arm)))))
    got = [(t.parent_frame, t.child_frame) for t in transforms]
    assert len(got) == len(set(got))
    assert set(got) == _below(stream.kinematics, "arm_1_joint")
    assert {"arm_7_link", "arm_tool_link"} <= {child for _, child in got}


def test_tiago_every_link_comes_with_one_group() -> None:
    """The base's and the arm's states together give every URDF joint's transform exactly once; the torso and head (held) come with the base."""
    stream = LinkFrameStream.for_world(TIAGO)
    robot = load_robot_file(TIAGO)
    children: list[str] = []
    for name, group in robot.groups.items():
        names = group.state_joints
        children += [t.child_frame for t in stream.add(_state(name, names, (0.0,) * len(names)))]
        if name == "base":
            base_children = set(children)
    assert sorted(children) == sorted(j.child_link for j in stream.kinematics.joints)
    assert {"base_link", "torso_lift_link", "head_2_link", "wheel_left_link"} <= base_children


def test_tiago_ground_truth_of_the_base_places_the_root() -> None:
    """A BasePose of ``base`` in frame world gives world → base_footprint (on the floor); the arm's or a copy's gives nothing."""
    stream = LinkFrameStream.for_world(TIAGO)
    [root] = stream.add(_pose("base", 1.5, -0.25, 0.7))
    assert (root.parent_frame, root.child_frame) == ("world", "base_footprint")
    np.testing.assert_allclose(_matrix(root), _planar(1.5, -0.25, 0.7), atol=1e-12)
    assert stream.add(_pose("arm", 1.0, 0.0, 0.0)) == []
    assert stream.add(_pose("base_2", 1.0, 0.0, 0.0)) == []
    wheels = load_robot_file(TIAGO).groups["base"].state_joints
    assert stream.add(_state("base_2", wheels, (0.0, 0.0))) == []


def test_tiago_tool_frame_equals_pinocchio_forward_kinematics() -> None:
    """The world → arm_tool_link chain composed from the ground truth's, the base's and the arm's transforms equals Pinocchio's forward kinematics of the robot's URDF (torso and head at their hold positions) at that base pose to 1e-9."""
    stream = LinkFrameStream.for_world(TIAGO)
    robot = load_robot_file(TIAGO)
    arm = robot.groups["arm"].state_joints
    wheels = robot.groups["base"].state_joints
    q_arm = (0.6, -1.0, -0.5, 1.6, -1.2, 1.0, 0.3)
    transforms = stream.add(_pose("base", 0.4, 0.3, -1.1))
    transforms += stream.add(_state("base", wheels, (2.0, -1.0)))
    transforms += stream.add(_state("arm", arm, q_arm))
    q = robot.hold | dict(zip(arm, q_arm)) | dict(zip(wheels, (2.0, -1.0)))
    expected = _planar(0.4, 0.3, -1.1) @ _pinocchio_in_root(robot.urdf_path, q, "arm_tool_link")
    np.testing.assert_allclose(_in_world(transforms, "arm_tool_link"), expected, atol=1e-9)


def test_ur5_fixed_base_tool_frame_equals_pinocchio_at_the_origin() -> None:
    """The UR5 (fixed base, root link ``world``): its arm's state alone chains world → tool0, equal to Pinocchio's forward kinematics to 1e-9; no world → world transform."""
    stream = LinkFrameStream.for_world(UR5)
    robot = load_robot_file(UR5)
    arm = robot.groups["arm"].state_joints
    q_arm = (0.5, -1.2, 1.2, -1.8, -1.4, 0.4)
    transforms = stream.add(_state("arm", arm, q_arm))
    assert stream.kinematics.root_link == "world"
    assert all(t.child_frame != "world" for t in transforms)
    expected = _pinocchio_in_root(robot.urdf_path, dict(zip(arm, q_arm)), "tool0")
    np.testing.assert_allclose(_in_world(transforms, "tool0"), expected, atol=1e-9)


def test_panda_fixed_base_root_stands_at_the_origin() -> None:
    """The Panda (fixed base): the arm's state gives world → panda_link0 (identity) and chains world → panda_hand_tcp and the left finger (held at 0.02 m) as Pinocchio's forward kinematics of the URDF to 1e-9."""
    stream = LinkFrameStream.for_world(PANDA)
    robot = load_robot_file(PANDA)
    arm = robot.groups["arm"].state_joints
    q_arm = (0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5)
    transforms = stream.add(_state("arm", arm, q_arm))
    [root] = [t for t in transforms if t.parent_frame == "world"]
    assert root.child_frame == "panda_link0"
    np.testing.assert_allclose(_matrix(root), np.eye(4), atol=0.0)
    assert robot.hold["panda_finger_joint1"] == pytest.approx(0.02)
    q = robot.hold | dict(zip(arm, q_arm))
    for frame in ("panda_hand_tcp", "panda_leftfinger"):
        expected = _pinocchio_in_root(robot.urdf_path, q, frame)
        np.testing.assert_allclose(_in_world(transforms, frame), expected, atol=1e-9)
    assert stream.add(_pose("arm", 1.0, 0.0, 0.0)) == []
