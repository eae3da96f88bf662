"""A controller host's robot description (``--robot-description``, ros2_control's ``robot_description``) reaches the base controllers in their context and gives them their model when their configuration names none."""

from __future__ import annotations

from mobman.control import controller_types, create_controller
from mobman.control.config import load_controllers_config
from mobman.control.context import ControllerContext
from mobman.description import load_robot_file
from mobman.models.twil import WHEEL_JOINTS

WHEELS = list(WHEEL_JOINTS)


def _model_urdf(type_name: str, params: dict, description: str, robot: str = "twil") -> str:
    controller = create_controller(type_name, "c")
    controller.configure(
        params,
        ControllerContext(
            robot=load_robot_file(robot), group="twil", robot_description=description
        ),
    )
    return controller.model_urdf(controller.params)  # type: ignore[attr-defined]


def test_base_controllers_take_the_whole_robots_urdf() -> None:
    """On twil_wam, backstepping and linearizing configured without a urdf model twil_wam.urdf."""
    for type_name in ("nonsmooth_backstepping", "linearizing"):
        assert _model_urdf(type_name, {"joints": WHEELS}, "twil_wam.urdf") == "twil_wam.urdf"
        assert _model_urdf(type_name, {}, "twil_wam.urdf") == "twil_wam.urdf"  # default joints


def test_a_description_without_the_joints_or_an_explicit_urdf_changes_nothing() -> None:
    """The description is not used when it lacks the wheels, or when the config sets a urdf: the robot file's URDF (or the config's) is."""
    twil = str(load_robot_file("twil").urdf_path)
    assert _model_urdf("nonsmooth_backstepping", {"joints": WHEELS}, "wam.urdf") == twil
    assert (
        _model_urdf("nonsmooth_backstepping", {"urdf": "twil.urdf"}, "twil_wam.urdf") == "twil.urdf"
    )
    assert _model_urdf("nonsmooth_backstepping", {"joints": WHEELS}, "") == twil


def test_the_arm_controllers_take_no_urdf_parameter() -> None:
    """The arm controllers model their group from the robot file, not from a urdf parameter."""
    import dataclasses

    params = controller_types()["computed_torque"].params_type
    assert "urdf" not in {f.name for f in dataclasses.fields(params)}


def test_shipped_base_controllers_leave_the_model_to_the_robot_description() -> None:
    """config/controllers.yaml sets no urdf on the base controllers, so the world's URDF applies under mobman up."""
    config = load_controllers_config()
    for name in ("twil_linearizing", "twil_backstepping"):
        assert "urdf" not in config.controllers[name].params
