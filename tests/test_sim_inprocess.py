"""The simulator's tick and claim logic in one process, in milliseconds.

SimService runs on the model backend and the in-memory bus (:mod:`mobman.bus.memory`): no
Zenoh, no child process, no PyBullet.

The test publishes a controller's commands for tick k before running tick k (lockstep collects
what has arrived first), and sends the control queries without waiting; the loop answers them at
its tick boundary (:meth:`SimService._between_ticks`).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from mobman.bus import Keys
from mobman.bus.memory import MemoryBus, MemoryNetwork
from mobman.msgs import (
    ActivityEvent,
    ClaimsReply,
    Empty,
    Error,
    JointEffortCommand,
    SetClaimsRequest,
    SimControlReply,
    StepRequest,
)
from services.sim.claims import ClaimTable, CommandMixer
from services.sim.config import load_sim_config
from services.sim.service import SimService

PREFIX = "inproc"
RIGHT, LEFT = "twil_wheel_right_joint", "twil_wheel_left_joint"
WHEELS = (RIGHT, LEFT)
BOTH = {f"{RIGHT}/effort": "base", f"{LEFT}/effort": "base"}
DT_S = 0.001


class Rig:
    """A simulator on a memory network, and a controller's session on it."""

    def __init__(self, **overrides: object) -> None:
        settings: dict[str, object] = {
            "world": "twil",
            "backend": "model",
            "claims": dict(BOTH),
            "lockstep_deadline_s": 0.002,  # lockstep waits this long for a silent owner
            "republish_s": 0.0,
        }
        settings.update(overrides)
        self.network = MemoryNetwork()
        self.sim = SimService(load_sim_config(None, settings, environ={}), self.network.bus(PREFIX))
        self.ctl: MemoryBus = self.network.bus(PREFIX)
        self.keys = Keys(PREFIX)
        self._pubs: dict[str, object] = {}
        self.activity = self.ctl.subscriber(self.keys.activity("sim"), ActivityEvent, mode="queue")

    def send(self, controller: str, tick: int, effort: tuple[float, ...], names=WHEELS) -> None:  # type: ignore[no-untyped-def]
        """Publish ``controller``'s command for ``tick``."""
        if controller not in self._pubs:
            self._pubs[controller] = self.ctl.publisher(
                self.keys.effort_command("twil", controller), JointEffortCommand
            )
        self._pubs[controller].put(  # type: ignore[attr-defined]
            JointEffortCommand(
                controller=controller,
                tick=tick,
                stamp_ns=tick * 1_000_000,
                names=tuple(names),
                effort=tuple(effort),
            )
        )

    def tick(self, **commands: tuple[float, ...]) -> None:
        """Run the current tick with these controllers' commands for it."""
        for controller, effort in commands.items():
            self.send(controller, self.sim.tick, effort)
        self.sim._between_ticks()
        self.sim.run_tick()

    def events(self) -> list[ActivityEvent]:
        """The activity events published so far."""
        return [r.message for r in self.activity.drain()]

    def close(self) -> None:
        """Close the simulator."""
        self.sim.close()


@pytest.fixture
def rig() -> Iterator[Rig]:
    """A twil model simulator whose wheels are owned by ``base``."""
    r = Rig()
    yield r
    r.close()


def test_owner_command_is_applied_for_its_tick(rig: Rig) -> None:
    """The owner's command of tick k is the effort stepped at tick k: v = Δt·K7·(τr + τl)."""
    rig.tick(base=(0.5, 0.3))
    assert rig.sim.mixer.applied_by == ["base", "base"]
    k7 = rig.sim.world._twil.K7
    assert rig.sim.world.base_pose()[3] == pytest.approx(DT_S * k7 * 0.8, rel=1e-12)
    assert rig.sim.stats().fresh_by_controller == {"base": 1}


