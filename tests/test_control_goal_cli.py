"""`mobman control goal` as a user runs it (subprocesses) against sim + twil_ctrl + supervisor."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from mobman.bus import Keys
from mobman.models.differential_drive import wrap_angle
from mobman.msgs import BasePose, ControllerStatus
from mobman.runtime.launch import bus_args
from mobman.scenarios.harness import twil_host
from tests.supervisor_stack import SupervisedStack, owning, running

pytestmark = pytest.mark.slow

GOAL = (1.0, 1.0, 1.5708)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SupervisedStack]:
    with running("twil", [twil_host()], tmp_path_factory.mktemp("goal_cli"), "twil_effort") as s:
        yield s


def command(s: SupervisedStack, *args: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "mobman.cli",
        "control",
        "goal",
        *args,
        *bus_args(s.peer_config()),
    ]


def goal(
    s: SupervisedStack, *args: str, timeout_s: float = 150.0
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command(s, *args), capture_output=True, text=True, timeout=timeout_s)


def test_arguments_are_checked_against_the_controller_type(stack: SupervisedStack) -> None:
    """Exit 2 naming what was expected for a wrong count, a type without goals and --wait on accelerations; exit 1 for an inactive controller; each a one-line error."""
    short = goal(stack, "twil_backstepping", "1", "1")
    assert (
        short.returncode == 2
        and "X Y THETA [m, m, rad]" in short.stderr
        and "got 2 value" in short.stderr
    )
    no_goal = goal(stack, "twil_effort", "1", "2")
    assert no_goal.returncode == 2 and "takes no goal" in no_goal.stderr
    accel = goal(stack, "twil_linearizing", "0.1", "0", "--wait")
    assert accel.returncode == 2 and "drop --wait" in accel.stderr
    inactive = goal(stack, "twil_backstepping", "1", "1", "0")
    assert (
        inactive.returncode == 1
        and "inactive" in inactive.stderr
        and "--activate twil_backstepping" in inactive.stderr
    )
    unknown = goal(stack, "no_such_controller", "1")
    assert unknown.returncode == 1 and "twil_backstepping" in unknown.stderr
    for out in (short, no_goal, accel, inactive, unknown):
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_backstepping_goal_is_reached_within_2_cm_and_2_degrees(stack: SupervisedStack) -> None:
    """Goal twil_backstepping 1 1 1.5708 --wait exits 0 once reached, with feedback on the way, and the ground truth then stands within 2 cm and 2° of the goal."""
    assert stack.switch(["twil_backstepping"], ["twil_effort"]).ok
    truth = stack.bus.subscriber(stack.keys.ground_truth("twil"), BasePose, mode="latest")
    out = goal(stack, "twil_backstepping", *map(str, GOAL), "--wait", "--timeout", "60", "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    pose = truth.recv(timeout_s=5.0)
    assert pose is not None
    p = pose.message
    distance_m = math.hypot(p.x_m - GOAL[0], p.y_m - GOAL[1])
    heading_rad = abs(wrap_angle(p.theta_rad - GOAL[2]))
    print(
        f"ground truth at exit: {distance_m * 100:.2f} cm, {math.degrees(heading_rad):.2f} deg; controller: {result['errors']}"
    )
    assert result["reached"] and result["outcome"] == "reached" and result["goal"]["x_m"] == GOAL[0]
    assert result["errors"]["distance_m"] <= 0.02 and abs(
        result["errors"]["heading_error_rad"]
    ) <= math.radians(2.0)
    assert distance_m < 0.02 and heading_rad < math.radians(2.0)
    assert "distance" in out.stderr  # the feedback lines (stderr with --json)


def test_timeout_exits_3_with_the_errors_so_far(stack: SupervisedStack) -> None:
    """A goal 5 m away cannot be reached in 2 s: exit 3, and the JSON says not reached."""
    if not owning(stack.controllers(), "twil_backstepping"):
        assert stack.switch(["twil_backstepping"], ["twil_effort"]).ok
    out = goal(stack, "twil_backstepping", "5", "-5", "0", "--wait", "--timeout", "2", "--json")
    assert out.returncode == 3, out.stderr
    result = json.loads(out.stdout)
    assert (
        result["outcome"] == "timeout"
        and not result["reached"]
        and result["errors"]["distance_m"] > 3.0
    )


def test_switching_the_controller_away_exits_4(stack: SupervisedStack) -> None:
    """While waiting, a switch to twil_effort ends the wait with exit 4 saying it was switched away."""
    if not owning(stack.controllers(), "twil_backstepping"):
        assert stack.switch(["twil_backstepping"], ["twil_effort"]).ok
    statuses = stack.bus.subscriber(
        Keys(stack.bus.prefix).status("twil", "twil_backstepping"), ControllerStatus
    )
    first = statuses.recv(timeout_s=30.0)
    assert first is not None, "no status from twil_backstepping"
    accepted0 = first.message.accepted_references
    proc = subprocess.Popen(
        command(stack, "twil_backstepping", "1", "0", "0", "--wait", "--timeout", "60"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # Switch away only once the CLI's goal was taken (it is then waiting), however slow it starts.
        deadline = time.monotonic() + 60.0
        taken = False
        while not taken and time.monotonic() < deadline and proc.poll() is None:
            received = statuses.recv(timeout_s=0.5)
            taken = received is not None and received.message.accepted_references > accepted0
        assert taken and proc.poll() is None, proc.communicate()
        assert stack.switch(["twil_effort"], ["twil_backstepping"]).ok
        _, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 4 and "switched away" in stderr, stderr
