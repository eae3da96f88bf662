"""Supervisor switches over Zenoh (sim twil_wam + twil_ctrl + wam_ctrl + supervisor processes), audited tick by tick from the simulator's apply log."""

from __future__ import annotations

import os
import signal
import textwrap
import time
from collections.abc import Iterator

import numpy as np
import pytest
import yaml

from mobman.control.config import DEFAULT_PATH
from mobman.msgs import ActivityEvent, HostListReply, SwitchReply
from mobman.scenarios.harness import twil_host, wam_host
from tests.supervisor_stack import SupervisedStack, owning

pytestmark = pytest.mark.slow

TWIL = ("twil_effort", "twil_linearizing", "twil_backstepping")
WAM = ("wam_computed_torque", "wam_trajectory", "wam_gravity_hold")
BASELINE = ("twil_effort", "wam_gravity_hold")

PLUGIN = textwrap.dedent(
    '''
    """A test controller type whose activation always fails."""
    from dataclasses import dataclass

    import numpy as np

    from mobman.control import Controller, register_controller_type
    from mobman.errors import ControllerError


    @dataclass(frozen=True)
    class RefusingParams:
        joints: tuple[str, ...] = ()


    class Refusing(Controller):
        type_name = "test_refusing"
        description = "refuses to activate"
        params_type = RefusingParams

        def on_activate(self, state):
            raise ControllerError("test_refusing never activates", hint="it is a test type")

        def compute(self, tick, t_s, dt_s, state):
            return np.zeros(len(self.joints)), ()


    register_controller_type("test_refusing", Refusing)
    '''
)


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SupervisedStack]:
    root = tmp_path_factory.mktemp("supervisor_switch")
    plugin = root / "refusing_plugin.py"
    plugin.write_text(PLUGIN)
    config = yaml.safe_load(DEFAULT_PATH.read_text())
    config["twil_refusing"] = {
        "type": "test_refusing",
        "robot": "twil",
        "host": "twil_ctrl",
        "joints": ["twil_wheel_right_joint", "twil_wheel_left_joint"],
    }
    config_path = root / "controllers.yaml"
    config_path.write_text(yaml.safe_dump(config))
    args = ("--plugin", str(plugin))
    hosts = [twil_host(args=args, config=config_path), wam_host(args=args, config=config_path)]
    with SupervisedStack(
        "twil_wam", hosts, root / "logs", supervisor_args=("--config", str(config_path), *args)
    ) as s:
        s.wait_controllers(lambda st: owning(st, *BASELINE))
        s.resume()
        yield s


def to_baseline(s: SupervisedStack) -> None:
    """Switch back to twil_effort + wam_gravity_hold, whatever is active."""
    states = s.controllers()
    out = [n for n in TWIL + WAM if n not in BASELINE and states[n].claimed_interfaces]
    inc = [n for n in BASELINE if not states[n].claimed_interfaces]
    if out or inc:
        reply = s.switch(inc, out)
        assert isinstance(reply, SwitchReply) and reply.ok, reply


def table_of(
    active: dict[str, str], interfaces: list[str], required: dict[str, tuple[str, ...]]
) -> list[str | None]:
    """Expected owner per interface when ``active`` (robot → controller) own their interfaces."""
    owner = {i: c for c in active.values() for i in required[c]}
    return [owner.get(i) for i in interfaces]