def test_a_non_owner_is_rejected_and_its_joints_stay_safe() -> None:
    """Entries of a controller that owns nothing are rejected; unowned joints get zero effort."""
    r = Rig(claims={f"{RIGHT}/effort": "base"})
    try:
        r.tick(base=(0.5, 0.5), other=(2.0, 2.0))
        stats = r.sim.stats()
        assert r.sim.mixer.effort == [0.5, 0.0]  # left: unowned; base's left entry rejected
        assert r.sim.mixer.applied_by == ["base", None]
        assert stats.rejected_commands == 3  # base's left entry and both of other's
        assert r.sim.world.base_pose()[4] > 0.0  # right wheel only: the base turns left
    finally:
        r.close()


def test_a_command_of_another_tick_is_late_and_not_applied(rig: Rig) -> None:
    """A command tagged with a past tick is counted late and the owner gets the safe command."""
    rig.tick(base=(0.5, 0.5))
    rig.send("base", 0, (3.0, 3.0))  # tick 0's again, during tick 1
    rig.tick()
    assert rig.sim.mixer.late == 1
    assert rig.sim.mixer.effort == [0.0, 0.0]
    assert rig.sim.stats().safe_by_controller == {"base": 1}


def test_efforts_are_clamped_to_the_limits(rig: Rig) -> None:
    """A command beyond the URDF effort limit (20 N·m) is applied at the limit."""
    rig.tick(base=(50.0, -50.0))
    assert rig.sim.mixer.effort == [20.0, -20.0]


def test_a_claim_table_is_installed_at_its_tick(rig: Rig) -> None:
    """set_claims for tick 3 is answered with effective_tick 3 and takes effect exactly there."""
    query = rig.ctl.send_query(
        rig.keys.sim("set_claims"),
        SetClaimsRequest(claims={f"{RIGHT}/effort": "new", f"{LEFT}/effort": "new"}, at_tick=3),
    )
    owners = []
    for _ in range(5):
        rig.tick(base=(0.1, 0.1), new=(0.2, 0.2))
        owners.append(tuple(rig.sim.mixer.applied_by))
    assert owners == [("base", "base")] * 3 + [("new", "new")] * 2
    assert query.wait(0.0) and isinstance(query.result, ClaimsReply)
    assert query.result.effective_tick == 3
    assert [e.tick for e in rig.events() if e.kind == "claims"] == [3]


def test_a_bad_claim_is_refused(rig: Rig) -> None:
    """A claim on an interface the hardware does not have is an error reply; the table stays."""
    query = rig.ctl.send_query(
        rig.keys.sim("set_claims"), SetClaimsRequest(claims={"nope/effort": "x"})
    )
    rig.tick(base=(0.0, 0.0))
    assert isinstance(query.result, Error)
    assert rig.sim.table.claims == BOTH


def test_the_watchdog_trips_a_silent_owner_and_recovers_it() -> None:
    """After watchdog_ticks silent ticks the owner trips (event, safe command); a command recovers it."""
    r = Rig(watchdog_ticks=5, max_command_age_ticks=0)
    try:
        r.tick(base=(0.5, 0.5))
        for _ in range(5):
            r.tick()
        assert r.sim.stats().tripped == ("base",)
        tripped = [e for e in r.events() if e.kind == "watchdog"]
        assert [(e.details["state"], e.tick) for e in tripped] == [("tripped", 5)]
        assert r.sim.mixer.effort == [0.0, 0.0]
        r.tick(base=(0.5, 0.5))
        assert r.sim.stats().tripped == ()
        assert [e.details["state"] for e in r.events() if e.kind == "watchdog"] == ["recovered"]
        assert r.sim.mixer.effort == [0.5, 0.5]
    finally:
        r.close()


