"""The controller interface: lifecycle, parameters, registry, JointStateView."""

from __future__ import annotations

import numpy as np
import pytest

from mobman.control import JointStateView, LifecycleState, controller_types, create_controller
from mobman.errors import ControllerError
from mobman.msgs.types import BaseGoal, EffortReference, JointState

JOINTS = ("a", "b")


def test_lifecycle_follows_ros2_control_transitions() -> None:
    """configure/activate/deactivate/cleanup/shutdown move through the states; wrong ones raise."""
    c = create_controller("effort_forward", "fwd")
    state = JointStateView(JOINTS, np.zeros(2), np.zeros(2), np.zeros(2))
    assert c.state is LifecycleState.UNCONFIGURED
    with pytest.raises(ControllerError):
        c.activate(state)
    c.configure({"joints": JOINTS})
    assert c.state is LifecycleState.INACTIVE
    assert c.command_interfaces == ("a/effort", "b/effort")
    assert c.state_interfaces[:3] == ("a/position", "a/velocity", "a/effort")
    assert not c.update(0, 0.0, 1e-3, state).ok  # inactive: safe command
    c.activate(state)
    assert c.state is LifecycleState.ACTIVE
    with pytest.raises(ControllerError):
        c.cleanup()
    c.deactivate()
    c.cleanup()
    assert c.state is LifecycleState.UNCONFIGURED
    c.shutdown()
    assert c.state is LifecycleState.FINALIZED


def test_bad_parameters_name_the_key() -> None:
    """Unknown keys, wrong types, bad lengths and structural changes raise ControllerError naming the key."""
    c = create_controller("computed_torque", "ct")
    for params, key in (
        ({"kpp": 1.0}, "kpp"),
        ({"kp": "x"}, "kp"),
        ({"kp": [1.0, 2.0]}, "kp"),
        ({"model": "nope"}, "model"),
    ):
        with pytest.raises(ControllerError) as info:
            c.configure(params)
        assert info.value.data.get("key") == key and info.value.hint
    c.configure({"model": "lagrange_euler"})
    c.set_parameters({"kp": [30.0] * 7})
    assert c.params.kp == (30.0,) * 7
    with pytest.raises(ControllerError) as info:
        c.set_parameters({"joints": ["x"]})
    assert info.value.data["key"] == "joints"


def test_wrong_reference_type_is_rejected_not_fatal() -> None:
    """A reference of the wrong type is counted and ignored; the update stays ok."""
    c = create_controller("effort_forward", "fwd")
    c.configure({"joints": JOINTS})
    state = JointStateView(JOINTS, np.zeros(2), np.zeros(2), np.zeros(2))
    c.activate(state)
    res = c.update(0, 0.0, 1e-3, state, BaseGoal(x_m=0.0, y_m=0.0, theta_rad=0.0))
    assert res.ok and c.rejected_references == 1 and "EffortReference" in c.last_reference_error
    res = c.update(1, 1e-3, 1e-3, state, EffortReference(names=JOINTS, effort=(1.0, 2.0)))
    assert res.ok and list(res.efforts) == [1.0, 2.0]


def test_registry_lists_the_thesis_controllers() -> None:
    """controller_types() holds every built-in type, each declaring its reference type."""
    types_ = controller_types()
    expected = {
        "effort_forward",
        "linearizing",
        "nonsmooth_backstepping",
        "computed_torque",
        "joint_trajectory",
        "cartesian_goal",
        "gravity_hold",
    }
    assert expected <= set(types_)
    assert types_["nonsmooth_backstepping"].reference_type is BaseGoal
    with pytest.raises(ControllerError):
        create_controller("no_such_type", "x")


def test_joint_state_view_from_message_selects_by_name() -> None:
    """A view built from a JointState message gives each controller its joints in its order."""
    msg = JointState(
        robot="r",
        tick=7,
        stamp_ns=42,
        names=("b", "x", "a"),
        position=(2.0, 9.0, 1.0),
        velocity=(0.2, 0.9, 0.1),
        effort=(0.0, 0.0, 0.0),
    )
    view = JointStateView.from_msg(msg)
    c = create_controller("effort_forward", "fwd")
    c.configure({"joints": JOINTS})
    q, qd, _ = c.select(view)
    assert (
        list(q) == [1.0, 2.0] and list(qd) == [0.1, 0.2] and view.tick == 7 and view.stamp_ns == 42
    )
