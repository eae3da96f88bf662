"""Controller-host lifecycle queries over Zenoh, against a real simulator and twil_ctrl process."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from mobman.msgs import (
    ActivateRequest,
    ActivityEvent,
    CleanupRequest,
    ConfigureRequest,
    ControllerReport,
    DeactivateRequest,
    EffortReference,
    Error,
    HostListReply,
    JointEffortCommand,
    LifecycleReply,
    ListControllerTypesReply,
    LoadRequest,
    NameRequest,
    SetParametersRequest,
    UnloadRequest,
)
from mobman.scenarios.harness import TWIL_WHEELS, Stack, claims_for, twil_host

pytestmark = pytest.mark.slow
HOST = "twil_ctrl"


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    with Stack(
        "twil",
        [twil_host("twil_effort")],
        claims_for("twil_effort", TWIL_WHEELS),
        log_dir=tmp_path_factory.mktemp("logs"),
    ) as s:
        s.step(1)
        yield s


def query(stack: Stack, verb: str, request: object, reply_type: type) -> object:
    return stack.bus.query(stack.keys.host(HOST, verb), request, reply_type, timeout_s=10.0)  # type: ignore[arg-type]


def test_list_reports_types_and_configured_controllers(stack: Stack) -> None:
    """List names every registered type and the host's configured controllers with their states."""
    from mobman.control import controller_types

    reply = stack.call_host(HOST, "list", None, HostListReply)
    assert {t.type for t in reply.types} == set(controller_types())
    states = {r.controller.name: r.controller.state for r in reply.controllers}
    assert states["twil_effort"] == "active" and states["twil_backstepping"] == "inactive"
    types = stack.call_host(HOST, "list_controller_types", None, ListControllerTypesReply)
    assert {t.type for t in types.types} == set(controller_types())


def test_unknown_type_is_refused_with_the_known_types(stack: Stack) -> None:
    """Loading an unknown type gets an Error (unknown_type) whose hint lists the registered types."""
    reply = query(stack, "load", LoadRequest(name="x", type="no_such_type"), LifecycleReply)
    assert isinstance(reply, Error) and reply.code == "unknown_type"
    assert "effort_forward" in reply.hint and "nonsmooth_backstepping" in reply.hint


def test_unknown_controller_is_refused_with_the_loaded_ones(stack: Stack) -> None:
    """configure/activate/get_state of an unknown name get unknown_controller listing what is loaded."""
    for verb, request in (
        ("configure", ConfigureRequest(name="ghost")),
        ("activate", ActivateRequest(name="ghost")),
        ("get_state", NameRequest(name="ghost")),
    ):
        reply = query(stack, verb, request, LifecycleReply)
        assert isinstance(reply, Error) and reply.code == "unknown_controller", verb
        assert "twil_effort" in reply.message


def test_wrong_state_is_refused(stack: Stack) -> None:
    """Unloading an active controller is refused with invalid_state."""
    reply = query(stack, "unload", UnloadRequest(name="twil_effort"), LifecycleReply)
    assert isinstance(reply, Error) and reply.code == "invalid_state"


def test_full_lifecycle_of_a_new_controller(stack: Stack) -> None:
    """Load → configure → activate (it answers ticks) → deactivate → cleanup → unload, each with an ActivityEvent."""
    events = stack.collect(stack.keys.activity(HOST), ActivityEvent)
    time.sleep(0.2)
    load = LoadRequest(
        name="extra",
        type="effort_forward",
        joints=TWIL_WHEELS,
        parameters={"command_timeout_s": 5.0},
    )
    steps = [
        ("load", load, "unconfigured"),
        ("configure", ConfigureRequest(name="extra"), "inactive"),
        ("activate", ActivateRequest(name="extra"), "active"),
    ]
    for verb, request, state in steps:
        reply = stack.call_host(HOST, verb, request, LifecycleReply)
        assert reply.ok and reply.controller is not None and reply.controller.state == state, verb
    commands = stack.collect(stack.keys.effort_command("twil", "extra"), JointEffortCommand)
    time.sleep(0.2)
    next_tick = stack.step(20)
    time.sleep(0.2)
    ticks = [c.tick for c in commands.messages()]
    assert ticks[-1] == next_tick - 1 and ticks == sorted(set(ticks))
    report = stack.call_host(HOST, "get_state", NameRequest(name="extra"), ControllerReport)
    assert report.timing.updates >= 20 and report.timing.max_us >= report.timing.p50_us > 0
    reply = stack.call_host(
        HOST,
        "set_parameters",
        SetParametersRequest(name="extra", parameters={"command_timeout_s": 1.0}),
        LifecycleReply,
    )
    assert reply.ok
    bad = query(
        stack,
        "set_parameters",
        SetParametersRequest(name="extra", parameters={"nope": 1.0}),
        LifecycleReply,
    )
    assert isinstance(bad, Error) and bad.code == "invalid_parameters"
    for verb, request, state in (
        ("deactivate", DeactivateRequest(name="extra"), "inactive"),
        ("cleanup", CleanupRequest(name="extra"), "unconfigured"),
        ("unload", UnloadRequest(name="extra"), "finalized"),
    ):
        reply = stack.call_host(HOST, verb, request, LifecycleReply)
        assert reply.ok and reply.controller is not None and reply.controller.state == state, verb
    time.sleep(0.3)
    transitions = [
        e.details.get("transition")
        for e in events.messages()
        if e.details.get("controller") == "extra"
    ]
    assert transitions == [
        "load",
        "configure",
        "activate",
        "set_parameters",
        "deactivate",
        "cleanup",
        "unload",
    ]
    names = {
        r.controller.name for r in stack.call_host(HOST, "list", None, HostListReply).controllers
    }
    assert "extra" not in names


def test_reference_moves_the_wheels(stack: Stack) -> None:
    """An EffortReference on the active controller's reference topic is forwarded to the simulator."""
    commands = stack.collect(stack.keys.effort_command("twil", "twil_effort"), JointEffortCommand)
    stack.publish(
        stack.keys.reference("twil", "twil_effort"),
        EffortReference(names=TWIL_WHEELS, effort=(0.1, -0.1)),
    )
    time.sleep(0.1)
    stack.step(5)
    time.sleep(0.2)
    last = commands.messages()[-1]
    assert dict(zip(last.names, last.effort)) == {TWIL_WHEELS[0]: 0.1, TWIL_WHEELS[1]: -0.1}
