"""`mobman control` driven as a user would (subprocesses) against sim + twil_ctrl + supervisor."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from collections.abc import Iterator

import pytest

from mobman.runtime.launch import bus_args, free_port
from mobman.scenarios.harness import twil_host
from tests.supervisor_stack import SupervisedStack, owning, running

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SupervisedStack]:
    with running(
        "twil", [twil_host()], tmp_path_factory.mktemp("supervisor_cli"), "twil_effort"
    ) as s:
        yield s


def control(s: SupervisedStack, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mobman.cli", "control", *args, *bus_args(s.peer_config())],
        capture_output=True,
        text=True,
        timeout=90,
    )


def test_list_json_and_tables(stack: SupervisedStack) -> None:
    """List --json returns every controller with its state; list -v, types and interfaces print tables."""
    out = control(stack, "list", "--json")
    assert out.returncode == 0, out.stderr
    states = {c["name"]: c["state"] for c in json.loads(out.stdout)["controllers"]}
    assert states["twil_effort"] == "active" and states["twil_linearizing"] == "inactive"
    verbose = control(stack, "list", "-v")
    assert (
        verbose.returncode == 0
        and "twil_wheel_left_joint/effort" in verbose.stdout
        and "twil_effort" in verbose.stdout
    )
    types = control(stack, "types")
    assert types.returncode == 0 and "nonsmooth_backstepping" in types.stdout
    interfaces = control(stack, "interfaces", "--json")
    owners = {i["name"]: i["owner"] for i in json.loads(interfaces.stdout)["command_interfaces"]}
    assert owners == {
        "twil_wheel_right_joint/effort": "twil_effort",
        "twil_wheel_left_joint/effort": "twil_effort",
    }


def test_switch_set_state_and_errors(stack: SupervisedStack) -> None:
    """Switch prints the effective tick.

    Set-state; conflicts, unload of an active controller and unknown names exit non-zero with a
    one-line reason (unknown names list what exists).
    """
    ok = control(
        stack, "switch", "--activate", "twil_linearizing", "--deactivate", "twil_effort", "--json"
    )
    assert ok.returncode == 0, ok.stderr
    reply = json.loads(ok.stdout)
    assert reply["ok"] and reply["effective_tick"] >= 0
    conflict = control(stack, "set-state", "twil_backstepping", "active")
    assert conflict.returncode == 1 and "held by 'twil_linearizing'" in conflict.stderr
    assert len(conflict.stderr.strip().splitlines()) == 1
    unload = control(stack, "unload", "twil_linearizing")
    assert unload.returncode == 1 and "active" in unload.stderr
    back = control(stack, "set-state", "twil_linearizing", "inactive")
    assert back.returncode == 0, back.stderr
    on = control(stack, "set-state", "twil_effort", "active")
    assert on.returncode == 0, on.stderr
    assert owning(stack.controllers(), "twil_effort")
    unknown = control(stack, "switch", "--activate", "no_such_controller")
    assert unknown.returncode == 1
    assert (
        "no_such_controller" in unknown.stderr
        and "twil_effort" in unknown.stderr
        and "twil_backstepping" in unknown.stderr
    )
    load = control(stack, "load", "no_such_controller")
    assert load.returncode == 1 and "twil_ctrl" in load.stderr


def test_set_param_and_lifecycle(stack: SupervisedStack) -> None:
    """set-param applies valid values and refuses unknown keys; cleanup, unload and load --configure round-trip."""
    ok = control(stack, "set-param", "twil_effort", "command_timeout_s=1.0")
    assert ok.returncode == 0, ok.stderr
    bad = control(stack, "set-param", "twil_effort", "no_such_key=1")
    assert bad.returncode == 1 and "no_such_key" in bad.stderr
    for args in (
        ("cleanup", "twil_backstepping"),
        ("unload", "twil_backstepping"),
        ("load", "twil_backstepping", "--configure"),
    ):
        out = control(stack, *args)
        assert out.returncode == 0, (args, out.stderr)
    assert stack.controllers()["twil_backstepping"].state == "inactive"


def test_no_supervisor_is_a_clear_error(stack: SupervisedStack) -> None:
    """Linked to a stack with no supervisor on the prefix, the CLI exits 1 saying so, within its wait."""
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobman.cli",
            "control",
            "list",
            "--wait",
            "0.5",
            *bus_args(dataclasses.replace(stack.peer_config(), prefix=f"nobody{stack.sim_port}")),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1 and "no supervisor" in out.stderr


def test_no_stack_is_a_clear_error() -> None:
    """With nothing at the endpoint given, the CLI exits 1 saying there is no stack there and how to start one."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobman.cli",
            "control",
            "list",
            "--wait",
            "0.5",
            "--connect",
            endpoint,
            "--no-multicast",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (
        out.returncode == 1
        and f"no mobman stack at {endpoint}" in out.stderr
        and "mobman up" in out.stderr
    )
