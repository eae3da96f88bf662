"""``mobman up --robot``: any robot file as the stack, and the README's operator flow on the TIAGo.

The topology of a robot file (sim on it, one ``services.ctrl`` host ``<group>_ctrl`` per group,
the supervisor on the same controllers file, no ident) is checked without starting anything; then
``mobman up --robot examples/robots/tiago.yaml --detach``, ``control list``, ``control switch``,
``control goal … --wait`` and ``down`` run as separate processes, as a user types them, on an
endpoint and state folder of their own.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mobman.bus.config import endpoint_host_port
from mobman.control.generate import controllers_yaml
from mobman.description import load_robot_file
from mobman.runtime.launch import free_port
from mobman.runtime.stack import (
    COMPOSE_FILE,
    load_topology,
    marked_processes,
    robot_hosts,
    robot_topology,
    stack_variables,
)
from mobman.runtime.stack_state import read_state

ROOT = Path(__file__).resolve().parents[1]
TIAGO = ROOT / "examples" / "robots" / "tiago.yaml"
GOAL = (1.0, 0.5, 0.8)


def _has_example_robot_data() -> bool:
    from mobman.description.package_path import cmeel_share

    share = cmeel_share()
    return share is not None and (share / "example-robot-data").is_dir()


needs_erd = pytest.mark.skipif(
    not _has_example_robot_data(), reason="example-robot-data is not installed"
)


def _topology(robot_spec: str | Path, controllers: Path, placement: str = "colocated"):  # type: ignore[no-untyped-def]
    robot = load_robot_file(robot_spec)
    variables = stack_variables(prefix="p1", robot=robot, controllers=controllers)
    return robot, robot_topology(load_topology(COMPOSE_FILE, variables), robot, controllers).placed(
        placement
    )


def test_the_default_robot_gives_the_compose_files_hosts() -> None:
    """The thesis robot twil_wam's groups name exactly the compose file's controller hosts."""
    compose_hosts = [
        s.name
        for s in load_topology(COMPOSE_FILE, stack_variables()).services
        if (s.alive or "").startswith("host/")
    ]
    assert [host for _, host in robot_hosts(load_robot_file("twil_wam"))] == compose_hosts


@needs_erd
def test_robot_topology_runs_one_generic_host_per_group(tmp_path: Path) -> None:
    """Isolated: the sim on the robot file, base_ctrl and arm_ctrl as services.ctrl on one controllers file, the supervisor on it too, no ident."""
    controllers = tmp_path / "controllers.yaml"
    robot, topo = _topology(TIAGO, controllers, "isolated")
    names = [s.name for s in topo.services]
    assert names[:5] == ["zenoh", "sim", "base_ctrl", "arm_ctrl", "supervisor"]
    assert "ident" not in names and "twil_ctrl" not in names and "wam_ctrl" not in names
    sim = topo.get("sim").command
    assert sim[sim.index("--world") + 1] == str(TIAGO)
    for group in ("base", "arm"):
        host = topo.get(f"{group}_ctrl")
        assert host.command[:3] == ("python", "-m", "services.ctrl")
        args = host.command
        assert args[args.index("--robot-file") + 1] == str(TIAGO)
        assert args[args.index("--robot") + 1] == group
        assert args[args.index("--config") + 1] == str(controllers.resolve())
        assert host.alive == f"host/{group}_ctrl"
        assert host.environment == topo.get("sim").environment  # the control path's
    supervisor = topo.get("supervisor").command
    assert supervisor[supervisor.index("--config") + 1] == str(controllers.resolve())


@needs_erd
def test_colocated_robot_topology_hands_the_robots_hosts_to_the_sim(tmp_path: Path) -> None:
    """Colocated (the default): the sim runs base_ctrl and arm_ctrl (--colocate) and waits for their tokens."""
    _, topo = _topology(TIAGO, tmp_path / "controllers.yaml")
    names = [s.name for s in topo.services]
    assert "base_ctrl" not in names and "arm_ctrl" not in names
    sim = topo.get("sim")
    specs = [
        shlex.split(sim.command[i + 1]) for i, a in enumerate(sim.command) if a == "--colocate"
    ]
    assert [(s[0], s[s.index("--robot") + 1]) for s in specs] == [
        ("services.ctrl", "base"),
        ("services.ctrl", "arm"),
    ]
    assert sim.also_alive == ("host/base_ctrl", "host/arm_ctrl")
    assert sim.guests == ("base_ctrl", "arm_ctrl")


def test_a_thesis_robot_keeps_ident(tmp_path: Path) -> None:
    """--robot twil_wam runs the generic hosts twil_ctrl and wam_ctrl and keeps ident; the world is the packaged name."""
    _, topo = _topology("twil_wam", tmp_path / "controllers.yaml", "isolated")
    names = [s.name for s in topo.services]
    assert {"twil_ctrl", "wam_ctrl", "ident", "supervisor"} <= set(names)
    assert topo.get("twil_ctrl").command[2] == "services.ctrl"
    sim = topo.get("sim").command
    assert sim[sim.index("--world") + 1] == "twil_wam"


def test_world_without_robot_is_still_checked() -> None:
    """Without --robot the world stays one of the thesis's (a robot file needs --robot)."""
    from mobman.errors import ConfigError

    with pytest.raises(ConfigError):
        stack_variables(world=str(TIAGO))