def test_realtime_mixer_holds_a_missed_command_then_gives_the_safe_one() -> None:
    """An owner that misses gets its newest command for up to max_age ticks, then zero."""
    table = ClaimTable((f"{RIGHT}/effort", f"{LEFT}/effort"), dict(BOTH))
    mixer = CommandMixer(WHEELS, (20.0, 20.0), table)
    efforts = []
    for tick in range(6):
        mixer.begin(tick)
        if tick == 0:
            mixer.offer("base", 0, WHEELS, (1.0, 2.0))
        mixer.hold({"base"}, 3)
        efforts.append(tuple(mixer.effort))
    assert efforts == [(1.0, 2.0)] * 4 + [(0.0, 0.0)] * 2
    assert (mixer.fresh_by_controller, mixer.stale_by_controller, mixer.safe_by_controller) == (
        {"base": 1},
        {"base": 3},
        {"base": 2},
    )


def test_a_tripped_owner_is_not_held() -> None:
    """The stale-command policy never holds the command of a tripped (excluded) owner."""
    table = ClaimTable((f"{RIGHT}/effort", f"{LEFT}/effort"), dict(BOTH))
    mixer = CommandMixer(WHEELS, (20.0, 20.0), table)
    mixer.begin(0)
    mixer.offer("base", 0, WHEELS, (1.0, 1.0))
    mixer.hold({"base"}, 3)
    mixer.begin(1)
    assert mixer.hold({"base"}, 3, exclude={"base"}) == []
    assert mixer.effort == [0.0, 0.0]


def test_paused_simulator_steps_on_request() -> None:
    """Paused, a step query of 3 ticks runs exactly 3 ticks and is answered after them."""
    r = Rig(start_paused=True, max_ticks=0)
    try:
        query = r.ctl.send_query(r.keys.sim("step"), StepRequest(ticks=3))
        sim = r.sim
        sim._between_ticks()  # the step query arrives at the boundary
        assert sim.step_budget == 3
        while sim.step_budget:  # what SimService.run does while paused with a budget
            r.send("base", sim.tick, (0.1, 0.1))
            sim.run_tick()
            sim.step_budget -= 1
        assert sim.tick == 3
        assert sim.stats().fresh_by_controller == {"base": 3}
        assert not query.answered  # run() replies when the budget is spent; here it is pending
    finally:
        r.close()


def test_reset_returns_the_backend_to_its_initial_state(rig: Rig) -> None:
    """The reset query puts the base back at rest at the origin and the tick at 0."""
    for _ in range(20):
        rig.tick(base=(1.0, 1.0))
    query = rig.ctl.send_query(rig.keys.sim("reset"), Empty())
    rig.sim._between_ticks()
    assert isinstance(query.result, SimControlReply) and query.result.ok
    assert rig.sim.tick == 0
    assert rig.sim.world.base_pose() == (0.0, 0.0, 0.0, 0.0, 0.0)


def test_lockstep_runs_are_bit_identical() -> None:
    """Two in-process runs with the same seeded commands give bit-identical poses and states."""

    def run() -> list[tuple]:
        rng = np.random.default_rng(42)
        r = Rig()
        out = []
        try:
            for _ in range(200):
                r.tick(base=tuple(float(x) for x in rng.uniform(-2.0, 2.0, size=2)))
                out.append((r.sim.world.base_pose(), tuple(r.sim.world.read_joints()[1])))
        finally:
            r.close()
        return out

    assert run() == run()


def test_a_silent_owner_costs_lockstep_its_deadline_only_until_it_trips() -> None:
    """Lockstep stops waiting for a tripped owner: later silent ticks cost no deadline."""
    import time

    deadline_s = 0.05
    r = Rig(watchdog_ticks=3, max_command_age_ticks=0, lockstep_deadline_s=deadline_s)
    try:
        start = time.monotonic()
        for _ in range(3):
            r.tick()
        waited = time.monotonic() - start
        start = time.monotonic()
        for _ in range(20):
            r.tick()
        after = time.monotonic() - start
        assert waited >= 3 * deadline_s
        assert after < 10 * deadline_s  # waiting for it would take 20 deadlines
    finally:
        r.close()


