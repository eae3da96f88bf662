"""`mobman control goal` to the arm (subprocess) against sim + wam_ctrl + supervisor."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator

import numpy as np
import pytest

from mobman.control.computed_torque import WAM_JOINTS
from mobman.models.wam import INITIAL
from mobman.msgs import JointState
from mobman.runtime.launch import bus_args
from mobman.scenarios.harness import wam_host
from tests.supervisor_stack import SupervisedStack, owning, running

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SupervisedStack]:
    with running(
        "wam", [wam_host()], tmp_path_factory.mktemp("goal_cli_wam"), "wam_gravity_hold"
    ) as s:
        yield s


def test_named_pose_goal_to_the_trajectory_controller_is_reached(stack: SupervisedStack) -> None:
    """Goal wam_trajectory initial --wait exits 0, and the arm's joint state is then within the controller's 0.01 rad of INITIAL on every joint."""
    assert stack.switch(["wam_trajectory"], ["wam_gravity_hold"]).ok
    states = stack.bus.subscriber(stack.keys.joint_states("wam"), JointState, mode="latest")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobman.cli",
            "control",
            "goal",
            "wam_trajectory",
            "initial",
            "--wait",
            "--timeout",
            "60",
            "--json",
            *bus_args(stack.peer_config()),
        ],
        capture_output=True,
        text=True,
        timeout=150,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    received = states.recv(timeout_s=5.0)
    assert received is not None
    where = dict(zip(received.message.names, received.message.position))
    error_rad = np.abs(np.array([where[j] for j in WAM_JOINTS]) - INITIAL)
    print(f"joint error at exit: max {error_rad.max():.5f} rad; controller: {result['errors']}")
    assert result["reached"] and result["errors"]["joint_error_max_rad"] <= 0.01
    assert error_rad.max() <= 0.01


def test_tool_pose_goal_is_reached_and_an_unreachable_one_rejected(stack: SupervisedStack) -> None:
    """Goal wam_cartesian X Y Z ROLL PITCH YAW --wait exits 0.

    A pose 3 m away exits 5 with the controller's reason.
    """
    if not owning(stack.controllers(), "wam_cartesian"):
        active = [n for n, c in stack.controllers().items() if c.state == "active"]
        assert stack.switch(["wam_cartesian"], active).ok
    base = [sys.executable, "-m", "mobman.cli", "control", "goal", "wam_cartesian"]
    reached = subprocess.run(
        [
            *base,
            "0.405",
            "0",
            "0.595",
            "0",
            "90deg",
            "0",
            "--wait",
            "--timeout",
            "60",
            *bus_args(stack.peer_config()),
        ],
        capture_output=True,
        text=True,
        timeout=150,
    )
    assert reached.returncode == 0, reached.stderr
    assert "reached the goal" in reached.stdout
    far = subprocess.run(
        [
            *base,
            "3",
            "0",
            "0",
            "0",
            "0",
            "0",
            "--wait",
            "--timeout",
            "30",
            *bus_args(stack.peer_config()),
        ],
        capture_output=True,
        text=True,
        timeout=150,
    )
    assert far.returncode == 5 and "rejected the goal" in far.stderr, far.stderr
