"""Third-party robot descriptions run end to end: arms hold and follow trajectories, the TIAGo's base reaches a goal.

Descriptions nobody here wrote: pybullet_data's kuka_iiwa and xarm6 (installed with pybullet), and
PyPI's example-robot-data (UR5, Panda, TIAGo), through the robot files in ``examples/robots`` or
made by ``mobman robot init``. Each scenario runs the simulator and a generated controller host in
lockstep over Zenoh on loopback.
"""

from __future__ import annotations

import math
from pathlib import Path

import pybullet_data
import pytest
from typer.testing import CliRunner

from mobman.cli import app
from mobman.description.package_path import cmeel_share
from mobman.scenarios.any_robot import run_hold, run_trajectory
from mobman.scenarios.backstepping import run as run_backstepping

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "robots"
PYBULLET = Path(pybullet_data.getDataPath())

needs_erd = pytest.mark.skipif(
    cmeel_share() is None or not (cmeel_share() / "example-robot-data").is_dir(),  # type: ignore[operator]
    reason="example-robot-data is not installed (pip install example-robot-data)",
)


def init_file(urdf: Path, tmp_path: Path) -> Path:
    """The robot file `mobman robot init` proposes for ``urdf``."""
    out = tmp_path / f"{urdf.parent.name}.yaml"
    result = CliRunner().invoke(app, ["robot", "init", str(urdf), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out


def kuka_file(tmp_path: Path) -> Path:
    """pybullet_data's kuka_iiwa as `mobman robot init` proposes it."""
    return init_file(PYBULLET / "kuka_iiwa" / "model.urdf", tmp_path)


def xarm6_file(tmp_path: Path) -> Path:
    """pybullet_data's xarm6 as `mobman robot init` proposes it (its Gazebo wrist dynamics off)."""
    return init_file(PYBULLET / "xarm" / "xarm6_robot.urdf", tmp_path)


ARMS = {
    "kuka_iiwa": (kuka_file, (0.3, 0.8, -0.2, -1.0, 0.3, 0.5, 0.4)),
    "xarm6": (xarm6_file, (0.4, -0.1, -0.9, 0.3, 1.2, 0.2)),
    "ur5": (lambda _: EXAMPLES / "ur5.yaml", (0.5, -1.2, 1.2, -1.8, -1.4, 0.4)),
    "panda": (lambda _: EXAMPLES / "panda.yaml", (0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5)),
    "tiago": (lambda _: EXAMPLES / "tiago.yaml", (0.6, -1.0, -0.5, 1.6, -1.2, 1.0, 0.3)),
}
ERD = {"ur5", "panda", "tiago"}


def _robot(name: str, tmp_path: Path) -> Path:
    if name in ERD and (
        cmeel_share() is None or not (cmeel_share() / "example-robot-data").is_dir()
    ):  # type: ignore[operator]
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    return ARMS[name][0](tmp_path)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_gravity_hold_keeps_the_arm_within_a_milliradian_for_ten_seconds(name, tmp_path):
    """gravity_hold on the robot's arm drifts less than 1e-3 rad over 10 s of simulated time."""
    summary, _ = run_hold(_robot(name, tmp_path), seconds=10.0, log_dir=tmp_path / "logs")
    assert summary["duration_s"] == pytest.approx(10.0, abs=0.01)
    assert summary["status_ok"]
    assert summary["max_drift_rad"] < 1e-3


@pytest.mark.parametrize("name", sorted(ARMS))
def test_joint_trajectory_ends_within_a_milliradian_of_its_target(name, tmp_path):
    """joint_trajectory (the URDF's velocity limits) ends within 1e-3 rad of the target, inside the effort limits."""
    summary, _ = run_trajectory(_robot(name, tmp_path), ARMS[name][1], log_dir=tmp_path / "logs")
    assert summary["final_joint_error_rad"] < 1e-3
    assert summary["max_tracking_error_rad"] < 0.05
    assert all(
        e <= limit + 1e-9
        for e, limit in zip(summary["max_abs_effort_nm"], summary["effort_limit_nm"])
    )


@needs_erd
def test_the_tiago_base_reaches_a_goal_in_ground_truth(tmp_path):
    """The TIAGo's nonsmooth_backstepping ends within 2 cm and 2° of its goal in ground truth, its arm held."""
    summary, _ = run_backstepping(
        (1.0, 0.5, 0.8),
        duration_s=40.0,
        robot=str(EXAMPLES / "tiago.yaml"),
        log_dir=tmp_path / "logs",
    )
    assert summary["position_error_m"] < 0.02
    assert summary["heading_error_rad"] < math.radians(2.0)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_every_generated_controller_configures_on_the_robot(name, tmp_path):
    """Each controller generated for the robot (effort, hold, computed torque, trajectory, cartesian; the base's and the reach on the TIAGo) configures with its context."""
    from mobman.control import create_controller
    from mobman.control.config import parse_controllers_config
    from mobman.control.context import ControllerContext
    from mobman.control.generate import controllers_for_robot
    from mobman.description import load_robot_file

    robot = load_robot_file(_robot(name, tmp_path))
    config = parse_controllers_config(controllers_for_robot(robot))
    kinds = {g.kind for g in robot.groups.values()}
    assert len(config.controllers) == 5 * len(robot.arms) + 3 * len(robot.bases) + (
        2 if {"arm", "diff_drive"} <= kinds else 0
    )
    for cname, entry in config.controllers.items():
        controller = create_controller(entry.type, cname)
        params = {**entry.params, **({"joints": list(entry.joints)} if entry.joints else {})}
        controller.configure(params, ControllerContext(robot=robot, group=entry.robot))
        assert controller.state.value == "inactive", cname
