"""The controller host's lifecycle, ticks, errors and odometry in one process.

The host runs on an in-memory bus (:mod:`mobman.bus.memory`); its queries are sent without
waiting and answered when the test steps it at a tick boundary (no Zenoh session, no child
process).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from mobman.bus import Keys
from mobman.bus.memory import MemoryBus, MemoryIncomingQuery, MemoryNetwork
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import (
    ActivateRequest,
    ActivityEvent,
    BasePose,
    CleanupRequest,
    ConfigureRequest,
    DeactivateRequest,
    Empty,
    Error,
    HostListReply,
    JointEffortCommand,
    JointState,
    LifecycleReply,
    LoadRequest,
    NameRequest,
    SetParametersRequest,
    UnloadRequest,
)
from mobman.runtime.host import ControllerHost, HostConfig

HOST = "twil_ctrl"
WHEELS = WHEEL_JOINTS
BACKSTEPPING = """
backstepping:
  type: nonsmooth_backstepping
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  params:
    gain_schedule: false
"""
CONFIG = """
controller_manager:
  update_rate: 1000
effort:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  params:
    command_timeout_s: 0.5
  active: true
slow:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  update_rate: 250
arm:
  type: gravity_hold
  robot: wam
  host: wam_ctrl
"""


class Rig:
    """A host on an in-memory bus, stepped by the test; commands through the sink."""

    def __init__(self, tmp_path: Path, extra: str = "", **config: Any) -> None:
        (tmp_path / "controllers.yaml").write_text(CONFIG + extra)
        self.network = MemoryNetwork()
        self.bus = MemoryBus("hip", self.network)
        self.observer = MemoryBus("hip", self.network)
        self.keys = Keys("hip")
        self.commands: list[JointEffortCommand] = []
        self.events = self.observer.subscriber(
            self.keys.activity(HOST), ActivityEvent, mode="queue"
        )
        self.host = ControllerHost(
            HostConfig(
                host_name=HOST,
                robot="twil",
                controllers_file=tmp_path / "controllers.yaml",
                **config,
            ),
            self.bus,  # type: ignore[arg-type]
            command_sink=self.commands.append,
        )
        self.tick = 0
        self.wheels = [0.0, 0.0]

    def state(self, tick: int) -> JointState:
        return JointState(
            robot="twil",
            tick=tick,
            stamp_ns=tick * 1_000_000,
            names=WHEELS,
            position=tuple(self.wheels),
            velocity=(0.0, 0.0),
            effort=(0.0, 0.0),
        )

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.tick += 1
            self.host.step(self.state(self.tick))

    def send(self, verb: str, request: Any) -> MemoryIncomingQuery[Any]:
        return self.observer.send_query(self.keys.host(HOST, verb), request)

    def ask(self, verb: str, request: Any, *, tick: bool = True) -> Any:
        """Send a query, then one tick (or, ``tick=False``, an idle boundary) answers it."""
        pending = self.send(verb, request)
        self.step() if tick else self.host.idle()
        assert pending.wait(1.0), f"{verb} not answered at the boundary"
        return pending.result

    def close(self) -> None:
        if self.host.dispatch is not None:
            self.host.dispatch.linger_s = 0.0  # nothing in flight to wait for in memory
        self.host.close()
        self.bus.close()
        self.observer.close()


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    r = Rig(tmp_path)
    try:
        yield r
    finally:
        r.close()


def states(rig: Rig) -> dict[str, str]:
    reply = rig.ask("list", Empty(), tick=False)
    assert isinstance(reply, HostListReply)
    return {r.controller.name: r.controller.state for r in reply.controllers}


def test_the_host_loads_and_configures_what_its_config_names(rig: Rig) -> None:
    """At start the host has loaded and configured every controller of its name, none of another host's."""
    got = states(rig)
    assert set(got) == {"effort", "slow"}
    assert got["slow"] == "inactive"


def test_a_query_is_answered_only_at_a_tick_boundary(rig: Rig) -> None:
    """A lifecycle query waits until the host's loop reaches a boundary (a step or an idle)."""
    rig.step()
    pending = rig.send("deactivate", DeactivateRequest(name="slow"))
    assert not pending.wait(0.01)
    rig.host.idle()
    assert pending.wait(1.0) and isinstance(pending.result, Error)


