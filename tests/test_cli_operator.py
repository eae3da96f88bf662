"""The README's operator flow, as separate processes, as a user types it in separate terminals.

``mobman up --detach``, ``control list`` (no flags), ``control switch``, ``control goal … --wait``,
``topic echo``, ``status``, ``logs``, ``down``; and ``up`` on a taken endpoint.

The commands take no endpoint flag: they find the stack on the well-known endpoint
(``tcp/127.0.0.1:7447``). Only when something else holds that port on this machine does the
test name another one through ``MOBMAN_CONNECT`` (the documented way), so it never touches a
stack a developer runs.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mobman.bus.config import DEFAULT_ENDPOINT, endpoint_host_port
from mobman.runtime.launch import free_port
from mobman.runtime.service import endpoint_free
from mobman.runtime.stack import marked_processes
from mobman.runtime.stack_state import read_state

ROOT = Path(__file__).resolve().parents[1]


def _environment(endpoint: str | None) -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MOBMAN_CONNECT",) and not k.startswith("MOBMAN_BUS_")
    }
    env["COLUMNS"] = "200"
    if endpoint is not None:
        env["MOBMAN_CONNECT"] = endpoint
    return env


def mobman(
    env: dict[str, str], *args: str, timeout_s: float = 120.0
) -> subprocess.CompletedProcess[str]:
    """Run one ``mobman`` command as its own process (a terminal of its own)."""
    return subprocess.run(
        [sys.executable, "-m", "mobman.cli", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """``mobman up --detach``, on the default endpoint when it is free; always taken down."""
    endpoint = None if endpoint_free(DEFAULT_ENDPOINT) else f"tcp/127.0.0.1:{free_port()}"
    env = _environment(endpoint)
    env["MOBMAN_STATE_DIR"] = str(tmp_path_factory.mktemp("state"))
    up = mobman(
        env, "up", "--detach", "--log-dir", str(tmp_path_factory.mktemp("logs")), timeout_s=180
    )
    state = read_state(
        endpoint or DEFAULT_ENDPOINT,
        Path(env["MOBMAN_STATE_DIR"]) / _state_name(endpoint or DEFAULT_ENDPOINT),
    )
    info = {"env": env, "up": up, "state": state, "endpoint": endpoint or DEFAULT_ENDPOINT}
    yield info
    if state is not None:
        mobman(env, "down", timeout_s=60)
        for pid in marked_processes(state.up_id):
            os.kill(pid, 9)


def _state_name(endpoint: str) -> str:
    host, port = endpoint_host_port(endpoint)
    return f"stack-{host}-{port}.json"


@pytest.mark.slow
def test_up_detach_returns_once_live_and_prints_the_endpoint(stack) -> None:  # type: ignore[no-untyped-def]
    """`mobman up --detach` exits 0 once every service is live, printing the endpoint, and the stack runs on."""
    up = stack["up"]
    assert up.returncode == 0, up.stdout + up.stderr
    assert f"stack up on {stack['endpoint']}" in up.stdout
    assert stack["state"] is not None
    assert all(os.path.exists(f"/proc/{row.pid}") for row in stack["state"].services)


@pytest.mark.slow
def test_operator_flow_reaches_the_goal_in_ground_truth(stack) -> None:  # type: ignore[no-untyped-def]
    """list, switch, goal --wait and echo with no flags drive the base to (1 m, 1 m, 90°) within 2 cm and 2° in ground truth."""
    env = stack["env"]
    listed = mobman(env, "control", "list")
    assert listed.returncode == 0, listed.stdout + listed.stderr
    assert "twil_backstepping" in listed.stdout and "wam_gravity_hold" in listed.stdout
    switched = mobman(
        env, "control", "switch", "--activate", "twil_backstepping", "--deactivate", "twil_effort"
    )
    assert switched.returncode == 0, switched.stdout + switched.stderr
    goal = mobman(
        env,
        "control",
        "goal",
        "twil_backstepping",
        "1",
        "1",
        "1.5708",
        "--wait",
        "--timeout",
        "60",
        timeout_s=120,
    )
    assert goal.returncode == 0, goal.stdout + goal.stderr
    echoed = mobman(env, "topic", "echo", "twil/ground_truth", "-n", "1", "--json")
    assert echoed.returncode == 0, echoed.stdout + echoed.stderr
    line = json.loads(echoed.stdout.strip().splitlines()[-1])
    pose = line["message"]
    position_error_m = math.hypot(pose["x_m"] - 1.0, pose["y_m"] - 1.0)
    heading_error_rad = abs(math.remainder(pose["theta_rad"] - 1.5708, 2 * math.pi))
    assert position_error_m <= 0.02, pose
    assert heading_error_rad <= math.radians(2.0), pose


@pytest.mark.slow
def test_status_shows_every_service_live(stack) -> None:  # type: ignore[no-untyped-def]
    """`mobman status --json` lists every service of the stack with its pid, running and live."""
    status = mobman(stack["env"], "status", "--json")
    assert status.returncode == 0, status.stdout + status.stderr
    report = json.loads(status.stdout)
    names = {row["name"].split(" ")[0] for row in report["services"]}
    assert {"zenoh", "sim", "twil_ctrl", "wam_ctrl", "ident", "supervisor"} <= names
    assert all(row["live"] and row["running"] for row in report["services"]), report


@pytest.mark.slow
def test_logs_prints_a_services_log(stack) -> None:  # type: ignore[no-untyped-def]
    """`mobman logs supervisor` prints the supervisor's log (its start-up switch), and an unknown name is refused."""
    logs = mobman(stack["env"], "logs", "supervisor", "-n", "0")
    assert logs.returncode == 0, logs.stderr
    assert "supervisor:" in logs.stdout and "switched at tick" in logs.stdout
    colocated = mobman(stack["env"], "logs", "twil_ctrl", "-n", "0")
    assert colocated.returncode == 0 and "twil_ctrl" in colocated.stdout
    unknown = mobman(stack["env"], "logs", "nonesuch")
    assert unknown.returncode == 2 and "one of" in unknown.stderr


