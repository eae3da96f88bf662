"""The simulator's control queries over Zenoh.

Pause/resume/step/reset, initial state, interfaces, claim tables installed at a tick boundary,
statistics.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from mobman.errors import RemoteError
from mobman.msgs import (
    BasePose,
    ClaimsReply,
    Empty,
    JointState,
    ListHardwareInterfacesReply,
    PlanarPose,
    SetClaimsRequest,
    SetInitialStateRequest,
    SimControlReply,
    SimStats,
    StepRequest,
)
from services.sim.harness import Player, SimHarness

pytestmark = pytest.mark.slow

LEFT = "twil_wheel_left_joint"
RIGHT = "twil_wheel_right_joint"
A = Player("twil", "a", (RIGHT, LEFT), (f"{RIGHT}@0=0.01", f"{LEFT}@0=0.01"))
B = Player("twil", "b", (RIGHT, LEFT), (f"{RIGHT}@0=-0.02", f"{LEFT}@0=-0.02"))


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> SimHarness:
    args = ["--claim", f"{LEFT}/effort=a", "--claim", f"{RIGHT}/effort=a", "--start-paused"]
    with SimHarness(tmp_path_factory.mktemp("sim"), "twil", args, [A, B]) as h:
        yield h


def test_paused_sim_stands_still_and_steps_exactly(sim: SimHarness) -> None:
    """While paused the tick does not move; step(n) advances exactly n ticks and replies after."""
    t0 = sim.call("stats", None, SimStats).tick
    time.sleep(0.1)
    assert sim.call("stats", None, SimStats).tick == t0
    reply = sim.call("step", StepRequest(ticks=25), SimControlReply)
    assert reply.ok and reply.paused and reply.tick == t0 + 25
    assert sim.call("stats", None, SimStats).tick == t0 + 25


def test_step_while_running_is_refused(sim: SimHarness) -> None:
    """Step is refused (ok=False) while the simulator runs; pause stops it again."""
    assert sim.call("resume", None, SimControlReply).ok
    assert not sim.call("step", StepRequest(ticks=1), SimControlReply).ok
    paused = sim.call("pause", None, SimControlReply)
    assert paused.paused
    assert sim.call("stats", None, SimStats).tick == paused.tick


def test_list_interfaces_reports_owners_and_limits(sim: SimHarness) -> None:
    """Wheels are effort command interfaces with their owner and URDF limit; every joint has states."""
    reply = sim.call("list_interfaces", None, ListHardwareInterfacesReply)
    commands = {i.name: i for i in reply.command_interfaces}
    assert set(commands) == {f"{LEFT}/effort", f"{RIGHT}/effort"}
    assert commands[f"{LEFT}/effort"].owner == "a" and commands[f"{LEFT}/effort"].limit == 20.0
    states = {i.name for i in reply.state_interfaces}
    assert "twil_castor_swivel_joint/velocity" in states and len(states) == 12


def test_set_claims_applies_from_the_effective_tick(sim: SimHarness) -> None:
    """After set_claims replies, the new owner's commands are applied from effective_tick on and the old owner's up to the tick before (no tick mixes owners)."""
    assert sim.bus is not None
    states = sim.bus.subscriber(sim.keys.joint_states("twil"), JointState, mode="queue")
    time.sleep(0.1)
    sim.call("step", StepRequest(ticks=10), SimControlReply)
    start = sim.call("stats", None, SimStats).tick
    table = {f"{LEFT}/effort": "b", f"{RIGHT}/effort": "b"}
    at = start + 20
    with ThreadPoolExecutor(1) as pool:  # requested while paused, answered once installed
        pending = pool.submit(
            sim.call, "set_claims", SetClaimsRequest(claims=table, at_tick=at), ClaimsReply
        )
        time.sleep(0.1)
        assert not pending.done()
        sim.call("resume", None, SimControlReply)
        reply = pending.result(10.0)
    assert reply.effective_tick == at and reply.claims == table
    assert sim.call("get_claims", None, ClaimsReply).claims == table
    time.sleep(0.2)
    sim.call("pause", None, SimControlReply)
    # the state of tick k carries the efforts applied during tick k-1
    applied = {}
    for r in states.drain():
        applied.setdefault(r.message.tick - 1, dict(zip(r.message.names, r.message.effort))[LEFT])
    assert all(applied[k] == 0.01 for k in range(start, at))
    assert all(applied[k] == -0.02 for k in range(at, at + 20))
    back = sim.call("set_claims", SetClaimsRequest(claims={k: "a" for k in table}), ClaimsReply)
    assert (
        back.effective_tick == sim.call("stats", None, SimStats).tick
    )  # paused: installed at once


def test_unknown_interface_claim_is_an_error_reply(sim: SimHarness) -> None:
    """A claim on an interface the world does not have gets an Error reply and changes nothing."""
    before = sim.call("get_claims", None, ClaimsReply)
    with pytest.raises(RemoteError):
        sim.call("set_claims", SetClaimsRequest(claims={"wam_joint_1/effort": "a"}), ClaimsReply)
    assert sim.call("get_claims", None, ClaimsReply) == before


def test_initial_state_and_reset(sim: SimHarness) -> None:
    """set_initial_state moves the base there; reset returns to it at tick 0."""
    assert sim.bus is not None
    truth = sim.bus.subscriber(sim.keys.ground_truth("twil"), BasePose, mode="latest")
    time.sleep(0.1)
    request = SetInitialStateRequest(
        joint_positions={LEFT: 1.0}, base_pose=PlanarPose(x_m=1.0, y_m=-0.5, theta_rad=0.3)
    )
    assert sim.call("set_initial_state", request, SimControlReply).ok
    sim.call("step", StepRequest(ticks=200), SimControlReply)
    reset = sim.call("reset", None, SimControlReply)
    assert reset.tick == 0
    sim.call("step", StepRequest(ticks=1), SimControlReply)
    pose = truth.recv(2.0).message
    while (r := truth.poll()) is not None:
        pose = r.message
    assert pose.tick == 0
    assert (pose.x_m, pose.y_m, pose.theta_rad) == pytest.approx((1.0, -0.5, 0.3), abs=1e-4)


def test_stats_count_ticks_and_physics_steps(sim: SimHarness) -> None:
    """Statistics report the world, mode and one physics step per tick at the default period."""
    stats = sim.call("stats", Empty(), SimStats)
    assert (stats.world, stats.mode) == ("twil", "lockstep")
    assert stats.physics_steps == stats.ticks > 0 and stats.real_time_factor > 0
