"""``mobman robot inspect|init`` (mobman.description.inspect, mobman.cli.robot_cmd) on URDFs nobody here wrote.

pybullet_data's KUKA iiwa, xArm6, Panda and R2D2, and example-robot-data's UR5, Panda and TIAGo
(skipped when example-robot-data is not installed); the packaged wam.urdf and twil.urdf as
references where this project's own robot files say what the answer is.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pybullet_data
import pytest
import typer
import yaml
from typer.testing import CliRunner

from mobman import ROBOTS_DIR
from mobman.cli.robot_cmd import register
from mobman.description import load_robot_file
from mobman.description.inspect import (
    EFFORT_PLACEHOLDER,
    ArmProposal,
    BaseProposal,
    UrdfReport,
    inspect_urdf,
    proposal_yaml,
)
from mobman.description.package_path import cmeel_share
from mobman.description.robot_file import robot_file_from_mapping
from mobman.errors import ModelError

PYB = Path(pybullet_data.getDataPath())
KUKA = PYB / "kuka_iiwa" / "model.urdf"
XARM6 = PYB / "xarm" / "xarm6_robot.urdf"
PANDA_PYB = PYB / "franka_panda" / "panda.urdf"
R2D2 = PYB / "r2d2.urdf"
TIAGO_ARM = tuple(f"arm_{i}_joint" for i in range(1, 8))


@pytest.fixture(autouse=True)
def _package_path_of_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    # the package path is the cmeel prefix only, whatever the shell has sourced
    for var in ("MOBMAN_PACKAGE_PATH", "ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
        monkeypatch.delenv(var, raising=False)


def _erd(relative: str) -> Path:
    share = cmeel_share()
    path = share / "example-robot-data" / "robots" / relative if share is not None else None
    if path is None or not path.is_file():
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return path


def _arm(report: UrdfReport) -> ArmProposal:
    (arm,) = report.proposal.arms
    return arm


def _base(report: UrdfReport) -> BaseProposal:
    assert report.proposal.base is not None, report.warnings
    return report.proposal.base


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


def _warnings_naming(report: UrdfReport, *words: str) -> list[str]:
    return [w for w in report.warnings if all(word in w for word in words)]


# --- proposals ------------------------------------------------------------------------------


def test_kuka_iiwa_proposes_one_arm_of_its_seven_joints() -> None:
    """pybullet_data's KUKA iiwa: one arm, lbr_iiwa_joint_1..7, and no base."""
    report = inspect_urdf(KUKA)
    assert _arm(report).joints == tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
    assert report.proposal.base is None


def test_xarm6_proposes_one_arm_of_six_joints() -> None:
    """pybullet_data's xArm6: one arm of joint1..joint6, its tool frame the last link."""
    arm = _arm(inspect_urdf(XARM6))
    assert arm.joints == tuple(f"joint{i}" for i in range(1, 7))
    assert arm.tool_frame == "link6"


def test_pybullet_panda_arm_stops_at_the_hand_and_holds_the_fingers() -> None:
    """pybullet_data's Panda: the arm is panda_joint1..7; both finger joints are held at 0."""
    report = inspect_urdf(PANDA_PYB)
    assert _arm(report).joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert dict(report.proposal.hold) == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def test_r2d2_drives_one_coaxial_pair_and_rolls_the_other() -> None:
    """R2D2's four wheels: the coaxial front pair drives (right first), the back pair rolls as casters."""
    base = _base(inspect_urdf(R2D2))
    assert base.wheels == ("right_front_wheel_joint", "left_front_wheel_joint")
    assert base.passive == ("right_back_wheel_joint", "left_back_wheel_joint")
    assert base.casters == ("right_back_wheel", "left_back_wheel")


def test_r2d2_warns_that_its_axle_is_not_along_y() -> None:
    """R2D2's wheels turn about its root's x axis: a warning says mobman's base models need y."""
    assert _warnings_naming(inspect_urdf(R2D2), "axle", "not along y")


def test_ur5_proposes_one_arm_of_six_joints_with_tool0() -> None:
    """example-robot-data's UR5: one arm of its six joints; the tool frame is tool0 (not ee_link)."""
    arm = _arm(inspect_urdf(_erd("ur_description/urdf/ur5_robot.urdf")))
    assert arm.joints == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    )
    assert arm.tool_frame == "tool0"