@pytest.mark.slow
def test_logs_follow_prints_new_lines(stack) -> None:  # type: ignore[no-untyped-def]
    """`mobman logs supervisor -f` keeps printing: a switch made while it follows shows up in its output."""
    env = stack["env"]
    follower = subprocess.Popen(
        [sys.executable, "-m", "mobman.cli", "logs", "supervisor", "-f", "-n", "1"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(1.5)
        switched = mobman(
            env,
            "control",
            "switch",
            "--activate",
            "wam_trajectory",
            "--deactivate",
            "wam_gravity_hold",
        )
        assert switched.returncode == 0, switched.stdout + switched.stderr
        time.sleep(1.0)
    finally:
        follower.terminate()
        out, _ = follower.communicate(timeout=10)
    assert "activated wam_trajectory" in out


@pytest.mark.slow
def test_up_on_a_taken_endpoint_names_the_stack_holding_it(stack) -> None:  # type: ignore[no-untyped-def]
    """A second `mobman up` on the same endpoint fails at once, naming the running stack and how to pick another."""
    second = mobman(stack["env"], "up", "--detach", timeout_s=60)
    assert second.returncode != 0
    text = second.stdout + second.stderr
    assert f"pid {stack['state'].up_pid}" in text and "--endpoint" in text


@pytest.mark.slow
def test_down_stops_everything(stack) -> None:  # type: ignore[no-untyped-def]
    """`mobman down` stops the stack: no process it started is left and `mobman status` says none runs."""
    state = stack["state"]
    assert state is not None
    down = mobman(stack["env"], "down", timeout_s=60)
    assert down.returncode == 0, down.stdout + down.stderr
    deadline = time.monotonic() + 10
    while marked_processes(state.up_id) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert marked_processes(state.up_id) == []
    assert (
        not os.path.exists(f"/proc/{state.up_pid}")
        or "Z" in Path(f"/proc/{state.up_pid}/stat").read_text().rsplit(")", 1)[1][:3]
    )
    status = mobman(stack["env"], "status")
    assert status.returncode == 1 and "no stack" in (status.stdout + status.stderr)


@pytest.mark.slow
def test_up_again_right_after_down(stack, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """Right after `mobman down`, `mobman up --detach` on the same endpoint comes up (the old stack's connections do not hold the port)."""
    env = stack["env"]
    up = mobman(
        env, "up", "--detach", "--world", "twil", "--log-dir", str(tmp_path / "logs"), timeout_s=180
    )
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        assert mobman(env, "status").returncode == 0
    finally:
        assert mobman(env, "down", timeout_s=60).returncode == 0
