"""`mobman control goal`'s send-and-wait loop against a scripted controller (no processes)."""

from __future__ import annotations

import collections
import types
from collections.abc import Callable
from typing import Any

import pytest

from mobman.cli import control_goal as g
from mobman.msgs import BaseGoal, ControllerState, ControllerStatus

GOAL = BaseGoal(x_m=1.0, y_m=0.0, theta_rad=0.0)


def status(
    accepted: int = 0,
    *,
    reached: bool = False,
    ok: bool = True,
    rejected: int = 0,
    error: str = "",
    reference_error: str = "",
    e: float = 0.5,
) -> ControllerStatus:
    return ControllerStatus(
        controller="bs",
        tick=1,
        stamp_ns=1,
        ok=ok,
        error=error,
        names=("e", "heading_error_rad"),
        values=(e, 0.0),
        goal_reached=reached,
        accepted_references=accepted,
        rejected_references=rejected,
        reference_error=reference_error,
    )


class FakeBus:
    """A bus whose status subscriber is fed by ``respond(put_number)`` on every put of the goal."""

    prefix = "p"

    def __init__(
        self, baseline: ControllerStatus | None, respond: Callable[[int], list[ControllerStatus]]
    ) -> None:
        self.queue: collections.deque[ControllerStatus] = collections.deque(
            [baseline] if baseline else []
        )
        self.respond = respond
        self.puts = 0

    def subscriber(self, key: str, message_type: Any, **_: Any) -> Any:
        bus = self

        class Sub:
            def recv(self, timeout_s: float | None = None) -> Any:
                if bus.queue:
                    return types.SimpleNamespace(message=bus.queue.popleft())
                import time

                time.sleep(min(timeout_s or 0.0, 0.01))
                return None

            def drain(self) -> list[Any]:
                out = [types.SimpleNamespace(message=m) for m in bus.queue]
                bus.queue.clear()
                return out

        return Sub()

    def publisher(self, key: str, message_type: Any) -> Any:
        bus = self

        class Pub:
            def put(self, message: Any) -> None:
                assert message == GOAL
                bus.puts += 1
                bus.queue.extend(bus.respond(bus.puts))

        return Pub()


def active() -> ControllerState:
    return ControllerState(name="bs", type="nonsmooth_backstepping", host="h", state="active")


def run(
    bus: FakeBus, *, wait: bool = True, timeout_s: float = 5.0, state: Callable[[], Any] = active
) -> g.GoalOutcome:
    return g.send_goal(
        bus,
        "twil",
        "bs",
        "nonsmooth_backstepping",
        GOAL,
        wait=wait,
        timeout_s=timeout_s,
        controller_state=state,
    )


def test_a_stale_reached_flag_is_not_taken_for_the_new_goal() -> None:
    """Statuses still about the previous goal (count not grown) never end the wait; the new goal's do."""
    bus = FakeBus(
        status(3, reached=True),
        lambda n: [status(3, reached=True), status(4, e=0.2), status(4, reached=True, e=0.01)],
    )
    outcome = run(bus)
    assert outcome.code == g.EXIT_REACHED and outcome.reached
    assert outcome.status.accepted_references == 4 and outcome.status.values[0] == 0.01


def test_a_lost_goal_is_sent_again_until_taken() -> None:
    """No status shows the first put taken: the goal is re-sent, and the second one is reached."""
    bus = FakeBus(status(0), lambda n: [] if n == 1 else [status(1, reached=True)])
    outcome = run(bus)
    assert outcome.code == g.EXIT_REACHED and bus.puts == 2


def test_an_error_status_exits_5_with_the_controller_error() -> None:
    """A status with ok False ends the wait with EXIT_CONTROLLER_ERROR and the error in the message."""
    bus = FakeBus(status(0), lambda n: [status(1), status(1, ok=False, error="ValueError: boom")])
    outcome = run(bus)
    assert outcome.code == g.EXIT_CONTROLLER_ERROR == 5 and "boom" in outcome.message


def test_a_rejected_goal_exits_5_with_the_reason() -> None:
    """The rejected count growing (not the accepted one) means the goal was refused: exit 5 with its reason."""
    bus = FakeBus(
        status(2), lambda n: [status(2, rejected=1, reference_error="ControllerError: unreachable")]
    )
    outcome = run(bus)
    assert outcome.code == 5 and outcome.outcome == "rejected" and "unreachable" in outcome.message


def test_deactivation_while_waiting_exits_4() -> None:
    """When the supervisor says the controller is no longer active the wait ends with EXIT_DEACTIVATED."""
    bus = FakeBus(status(0), lambda n: [status(1)])
    inactive = ControllerState(name="bs", type="nonsmooth_backstepping", host="h", state="inactive")
    outcome = run(bus, state=lambda: inactive)
    assert outcome.code == g.EXIT_DEACTIVATED == 4 and "inactive" in outcome.message


def test_timeout_exits_3_with_the_last_errors() -> None:
    """A goal taken but never reached ends at --timeout with EXIT_TIMEOUT and the last status."""
    bus = FakeBus(status(0), lambda n: [status(1, e=0.3)])
    outcome = run(bus, timeout_s=0.5)
    assert (
        outcome.code == g.EXIT_TIMEOUT == 3
        and g.goal_errors("nonsmooth_backstepping", outcome.status)["distance_m"] == 0.3
    )
    assert 0.5 <= outcome.elapsed_s < 2.0


def test_without_wait_the_command_ends_once_the_goal_is_taken() -> None:
    """Without --wait, the first status with the count grown ends the command with exit 0, not reached."""
    bus = FakeBus(status(0), lambda n: [status(1, e=0.9)])
    outcome = run(bus, wait=False)
    assert outcome.code == 0 and outcome.outcome == "taken" and not outcome.reached


def test_no_status_is_exit_1_with_a_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    """A controller that publishes no status (a paused simulator) ends --wait with exit 1 saying so."""
    monkeypatch.setattr(g, "FIRST_STATUS_WAIT_S", 0.1)
    outcome = run(FakeBus(None, lambda n: []))
    assert (
        outcome.code == g.EXIT_FAILED == 1
        and "no status" in outcome.message
        and "resume" in outcome.message
    )