def test_erd_panda_tool_frame_is_the_tcp_below_the_hand() -> None:
    """example-robot-data's Panda: the tool frame follows fixed joints to panda_hand_tcp."""
    assert _arm(inspect_urdf(_erd("panda_description/urdf/panda.urdf"))).tool_frame == (
        "panda_hand_tcp"
    )


def test_erd_panda_joint_whose_zero_is_out_of_range_starts_at_its_limit() -> None:
    """example-robot-data's panda_joint4 (range -3.07..-0.0698) gets initial_positions -0.0698."""
    report = inspect_urdf(_erd("panda_description/urdf/panda.urdf"))
    assert dict(report.proposal.initial_positions) == {"panda_joint4": pytest.approx(-0.0698)}


def test_tiago_base_drives_wheel_right_then_wheel_left() -> None:
    """TIAGo: a diff_drive base with wheels (wheel_right_joint, wheel_left_joint), in that order."""
    base = _base(inspect_urdf(_erd("tiago_description/robots/tiago_no_hand.urdf")))
    assert base.wheels == ("wheel_right_joint", "wheel_left_joint")
    assert base.track_m == pytest.approx(0.4044)


def test_tiago_arm_is_arm_1_to_arm_7_with_arm_tool_link() -> None:
    """TIAGo: the arm is arm_1_joint..arm_7_joint (not the torso), its tool frame arm_tool_link."""
    arm = _arm(inspect_urdf(_erd("tiago_description/robots/tiago_no_hand.urdf")))
    assert arm.joints == TIAGO_ARM
    assert arm.tool_frame == "arm_tool_link"


def test_tiago_torso_and_head_are_held() -> None:
    """TIAGo without a hand: the torso lift and the two head joints, and only they, are held."""
    report = inspect_urdf(_erd("tiago_description/robots/tiago_no_hand.urdf"))
    assert dict(report.proposal.hold) == {
        "torso_lift_joint": 0.0,
        "head_1_joint": 0.0,
        "head_2_joint": 0.0,
    }


def test_tiago_casters_are_its_four_caster_2_links() -> None:
    """TIAGo: the casters are the four caster_*_2_link links (the ones with collisions)."""
    base = _base(inspect_urdf(_erd("tiago_description/robots/tiago_no_hand.urdf")))
    assert set(base.casters) == {
        f"caster_{end}_{side}_2_link" for end in ("front", "back") for side in ("left", "right")
    }
    assert base.passive == ()


def test_tiago_fixed_caster_links_get_a_frictionless_warning() -> None:
    """TIAGo's caster links are welded: one warning names all four and says mobman makes them frictionless."""
    report = inspect_urdf(_erd("tiago_description/robots/tiago_no_hand.urdf"))
    (warning,) = _warnings_naming(report, "frictionless")
    assert all(c in warning for c in _base(report).casters)


def test_tiago_with_hand_holds_every_finger() -> None:
    """TIAGo with its hand: the arm still ends at arm_7_joint and every hand_* joint is held."""
    report = inspect_urdf(_erd("tiago_description/robots/tiago.urdf"))
    assert _arm(report).joints == TIAGO_ARM
    hand = {j.name for j in report.joints if j.name.startswith("hand_") and j.type != "fixed"}
    assert len(hand) > 10
    assert hand <= dict(report.proposal.hold).keys()


def test_twil_proposal_is_the_packaged_twil_yaml() -> None:
    """The packaged twil.urdf's base proposal has twil.yaml's wheels, casters and passive joints."""
    base = _base(inspect_urdf(ROBOTS_DIR / "twil.urdf"))
    written = load_robot_file("twil").group("twil")
    assert (base.wheels, base.casters, base.passive) == (
        written.wheels,  # type: ignore[union-attr]
        written.casters,  # type: ignore[union-attr]
        written.passive,  # type: ignore[union-attr]
    )


# --- warnings -------------------------------------------------------------------------------


def test_packaged_wam_urdf_gets_no_warning() -> None:
    """The packaged wam.urdf (limits, efforts, inertias all real) gets no warning at all."""
    report = inspect_urdf(ROBOTS_DIR / "wam.urdf")
    assert report.warnings == ()
    assert _arm(report).tool_frame == "wam_tool"


def test_revolute_joint_without_limits_is_warned_about(tmp_path: Path) -> None:
    """KUKA with lbr_iiwa_joint_4's lower/upper removed: a warning names that joint's missing limits."""
    text = KUKA.read_text()
    start = text.index('<joint name="lbr_iiwa_joint_4"')
    limit = re.compile(r"<limit [^>]*/>").search(text, start)
    assert limit is not None
    urdf = tmp_path / "model.urdf"
    urdf.write_text(
        text[: limit.start()] + '<limit effort="300" velocity="10"/>' + text[limit.end() :]
    )
    report = inspect_urdf(urdf)
    assert _warnings_naming(report, "lbr_iiwa_joint_4", "without position limits")