class _FakeCan:
    """Stands for a vendor's CAN library: it records the torques and returns a fixed sample."""

    def __init__(self) -> None:
        self.sent: list[list[float]] = []
        self.enabled = False

    def enable(self, torque_timeout_s: float) -> None:
        self.enabled = True

    def disable(self) -> None:
        self.enabled = False

    def latest_sample(self) -> tuple[list[float], list[float]]:
        return [0.1 * i for i in range(7)], [0.0] * 7

    def send_torques(self, efforts) -> None:  # type: ignore[no-untyped-def]
        self.sent.append(list(efforts))


def _readme_driver() -> type:
    """The ``WamDriverBackend`` of services/sim/README.md's "Plugging in a real robot", executed."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "services/sim/README.md").read_text()
    section = text[text.index("## Plugging in a real robot") :]
    code = section[section.index("```python") + len("```python") : section.index("```\n", 1)]
    scope: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), scope)
    return scope["WamDriverBackend"]  # type: ignore[return-value]


def test_the_readme_driver_skeleton_runs_under_the_service() -> None:
    """The documented driver skeleton is a Backend: the service mixes, clamps and sends its efforts."""
    from services.sim.backend import Backend

    can = _FakeCan()
    driver = _readme_driver()(can, [10.0] * 7)
    assert isinstance(driver, Backend)
    cfg = load_sim_config(
        None,
        {"world": "wam", "mode": "realtime", "claims": {"wam_joint_1/effort": "arm"}},
        environ={},
    )
    network = MemoryNetwork()
    sim = SimService(cfg, network.bus(PREFIX), backend=driver)
    try:
        ctl = network.bus(PREFIX)
        pub = ctl.publisher(Keys(PREFIX).effort_command("wam", "arm"), JointEffortCommand)
        pub.put(
            JointEffortCommand(
                controller="arm",
                tick=0,
                stamp_ns=0,
                names=("wam_joint_1", "wam_joint_2"),
                effort=(50.0, 1.0),
            )
        )
        sim.pacer.reset()
        sim.run_tick()
        assert can.enabled
        assert can.sent == [[10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]  # clamped; joint 2 not owned
        assert sim.stats().rejected_commands == 1
    finally:
        sim.close()
    assert not can.enabled


def test_base_state_is_published_only_when_asked_and_agrees_with_ground_truth() -> None:
    """publish_base_state on: one BaseState per tick whose planar part is the tick's BasePose; off (default): none."""
    import math

    from mobman.msgs import BasePose, BaseState

    for enabled in (False, True):
        r = Rig(publish_base_state=enabled)
        try:
            states = r.ctl.subscriber(r.keys.base_state("twil"), BaseState, mode="queue")
            truth = r.ctl.subscriber(r.keys.ground_truth("twil"), BasePose, mode="queue")
            for _ in range(3):
                r.tick(base=(0.5, 0.3))
            r.sim._between_ticks()
            got = [m.message for m in states.drain()]
            poses = {m.message.tick: m.message for m in truth.drain()}
        finally:
            r.close()
        if not enabled:
            assert got == []
            continue
        assert [m.tick for m in got] == sorted(poses)[-len(got) :] and len(got) >= 3
        for m in got:
            pose = poses[m.tick]
            x, y, z, w = m.orientation_xyzw
            assert m.frame == "world"
            assert m.position_m[:2] == pytest.approx((pose.x_m, pose.y_m), abs=1e-12)
            assert m.position_m[2] == pytest.approx(r.sim.world.wheel_radius_m)  # the axle's height
            assert 2 * math.atan2(z, w) == pytest.approx(pose.theta_rad, abs=1e-12)
            vx, vy, _ = m.linear_velocity_m_s
            assert math.hypot(vx, vy) == pytest.approx(abs(pose.v_m_s), abs=1e-12)
            assert m.angular_velocity_rad_s[2] == pytest.approx(pose.omega_rad_s, abs=1e-12)
