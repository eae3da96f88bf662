"""A controller host's robot description (``--robot-description``, ros2_control's ``robot_description``) gives the base controllers their model when their configuration names none."""

from __future__ import annotations

from mobman.control import controller_types
from mobman.control.config import load_controllers_config
from mobman.models.twil import WHEEL_JOINTS
from mobman.runtime.host.lifecycle import robot_description_for

WHEELS = list(WHEEL_JOINTS)


def test_base_controllers_take_the_whole_robots_urdf() -> None:
    """On twil_wam, backstepping and linearizing configured without a urdf get twil_wam.urdf."""
    types = controller_types()
    for type_name in ("nonsmooth_backstepping", "linearizing"):
        assert (
            robot_description_for(types[type_name], {"joints": WHEELS}, "twil_wam.urdf")
            == "twil_wam.urdf"
        )
        assert (
            robot_description_for(types[type_name], {}, "twil_wam.urdf") == "twil_wam.urdf"
        )  # default joints


def test_a_description_without_the_joints_or_an_explicit_urdf_changes_nothing() -> None:
    """The description is not used when it lacks the controller's joints, when the config sets a urdf, or when the type takes none."""
    types = controller_types()
    backstepping = types["nonsmooth_backstepping"]
    assert robot_description_for(backstepping, {"joints": WHEELS}, "wam.urdf") == ""
    assert (
        robot_description_for(
            backstepping, {"joints": WHEELS, "urdf": "twil.urdf"}, "twil_wam.urdf"
        )
        == ""
    )
    assert robot_description_for(backstepping, {"joints": WHEELS}, "") == ""
    assert robot_description_for(types["computed_torque"], {}, "twil_wam.urdf") == ""


def test_shipped_base_controllers_leave_the_model_to_the_robot_description() -> None:
    """config/controllers.yaml sets no urdf on the base controllers, so the world's URDF applies under mobman up."""
    config = load_controllers_config()
    for name in ("twil_linearizing", "twil_backstepping"):
        assert "urdf" not in config.controllers[name].params