def test_the_full_lifecycle_through_its_queries(rig: Rig) -> None:
    """Cleanup → unload → load → configure → activate → deactivate → cleanup, each ok with the new state."""
    rig.step()
    assert states(rig)["slow"] == "inactive"
    steps = [
        ("cleanup", CleanupRequest(name="slow"), "unconfigured"),
        ("unload", UnloadRequest(name="slow"), "finalized"),
        ("load", LoadRequest(name="slow"), "unconfigured"),
        ("configure", ConfigureRequest(name="slow"), "inactive"),
        ("activate", ActivateRequest(name="slow"), "active"),
        ("deactivate", DeactivateRequest(name="slow"), "inactive"),
        ("cleanup", CleanupRequest(name="slow"), "unconfigured"),
        ("unload", UnloadRequest(name="slow"), "finalized"),
    ]
    for verb, request, state in steps:
        reply = rig.ask(verb, request)
        assert isinstance(reply, LifecycleReply) and reply.ok, (verb, reply)
        if state != "finalized":
            assert reply.controller is not None and reply.controller.state == state, verb
    assert "slow" not in states(rig)


def test_lifecycle_changes_are_published_as_activity_events(rig: Rig) -> None:
    """Every transition publishes a controller_state ActivityEvent naming the controller and the transition."""
    rig.step()
    rig.events.drain()
    rig.ask("activate", ActivateRequest(name="slow"))
    rig.ask("deactivate", DeactivateRequest(name="slow"))
    got = [
        (e.message.details["controller"], e.message.details["transition"])
        for e in rig.events.drain()
    ]
    assert got == [("slow", "activate"), ("slow", "deactivate")]


@pytest.mark.parametrize(
    ("verb", "request_", "code"),
    [
        ("activate", ActivateRequest(name="nope"), "unknown_controller"),
        ("deactivate", DeactivateRequest(name="slow"), "invalid_state"),
        ("load", LoadRequest(name="slow"), "exists"),
        ("load", LoadRequest(name="x", type="no_such_type"), "unknown_type"),
        ("load", LoadRequest(name="y", host="wam_ctrl"), "wrong_host"),
        ("load", LoadRequest(name="arm"), "wrong_robot"),
        ("unload", UnloadRequest(name="effort"), "invalid_state"),
        (
            "set_parameters",
            SetParametersRequest(name="slow", parameters={"no_such": 1.0}),
            "invalid_parameters",
        ),
        ("get_state", NameRequest(name="nope"), "unknown_controller"),
    ],
)
def test_refusals_carry_their_snake_case_code(
    rig: Rig, verb: str, request_: Any, code: str
) -> None:
    """Each refused lifecycle request is an Error with its code, and changes nothing."""
    rig.step()
    before = states(rig)
    if verb == "unload":
        assert (
            rig.ask("activate", ActivateRequest(name="effort")).ok
            if before["effort"] != "active"
            else True
        )
        before = states(rig)
    reply = rig.ask(verb, request_)
    assert isinstance(reply, Error) and reply.code == code, reply
    assert states(rig) == before


def test_an_active_controller_answers_every_tick_with_that_tick(rig: Rig) -> None:
    """While active a controller sends one command per tick tagged with the state's tick; none once deactivated."""
    rig.step()
    rig.ask("activate", ActivateRequest(name="slow"))
    first = rig.tick
    rig.commands.clear()
    rig.step(7)
    ticks = [c.tick for c in rig.commands if c.controller == "slow"]
    assert ticks == list(range(first + 1, first + 8))
    rig.ask("deactivate", DeactivateRequest(name="slow"))
    rig.commands.clear()
    rig.step(3)
    assert [c for c in rig.commands if c.controller == "slow"] == []


def test_activate_before_any_state_waits_for_the_first_one(rig: Rig) -> None:
    """An activation asked before any joint state is answered at the first state, active from its tick."""
    pending = rig.send("activate", ActivateRequest(name="slow"))
    rig.host.idle()
    assert not pending.wait(0.01)
    rig.step()
    assert pending.wait(1.0)
    reply = pending.result
    assert isinstance(reply, LifecycleReply) and reply.ok and reply.controller.state == "active"
    assert [c.tick for c in rig.commands if c.controller == "slow"] == [1]


def test_activate_without_any_state_fails_no_state_after_the_wait(tmp_path: Path) -> None:
    """With no joint state within query_wait_s the waiting activation fails with no_state."""
    r = Rig(tmp_path, query_wait_s=0.02)
    try:
        pending = r.send("activate", ActivateRequest(name="slow"))
        r.host.idle()
        import time

        time.sleep(0.03)
        r.host.idle()
        assert pending.wait(1.0) and isinstance(pending.result, Error)
        assert pending.result.code == "no_state"
    finally:
        r.close()