def test_random_switch_sequences_keep_one_owner_and_its_command_every_tick(
    stack: SupervisedStack,
) -> None:
    """1,000 random switch requests.

    Every reply matches a model, and on every tick each claimed interface has exactly the expected
    owner, whose command was applied, and nothing else was.
    """
    s = stack
    to_baseline(s)
    rng = np.random.default_rng(1234)
    states = s.controllers()
    required = {n: states[n].required_command_interfaces for n in TWIL + WAM}
    active = {"twil": "twil_effort", "wam": "wam_gravity_hold"}
    pool = {"twil": TWIL, "wam": WAM}
    history: list[tuple[int, dict[str, str]]] = []
    t0 = time.monotonic()
    kinds: dict[str, int] = {}
    for i in range(1000):
        r = rng.random()
        robots = ["twil", "wam"] if r < 0.15 else [("twil", "wam")[int(rng.integers(2))]]
        new = {
            robot: str(rng.choice([c for c in pool[robot] if c != active[robot]]))
            for robot in robots
        }
        strict = bool(rng.random() < 0.5)
        if r < 0.70:
            kind = "swap"
            reply = s.switch(list(new.values()), [active[robot] for robot in robots], strict=strict)
            assert isinstance(reply, SwitchReply) and reply.ok, (i, reply)
            active.update(new)
        elif r < 0.82:
            kind = "conflict"
            robot = robots[0]
            reply = s.switch([new[robot]], [], strict=strict)
            assert isinstance(reply, SwitchReply) and not reply.ok, (i, reply)
            assert f"held by '{active[robot]}'" in reply.message and "/effort" in reply.message
        elif r < 0.91:
            kind = "best_effort_unknown"
            reply = s.switch(
                [*new.values(), "no_such_controller"],
                [active[robot] for robot in robots],
                strict=False,
            )
            assert isinstance(reply, SwitchReply) and reply.ok, (i, reply)
            assert [d.name for d in reply.dropped] == ["no_such_controller"]
            active.update(new)
        else:
            kind = "strict_invalid"
            robot = robots[0]
            inactive = [c for c in pool[robot] if c not in (active[robot], new[robot])]
            reply = s.switch([new[robot]], [active[robot], str(rng.choice(inactive))], strict=True)
            assert isinstance(reply, SwitchReply) and not reply.ok, (i, reply)
            assert "not active" in reply.message
        kinds[kind] = kinds.get(kind, 0) + 1
        if reply.ok:
            assert reply.effective_tick >= 0
            history.append((reply.effective_tick, dict(active)))
    elapsed = time.monotonic() - t0
    last_tick = s.pause()
    time.sleep(0.3)
    interfaces, records = s.read_log()
    by_tick = {int(r["tick"]): r for r in records}  # type: ignore[arg-type]
    assert len(by_tick) == len(records), "a tick was logged twice"
    first = history[0][0]
    assert all(t in by_tick for t in range(first, last_tick)), "ticks missing from the log"
    ticks = [t for t, _ in history]
    assert ticks == sorted(ticks), "effective ticks go backwards"
    k = 0
    for tick in range(first, last_tick):
        while k + 1 < len(history) and history[k + 1][0] <= tick:
            k += 1
        rec = by_tick[tick]
        expected = table_of(history[k][1], interfaces, required)
        assert rec["owners"] == expected, (tick, rec, history[k])
        for owner, applied in zip(rec["owners"], rec["applied"]):  # type: ignore[call-overload]
            assert applied == owner, (tick, rec)  # the owner's command, and nobody else's
    print(f"1000 switches in {elapsed:.1f} s ({kinds}), {last_tick - first} ticks audited")


def test_strict_switch_with_failing_activation_changes_nothing(stack: SupervisedStack) -> None:
    """A STRICT switch whose incoming controller fails to activate leaves the previous controllers active and commanding, and rolls back the other incoming one."""
    s = stack
    to_baseline(s)
    reply = s.switch(
        ["twil_refusing", "wam_computed_torque"], ["twil_effort", "wam_gravity_hold"], strict=True
    )
    assert isinstance(reply, SwitchReply) and not reply.ok
    assert "twil_refusing" in reply.message and "never activates" in reply.message
    states = s.controllers()
    assert owning(states, *BASELINE)
    assert (
        states["wam_computed_torque"].state == "inactive"
        and states["twil_refusing"].state == "inactive"
    )
    host = s.call_host("wam_ctrl", "list", None, HostListReply)
    assert {r.controller.name: r.controller.state for r in host.controllers}[
        "wam_computed_torque"
    ] == "inactive"
    tick = s.pause()
    s.resume()
    time.sleep(0.3)  # ticks run after the failed switch
    end = s.pause()
    _, records = s.read_log()
    after = [r for r in records if tick <= int(r["tick"]) < end]  # type: ignore[arg-type]
    assert after
    for r in after:
        assert set(r["applied"]) == set(BASELINE), r  # type: ignore[arg-type]
    s.resume()