# ---------------------------------------------------------------------- the operator flow


def _environment(endpoint: str, state_dir: Path) -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("MOBMAN_CONNECT",) and not k.startswith("MOBMAN_BUS_")
    }
    env["COLUMNS"] = "200"
    env["MOBMAN_CONNECT"] = endpoint
    env["MOBMAN_STATE_DIR"] = str(state_dir)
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


def _state_path(state_dir: Path, endpoint: str) -> Path:
    host, port = endpoint_host_port(endpoint)
    return state_dir / f"stack-{host}-{port}.json"


def _rows(listing: str) -> dict[str, tuple[str, str, str]]:
    """``mobman control list``'s table: name → (type, host, state)."""
    out = {}
    for line in listing.splitlines():
        cells = [c.strip() for c in line.strip().strip("│┃").split("│")]
        if len(cells) >= 4 and cells[0] and not cells[0].startswith(("name", "━", "─")):
            out[cells[0]] = (cells[1], cells[2], cells[3])
    return out


@pytest.mark.slow
@needs_erd
def test_operator_flow_on_the_tiago(tmp_path: Path) -> None:
    """The README's flow on the TIAGo (up --robot --detach, list, switch, goal --wait, down): the base ends within 5 cm and 5 deg of the goal in ground truth and nothing is left."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    state_dir = tmp_path / "state"
    env = _environment(endpoint, state_dir)
    up = mobman(
        env,
        "up",
        "--robot",
        "examples/robots/tiago.yaml",
        "--detach",
        "--log-dir",
        str(tmp_path / "logs"),
        timeout_s=180,
    )
    state = read_state(endpoint, _state_path(state_dir, endpoint))
    try:
        assert up.returncode == 0, up.stdout + up.stderr
        assert f"stack up on {endpoint}" in up.stdout
        assert "left out: ident" in up.stdout, up.stdout
        assert (tmp_path / "logs" / "controllers_tiago.yaml").read_text() == controllers_yaml(
            load_robot_file(TIAGO)
        )
        assert state is not None
        services = {row.name.split(" ")[0] for row in state.services}
        assert services == {"zenoh", "sim", "base_ctrl", "arm_ctrl", "supervisor"}, services

        listed = mobman(env, "control", "list")
        assert listed.returncode == 0, listed.stdout + listed.stderr
        rows = _rows(listed.stdout)
        assert {host for _, host, _ in rows.values()} == {"base_ctrl", "arm_ctrl"}, listed.stdout
        assert rows["base_effort"][1:] == ("base_ctrl", "active"), listed.stdout
        assert rows["arm_hold"][1:] == ("arm_ctrl", "active"), listed.stdout
        assert rows["base_backstepping"] == ("nonsmooth_backstepping", "base_ctrl", "inactive")

        switched = mobman(
            env,
            "control",
            "switch",
            "--activate",
            "base_backstepping",
            "--deactivate",
            "base_effort",
        )
        assert switched.returncode == 0, switched.stdout + switched.stderr
        assert "activated base_backstepping" in switched.stdout

        goal = mobman(
            env,
            "control",
            "goal",
            "base_backstepping",
            *(str(v) for v in GOAL),
            "--wait",
            "--timeout",
            "120",
            timeout_s=240,
        )
        assert goal.returncode == 0, goal.stdout + goal.stderr
        assert "reached the goal" in goal.stdout

        echoed = mobman(env, "topic", "echo", "base/ground_truth", "-n", "1", "--json")
        assert echoed.returncode == 0, echoed.stdout + echoed.stderr
        pose = json.loads(echoed.stdout.strip().splitlines()[-1])["message"]
        position_error_m = math.hypot(pose["x_m"] - GOAL[0], pose["y_m"] - GOAL[1])
        heading_error_rad = abs(math.remainder(pose["theta_rad"] - GOAL[2], 2 * math.pi))
        # Realtime, where a loaded machine delays ticks: most runs end 0.8-0.9 cm and < 0.2 deg
        # off; 2 of 50 ended 2.2 cm, and 3.4 cm / 4.1 deg, off while the odometry was within its
        # tolerance (the base drifted where its wheels did not turn). The lockstep scenario
        # (tests/test_any_robot.py) holds the same goal to 2 cm / 2 deg.
        assert position_error_m <= 0.05, pose
        assert heading_error_rad <= math.radians(5.0), pose
    finally:
        down = mobman(env, "down", timeout_s=60)
        left: list[int] = []
        if state is not None:
            deadline = time.monotonic() + 10
            while marked_processes(state.up_id) and time.monotonic() < deadline:
                time.sleep(0.1)
            left = marked_processes(state.up_id)
            for pid in left:
                os.kill(pid, 9)
    assert down.returncode == 0, down.stdout + down.stderr
    assert left == [], f"mobman down left {left}"
    assert not _state_path(state_dir, endpoint).exists()
    status = mobman(env, "status")
    assert status.returncode == 1 and "no stack" in (status.stdout + status.stderr)