def test_missing_effort_limit_is_warned_about_and_gets_a_placeholder(tmp_path: Path) -> None:
    """KUKA with lbr_iiwa_joint_2's effort 0: a warning says set effort_limits; init's file still loads."""
    text = KUKA.read_text()
    start = text.index('<joint name="lbr_iiwa_joint_2"')
    end = text.index("</joint>", start)
    urdf = tmp_path / "model.urdf"
    urdf.write_text(
        text[:start] + text[start:end].replace('effort="300"', 'effort="0"') + text[end:]
    )
    report = inspect_urdf(urdf)
    assert _warnings_naming(report, "lbr_iiwa_joint_2", "set effort_limits in the robot file")
    out = tmp_path / "robot.yaml"
    robot = robot_file_from_mapping(yaml.safe_load(proposal_yaml(report, urdf, out)), out)
    assert robot.effort_limits["lbr_iiwa_joint_2"] == EFFORT_PLACEHOLDER


def test_mesh_package_missing_from_the_package_path_is_warned_about(tmp_path: Path) -> None:
    """KUKA with its meshes under package://no_such_package: a warning names that package."""
    urdf = tmp_path / "model.urdf"
    urdf.write_text(
        KUKA.read_text().replace('filename="meshes/', 'filename="package://no_such_package/')
    )
    (warning,) = _warnings_naming(inspect_urdf(urdf), "no_such_package", "MOBMAN_PACKAGE_PATH")
    assert "cannot load" in warning


def test_mesh_package_beside_the_urdf_is_found_as_the_simulator_finds_it() -> None:
    """xArm6's package://xarm_description sits beside its URDF: resolved as PyBullet does, no mesh warning."""
    assert not _warnings_naming(inspect_urdf(XARM6), "mesh")


# --- robot files ----------------------------------------------------------------------------