def test_best_effort_drops_the_failing_activation_and_switches_the_rest(
    stack: SupervisedStack,
) -> None:
    """BEST_EFFORT with one failing activation switches the valid subset and says what it dropped and why."""
    s = stack
    to_baseline(s)
    reply = s.switch(
        ["twil_refusing", "wam_computed_torque"], ["twil_effort", "wam_gravity_hold"], strict=False
    )
    assert isinstance(reply, SwitchReply) and reply.ok and reply.effective_tick >= 0
    assert [d.name for d in reply.dropped] == [
        "twil_refusing"
    ] and "never activates" in reply.dropped[0].reason
    states = s.controllers()
    assert owning(states, "wam_computed_torque") and states["twil_refusing"].state == "inactive"
    assert (
        states["twil_effort"].state == "inactive" and not states["twil_effort"].claimed_interfaces
    )
    to_baseline(s)


@pytest.mark.parametrize("strict", [True, False])
def test_conflicting_activation_is_rejected_naming_interface_and_holder(
    stack: SupervisedStack, strict: bool
) -> None:
    """Activating a controller whose interfaces are held (holder not deactivated) is refused under both strictness modes, naming the interface and its holder; nothing changes."""
    s = stack
    to_baseline(s)
    reply = s.switch(["wam_computed_torque", "twil_linearizing"], ["twil_effort"], strict=strict)
    assert isinstance(reply, SwitchReply) and not reply.ok
    assert "wam_joint_1/effort" in reply.message and "held by 'wam_gravity_hold'" in reply.message
    states = s.controllers()
    assert owning(states, *BASELINE) and states["twil_linearizing"].state == "inactive"
    twice = s.switch(["twil_linearizing", "twil_backstepping"], ["twil_effort"], strict=strict)
    assert isinstance(twice, SwitchReply) and not twice.ok and "requested by both" in twice.message


def test_switch_while_paused_completes_at_the_paused_tick(stack: SupervisedStack) -> None:
    """A switch requested while the simulator is paused completes (its table applies from the tick the simulator stands at) and the new owner commands that tick once resumed."""
    s = stack
    to_baseline(s)
    tick = s.pause()
    t0 = time.monotonic()
    reply = s.switch(["twil_linearizing"], ["twil_effort"], timeout_s=5.0, timeout_ticks=10)
    assert isinstance(reply, SwitchReply) and reply.ok, reply
    assert reply.effective_tick == tick and time.monotonic() - t0 < 5.0
    s.step(5)
    _, records = s.read_log()
    rec = {int(r["tick"]): r for r in records}[tick]  # type: ignore[arg-type]
    assert rec["applied"][:2] == ["twil_linearizing"] * 2  # type: ignore[index]
    s.resume()
    to_baseline(s)


def test_switch_to_a_frozen_host_while_paused_times_out_cleanly(stack: SupervisedStack) -> None:
    """Paused simulator, frozen host.

    The switch fails with a timeout message within its limit (never hangs), nothing changes, and the
    late activation is rolled back once the host wakes.
    """
    s = stack
    to_baseline(s)
    s.pause()
    events = s.collect(s.keys.activity("supervisor"), ActivityEvent)
    time.sleep(0.2)
    wam = s.processes["wam_ctrl"]
    os.killpg(wam.pid, signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        reply = s.switch(["wam_computed_torque"], ["wam_gravity_hold"], timeout_s=0.3)
        elapsed = time.monotonic() - t0
    finally:
        time.sleep(max(0.0, 0.5 - (time.monotonic() - t0)))
        os.killpg(wam.pid, signal.SIGCONT)
    assert isinstance(reply, SwitchReply) and not reply.ok and "timeout" in reply.message, reply
    assert elapsed < 1.5
    s.resume()
    deadline = time.monotonic() + 20.0
    rolled_back = False
    while (
        not rolled_back and time.monotonic() < deadline
    ):  # the host activates it late: rolled back
        rolled_back = any(
            e.kind == "rollback" and e.details.get("controller") == "wam_computed_torque"
            for e in events.messages()
        )
        time.sleep(0.05)
    assert rolled_back
    states = s.wait_controllers(
        lambda st: st["wam_computed_torque"].state == "inactive", timeout_s=10.0
    )
    assert owning(states, *BASELINE)
    host = s.call_host("wam_ctrl", "list", None, HostListReply)
    assert {r.controller.name: r.controller.state for r in host.controllers}[
        "wam_computed_torque"
    ] == "inactive"
