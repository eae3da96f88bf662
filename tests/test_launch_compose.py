"""docker-compose.yml (the one topology) and ``mobman up`` (the same topology as local processes).

No Docker engine here: the compose file is checked for structure, every service's command is
resolved to an importable module / existing CLI command, and then ``mobman up`` runs every
service's compose command locally and must see each one's liveliness token; SIGTERM must leave
no process behind.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from mobman.errors import ConfigError
from mobman.runtime.launch import free_port
from mobman.runtime.stack import (
    COMPOSE_FILE,
    interpolate,
    load_topology,
    marked_processes,
    rewrite_endpoints,
    stack_variables,
)

ROOT = COMPOSE_FILE.resolve().parent  # the package data links to the checkout's compose file
REQUIRED = {"sim", "twil_ctrl", "wam_ctrl", "ident", "supervisor", "recorder"}


def _raw() -> dict:
    return yaml.safe_load(COMPOSE_FILE.read_text())


def test_compose_has_router_and_every_service() -> None:
    """The compose file holds one eclipse/zenoh router and every service of the stack."""
    services = _raw()["services"]
    routers = [
        n for n, s in services.items() if str(s.get("image", "")).startswith("eclipse/zenoh")
    ]
    assert len(routers) == 1
    assert set(services) >= REQUIRED


def test_services_share_one_image_built_from_the_repo() -> None:
    """Every non-router service runs the image built from the repository's Dockerfile, with its base image and wheelhouse as build arguments."""
    services = _raw()["services"]
    images = {
        s["image"] for n, s in services.items() if not str(s["image"]).startswith("eclipse/zenoh")
    }
    assert images == {"mobman:latest"}
    builds = [s.get("build") for s in services.values() if s["image"] == "mobman:latest"]
    assert all(
        b["context"] == "." and set(b["args"]) == {"BASE_IMAGE", "WHEELHOUSE"} for b in builds
    ), builds
    assert (ROOT / "Dockerfile").is_file()


def test_bus_configuration_comes_from_the_environment() -> None:
    """Each service gets its bus endpoints, mode and prefix through MOBMAN_BUS_* variables naming the router."""
    topo = load_topology(COMPOSE_FILE, {})
    router = topo.router
    port = re.search(
        r":(\d+)$",
        [a for a in _raw()["services"][router.name]["command"] if a.startswith("tcp/")][0],
    ).group(1)
    for spec in topo.services:
        if spec.role == "router":
            continue
        env = spec.environment
        assert env["MOBMAN_BUS_CONNECT"] == f"tcp/{router.name}:{port}", spec.name
        assert env["MOBMAN_BUS_MODE"] in ("peer", "client")
        assert env["MOBMAN_BUS_PREFIX"] == "mobman"


def _runnable(module: str) -> bool:
    """Whether ``python -m module`` has something to run (a module, or a package with __main__)."""
    spec = importlib.util.find_spec(module)
    if spec is None:
        return False
    if spec.submodule_search_locations is None:
        return True
    return importlib.util.find_spec(module + ".__main__") is not None


def test_every_command_exists() -> None:
    """Every service command names an importable module with a __main__ or an existing mobman command."""
    from typer.main import get_command

    from mobman.cli import app

    cli_names = set(get_command(app).commands)  # type: ignore[attr-defined]
    topo = load_topology(COMPOSE_FILE, {})
    for spec in topo.services:
        for command in (spec.command if spec.role != "router" else (), spec.local_command or ()):
            if not command:
                continue
            if command[0] == "python":
                assert command[1] == "-m", spec.name
                assert _runnable(command[2]), f"{spec.name}: python -m {command[2]}"
            else:
                assert command[0] == "mobman", spec.name
                assert command[1] in cli_names or command[1] == "--help", (
                    f"{spec.name}: mobman {command[1]}"
                )


def test_interpolation_follows_compose_rules() -> None:
    """${VAR:-default} uses the default when unset or empty, ${VAR-default} only when unset, $$ is a dollar."""
    assert interpolate("${A:-x}/${B-y}/${C}/$$D", {"B": ""}) == "x///$D"
    assert interpolate("${A:-x}", {"A": ""}) == "x"
    assert interpolate("${A:-x}-$A", {"A": "v"}) == "v-v"


def test_endpoints_naming_services_become_local() -> None:
    """Endpoints naming a compose service are rewritten, others are kept."""
    assert (
        rewrite_endpoints("tcp/zenoh:7447,tcp/10.0.0.2:7447", {"zenoh": "tcp/127.0.0.1:9"})
        == "tcp/127.0.0.1:9,tcp/10.0.0.2:7447"
    )


def test_up_options_reach_the_commands(tmp_path: Path) -> None:
    """--world, --realtime and --record change the sim's and recorder's compose commands."""
    record = tmp_path / "r.mcap"
    topo = load_topology(
        COMPOSE_FILE, stack_variables(world="twil", realtime=True, record=record, prefix="p1")
    )
    sim = topo.get("sim").command
    assert sim[sim.index("--world") + 1] == "twil" and sim[sim.index("--mode") + 1] == "realtime"
    assert str(record.resolve()) in topo.get("recorder").command
    assert topo.get("sim").environment["MOBMAN_BUS_PREFIX"] == "p1"