def test_set_parameters_applies_between_ticks_and_needs_a_configured_controller(rig: Rig) -> None:
    """set_parameters changes a configured controller's parameter at the boundary; an unconfigured one refuses."""
    rig.step()
    reply = rig.ask(
        "set_parameters", SetParametersRequest(name="slow", parameters={"command_timeout_s": 0.25})
    )
    assert isinstance(reply, LifecycleReply) and reply.ok
    assert rig.host.slots["slow"].controller.params.command_timeout_s == 0.25
    rig.ask("cleanup", CleanupRequest(name="slow"))
    refused = rig.ask(
        "set_parameters", SetParametersRequest(name="slow", parameters={"command_timeout_s": 0.5})
    )
    assert isinstance(refused, Error) and refused.code == "invalid_state"


def test_a_slower_controller_holds_its_command_between_updates(rig: Rig) -> None:
    """A 250 Hz controller on the 1 kHz host updates every 4th tick from its activation and sends every tick."""
    rig.step()
    rig.ask("activate", ActivateRequest(name="slow"))
    rig.step(8)
    slot = rig.host.slots["slow"]
    assert slot.divisor == 4 and slot.ticks == 9 and slot.updates == 3


def test_set_parameters_of_a_controller_leaves_the_host_odometry_alone(tmp_path: Path) -> None:
    """Changing a controller's wheel radius changes neither the host's odometry parameters nor the published pose."""
    rig = Rig(tmp_path, BACKSTEPPING)
    try:
        _odometry_stays(rig)
    finally:
        rig.close()


def _odometry_stays(rig: Rig) -> None:
    from mobman import ROBOTS_DIR
    from mobman.models.twil import twil_parameters_from_urdf

    model = twil_parameters_from_urdf(ROBOTS_DIR / "twil.urdf")
    odometry = rig.observer.subscriber(rig.keys.odometry("twil"), BasePose, mode="queue")
    rig.step()
    rig.ask("activate", ActivateRequest(name="backstepping"))
    reply = rig.ask(
        "set_parameters",
        SetParametersRequest(
            name="backstepping",
            parameters={
                "wheel_radius_m": 2 * model.radius_m,
                "half_track_m": 3 * model.half_track_m,
            },
        ),
    )
    assert isinstance(reply, LifecycleReply) and reply.ok, reply
    assert rig.host.odometry is not None
    assert (rig.host.odometry.radius_m, rig.host.odometry.half_track_m) == (
        model.radius_m,
        model.half_track_m,
    )
    odometry.drain()
    rig.wheels = [rig.wheels[0] + 1.0, rig.wheels[1] + 1.0]  # both wheels one radian forward
    x0 = rig.host.odometry.x_m
    rig.step()
    pose = odometry.drain()[-1].message
    assert math.isclose(pose.x_m - x0, model.radius_m, rel_tol=1e-9)


def test_closing_the_host_withdraws_its_liveliness(rig: Rig) -> None:
    """The host's token alive/host/<name> is alive while it runs and gone once it is closed."""
    watcher = rig.observer.liveliness_watcher(rig.keys.alive("host/*"))
    key = rig.keys.alive(f"host/{HOST}")
    assert key in watcher.alive
    rig.host.close()
    rig.bus.close()
    assert key not in watcher.alive


def test_the_host_odometry_parameters_come_from_its_robot_description() -> None:
    """The host's r and b are its robot description's (twil_wam.urdf), else its robot file's URDF (twil.urdf)."""
    from mobman import ROBOTS_DIR
    from mobman.description import load_robot_file
    from mobman.models.twil import twil_parameters_from_urdf
    from mobman.runtime.host.service import odometry_parameters

    robot = load_robot_file("twil")
    wheels = robot.bases[0].wheels
    for description, urdf in (
        ("twil_wam.urdf", "twil_wam.urdf"),
        ("", "twil.urdf"),
        ("wam.urdf", "twil.urdf"),
    ):
        model = twil_parameters_from_urdf(ROBOTS_DIR / urdf)
        assert odometry_parameters(robot, wheels, description) == (
            model.radius_m,
            model.half_track_m,
        )


def test_the_host_never_activates_an_active_true_controller_on_its_own(rig: Rig) -> None:
    """active: true in the configuration is the supervisor's start-up list: the host leaves it inactive and sends nothing."""
    rig.step(5)
    assert states(rig)["effort"] == "inactive"
    assert rig.commands == []


def test_a_controller_named_to_activate_is_activated_on_the_first_state(tmp_path: Path) -> None:
    """A host told to activate a controller (a stack without a supervisor) activates it at the first state's tick."""
    r = Rig(tmp_path, activate=("slow",))
    try:
        r.step(3)
        assert [c.tick for c in r.commands if c.controller == "slow"] == [1, 2, 3]
        assert states(r)["effort"] == "inactive"
    finally:
        r.close()