def test_init_output_loads_and_round_trips(tmp_path: Path) -> None:
    """`robot init` on TIAGo writes a file load_robot_file reads back as exactly the proposal."""
    urdf = _erd("tiago_description/robots/tiago.urdf")
    out = tmp_path / "robot.yaml"
    result = CliRunner().invoke(_app(), ["robot", "init", str(urdf), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "mobman up --robot" in result.stdout
    robot = load_robot_file(out)
    proposal = inspect_urdf(urdf).proposal
    assert robot.urdf_path == urdf.resolve()
    assert {name: g.kind for name, g in robot.groups.items()} == {
        "base": "diff_drive",
        "arm": "arm",
    }
    assert robot.groups["arm"].joints == _arm(inspect_urdf(urdf)).joints  # type: ignore[union-attr]
    assert robot.groups["base"].wheels == proposal.base.wheels  # type: ignore[union-attr]
    assert robot.groups["base"].casters == proposal.base.casters  # type: ignore[union-attr]
    assert robot.hold == dict(proposal.hold)
    assert robot.fixed_base is False


def test_init_writes_the_urdf_relative_to_the_robot_file(tmp_path: Path) -> None:
    """A URDF beside the robot file's folder is named relatively (../urdf/model.urdf)."""
    urdf = tmp_path / "urdf" / "model.urdf"
    urdf.parent.mkdir()
    urdf.write_text(KUKA.read_text())
    out = tmp_path / "robots" / "kuka.yaml"
    data = yaml.safe_load(proposal_yaml(inspect_urdf(urdf), urdf, out))
    assert data["urdf"] == "../urdf/model.urdf"
    out.parent.mkdir()
    out.write_text(yaml.safe_dump(data))
    assert load_robot_file(out).urdf_path == urdf.resolve()


def test_init_names_an_installed_package_urdf_portably(tmp_path: Path) -> None:
    """A URDF in the cmeel prefix is named by a relative path or a package:// URI, never absolutely."""
    urdf = _erd("ur_description/urdf/ur5_robot.urdf")
    out = tmp_path / "ur5.yaml"
    data = yaml.safe_load(proposal_yaml(inspect_urdf(urdf), urdf, out))
    assert not Path(data["urdf"]).is_absolute()
    assert robot_file_from_mapping(data, out).urdf_path == urdf.resolve()


def test_init_refuses_to_overwrite_without_force(tmp_path: Path) -> None:
    """`robot init` exits 2 and leaves an existing file alone; with --force it overwrites it."""
    out = tmp_path / "robot.yaml"
    out.write_text("keep me\n")
    runner = CliRunner()
    refused = runner.invoke(_app(), ["robot", "init", str(KUKA), "-o", str(out)])
    assert refused.exit_code == 2
    assert "--force" in refused.stderr
    assert out.read_text() == "keep me\n"
    forced = runner.invoke(_app(), ["robot", "init", str(KUKA), "-o", str(out), "--force"])
    assert forced.exit_code == 0, forced.output
    assert load_robot_file(out).groups["arm"].joints[0] == "lbr_iiwa_joint_1"  # type: ignore[union-attr]


def test_nothing_to_propose_is_a_model_error() -> None:
    """pybullet_data's plane.urdf (one link, no joint) has no group: proposal_yaml raises ModelError."""
    report = inspect_urdf(PYB / "plane.urdf")
    assert report.proposal.groups == ()
    with pytest.raises(ModelError, match="no joint group"):
        proposal_yaml(report, PYB / "plane.urdf", Path("robot.yaml"))


# --- inspect --------------------------------------------------------------------------------


def test_inspect_json_has_the_documented_keys() -> None:
    """`robot inspect --json` prints one object with robot, root_link, total_mass_kg, joints, links, proposal, warnings."""
    result = CliRunner().invoke(_app(), ["robot", "inspect", str(KUKA), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert set(data) == {
        "robot",
        "root_link",
        "total_mass_kg",
        "joints",
        "links",
        "proposal",
        "warnings",
    }
    assert data["robot"] == "lbr_iiwa"
    assert len(data["joints"]) == 7
    assert data["proposal"]["groups"]["arm"]["kind"] == "arm"


def test_inspect_json_is_strict_json() -> None:
    """R2D2's continuous joints have no limits: they are null in the JSON, never Infinity."""
    result = CliRunner().invoke(_app(), ["robot", "inspect", str(R2D2), "--json"])
    assert result.exit_code == 0, result.output

    def refuse(constant: str) -> float:
        raise AssertionError(f"{constant} in the JSON")

    data = json.loads(result.stdout, parse_constant=refuse)
    wheel = next(j for j in data["joints"] if j["name"] == "right_front_wheel_joint")
    assert (wheel["lower"], wheel["upper"]) == (None, None)


def test_inspect_table_lists_joints_groups_and_warnings() -> None:
    """`robot inspect` (no --json) prints every joint, the proposed groups and the warnings."""
    result = CliRunner().invoke(_app(), ["robot", "inspect", str(R2D2)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    for text in ("right_front_wheel_joint", "head_swivel", "proposed groups", "warning"):
        assert text in result.stdout


def test_inspect_of_a_missing_file_exits_1_with_the_error() -> None:
    """`robot inspect --json` of a missing file exits 1 and prints {"error", "hint"}."""
    result = CliRunner().invoke(_app(), ["robot", "inspect", "/no/such.urdf", "--json"])
    assert result.exit_code == 1
    assert set(json.loads(result.stdout)) == {"error", "hint"}


def test_init_turns_off_damping_and_friction_the_simulator_cannot_take_on_the_xarm6(tmp_path):
    """The xarm6's Gazebo damping and friction on its light wrist are proposed off (joint_damping/joint_friction: false)."""
    import pybullet_data

    from mobman.description.inspect import inspect_urdf, proposal_yaml
    from mobman.description.robot_file import robot_file_from_mapping

    urdf = Path(pybullet_data.getDataPath()) / "xarm" / "xarm6_robot.urdf"
    report = inspect_urdf(urdf)
    assert "joint6" in report.proposal.stiff_damping
    assert "joint6" in report.proposal.stiff_friction
    out = tmp_path / "xarm6.yaml"
    robot = robot_file_from_mapping(yaml.safe_load(proposal_yaml(report, urdf, out)), out)
    assert robot.joint_damping is False and robot.joint_friction is False


def test_init_keeps_the_joint_dynamics_of_the_kuka_iiwa():
    """kuka_iiwa's damping (0.5 on 1e-3 kg·m² and more) is within the 1 ms step: nothing is turned off."""
    import pybullet_data

    from mobman.description.inspect import inspect_urdf

    report = inspect_urdf(Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf")
    assert report.proposal.stiff_damping == () and report.proposal.stiff_friction == ()