def test_colocated_placement_hands_the_hosts_to_the_sim() -> None:
    """Placement colocated.

    The hosts leave the service list, the sim runs their compose commands (--colocate) and waits for
    their liveliness tokens; isolated leaves the file as it is.
    """
    topo = load_topology(COMPOSE_FILE, stack_variables(prefix="p1"))
    assert topo.placed("isolated").services == topo.services
    placed = topo.placed("colocated")
    names = [s.name for s in placed.services]
    assert "twil_ctrl" not in names and "wam_ctrl" not in names and "sim" in names
    sim = placed.get("sim")
    specs = [sim.command[i + 1] for i, a in enumerate(sim.command) if a == "--colocate"]
    assert [shlex.split(s)[0] for s in specs] == ["services.twil_ctrl", "services.wam_ctrl"]
    assert shlex.split(specs[0])[1:] == list(topo.get("twil_ctrl").command[3:])
    assert sim.also_alive == ("host/twil_ctrl", "host/wam_ctrl") and sim.guests == (
        "twil_ctrl",
        "wam_ctrl",
    )
    only_twil = topo.placed("colocated", without=("wam_ctrl",)).get("sim")
    assert only_twil.command.count("--colocate") == 1
    no_sim = [s.name for s in topo.placed("colocated", without=("sim",)).services]
    assert (
        "twil_ctrl" in no_sim and "wam_ctrl" in no_sim
    )  # without their host, guests run on their own
    with pytest.raises(ConfigError):
        topo.placed("scattered")


# ---------------------------------------------------------------------- the compose commands, run locally


@pytest.fixture(scope="module")
def up(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """``mobman up --placement isolated --record`` as a subprocess.

    Every compose service of the default and record profiles, each its own process.
    """
    d = tmp_path_factory.mktemp("up")
    state = d / "state.json"
    out = open(d / "up.out", "wb")  # noqa: SIM115 (the fixture's process writes it until teardown)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman.cli",
            "up",
            "--world",
            "twil_wam",
            "--placement",
            "isolated",
            "--prefix",
            f"uptest{os.getpid()}",
            "--record",
            str(d / "stack.mcap"),
            "--log-dir",
            str(d / "logs"),
            "--state-file",
            str(state),
            "--endpoint",
            f"tcp/127.0.0.1:{free_port()}",
        ],
        cwd=ROOT,
        stdout=out,
        stderr=subprocess.STDOUT,
        env={**os.environ, "COLUMNS": "200"},
    )
    deadline = time.monotonic() + 150
    while not state.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    info = {
        "proc": proc,
        "dir": d,
        "state": json.loads(state.read_text()) if state.exists() else None,
    }
    yield info
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    for pid in marked_processes(info["state"]["up_id"]) if info["state"] else []:
        os.kill(pid, signal.SIGKILL)


def _output(d: Path) -> str:
    return (d / "up.out").read_text(errors="replace")


@pytest.mark.slow
def test_up_starts_every_compose_service_live(up) -> None:  # type: ignore[no-untyped-def]
    """Mobman up runs each compose service's command and sees its liveliness token."""
    assert up["state"] is not None, _output(up["dir"])
    assert set(up["state"]["pids"]) >= REQUIRED | {"zenoh"}
    from mobman.bus import Bus, BusConfig

    prefix = up["state"]["prefix"]
    with Bus(BusConfig(mode="peer", connect=(up["state"]["router"],), prefix=prefix)) as bus:
        watcher = bus.liveliness_watcher(f"{prefix}/alive/**")
        for key in ("sim", "host/twil_ctrl", "host/wam_ctrl", "ident", "supervisor", "recorder"):
            assert watcher.wait_for(f"{prefix}/alive/{key}", True, 10.0), key


@pytest.mark.slow
def test_up_reports_a_service_that_dies(up) -> None:  # type: ignore[no-untyped-def]
    """A service killed under mobman up is reported by name."""
    assert up["state"] is not None
    os.killpg(up["state"]["pids"]["ident"], signal.SIGKILL)
    deadline = time.monotonic() + 15
    while "service ident exited" not in _output(up["dir"]) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert "service ident exited" in _output(up["dir"])


@pytest.mark.slow
def test_up_sigterm_leaves_no_process(up) -> None:  # type: ignore[no-untyped-def]
    """After SIGTERM mobman up exits and no process it started is left, and the recording is finished."""
    assert up["state"] is not None
    up["proc"].send_signal(signal.SIGTERM)
    up["proc"].wait(timeout=60)
    left = marked_processes(up["state"]["up_id"])
    assert left == []
    for pid in up["state"]["pids"].values():
        assert (
            not Path(f"/proc/{pid}").exists()
            or Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
        )
    from mcap.reader import make_reader

    with open(up["dir"] / "stack.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert (
        summary is not None
        and summary.statistics is not None
        and summary.statistics.message_count > 0
    )
