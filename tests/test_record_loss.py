"""Loss and gap accounting (mobman.record.lost).

Pure counting rules, then recordings made by real processes — a fake host skipping ticks on purpose,
and a supervised stack with a switch.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from mobman.bus import Bus, BusConfig
from mobman.msgs import (
    ActivityEvent,
    Clock,
    ControllerState,
    SimControlReply,
    SwitchReply,
    encode,
)
from mobman.record.lost import ChannelCounter, LossCounter, missed
from mobman.record.player import Player, PlayerOptions
from mobman.record.reader import bag_info, read_messages
from mobman.record.writer import McapRecordWriter
from mobman.runtime.launch import ProcessGroup, bus_args, free_port

P = "mobman"
CMD = f"{P}/twil/effort_command/ctl"
STATUS = f"{P}/twil/ctl/status"
ACTIVITY = f"{P}/activity/host"
MS = 1_000_000


def feed(counter: LossCounter, key: str, ticks: list[int], t0_ns: int = 0) -> None:
    """Ticks received 1 ms of receive time per tick after ``t0_ns``."""
    for t in ticks:
        counter.add(key, t, t0_ns + t * MS)


def state_event(
    seq: int, tick: int, state: str, receive_ns: int, counter: LossCounter, source: str = "host"
) -> None:
    c = ControllerState(name="ctl", type="effort_forward", host=source, state=state, robot="twil")  # type: ignore[arg-type]
    event = ActivityEvent(
        seq=seq, source=source, kind="controller_state", message="", tick=tick, controllers=(c,)
    )
    counter.add_event(f"{P}/activity/{source}", event, receive_ns)


# ---------------------------------------------------------------- pure counting rules
def test_per_tick_stream_counts_each_missing_tick() -> None:
    """A per-tick stream with ticks 100, 101, 102 and 500 missing has lost exactly 4."""
    c = LossCounter()
    feed(c, CMD, [t for t in range(1000) if t not in (100, 101, 102, 500)])
    assert c.judge(CMD).lost == 4 and c.judge(CMD).period == 1


def test_decimated_stream_is_judged_against_its_own_period() -> None:
    """A status every 10 ticks loses nothing; one missing status is one lost."""
    c = LossCounter()
    feed(c, STATUS, list(range(0, 10_000, 10)))
    feed(c, "x/other/status", [t for t in range(0, 10_000, 10) if t != 5000])
    assert c.judge(STATUS).lost == 0 and c.judge(STATUS).period == 10
    assert c.judge("x/other/status").lost == 1


def test_off_grid_messages_and_phase_changes_are_no_loss() -> None:
    """Statuses published at once off the grid (an error, a goal) or a grid whose phase moved do not collapse the period to 1 (the gcd rule counted 9 of 10 ticks lost here)."""
    ticks = sorted({*range(0, 3000, 10), 1234, 2001, *range(3003, 6000, 10)})
    c = LossCounter()
    feed(c, STATUS, ticks)
    assert c.judge(STATUS).lost == 0 and c.judge(STATUS).period == 10


def test_loss_right_after_an_off_grid_message_still_counts() -> None:
    """A status missing just after an off-grid one is still one lost."""
    ticks = sorted({*range(0, 3000, 10), 1233} - {1240})
    c = LossCounter()
    feed(c, STATUS, ticks)
    assert c.judge(STATUS).lost == 1


def test_final_short_step_is_no_loss() -> None:
    """The simulator's statistics every 1000 ticks plus one when it stops (tick 12283) lose nothing."""
    c = LossCounter()
    feed(c, f"{P}/sim/statistics", [*range(1000, 13_000, 1000), 12_283])
    assert c.judge(f"{P}/sim/statistics").lost == 0


def test_switched_out_controller_is_inactive_not_lost() -> None:
    """A controller deactivated at tick 500 and activated again at 2003 (its status grid moved) loses nothing and has no gap; without the events the same ticks would be 1503 lost."""
    cmd = [*range(500), *range(2003, 3000)]
    status = [*range(0, 500, 10), *range(2003, 3000, 10)]
    c = LossCounter()
    feed(c, CMD, cmd)
    feed(c, STATUS, status)
    state_event(0, 0, "active", 0, c)
    state_event(1, 500, "inactive", 500 * MS, c)
    state_event(2, 2003, "active", 2003 * MS, c)
    for key in (CMD, STATUS):
        verdict = c.judge(key)
        assert (verdict.lost, verdict.gaps, verdict.inactive) == (0, [], 1), key
    bare = LossCounter()
    feed(bare, CMD, cmd)
    assert bare.judge(CMD).lost == 1503


def test_events_of_another_time_explain_nothing() -> None:
    """A deactivation received a second away from a stretch of missing ticks does not excuse them."""
    c = LossCounter()
    feed(c, CMD, [t for t in range(3000) if not 1000 <= t < 1100])
    state_event(0, 2500, "inactive", 2500 * MS, c)
    state_event(1, 2500, "active", 2500 * MS, c)
    assert c.judge(CMD).lost == 100


def test_restarted_host_is_a_gap() -> None:
    """A host killed at tick 800 and restarted (its events' seq starts over) leaves a gap of the silent ticks on its controller's streams, not loss."""
    c = LossCounter()
    state_event(0, 0, "active", 0, c)
    state_event(1, 0, "active", 0, c)
    feed(c, CMD, [*range(800), *range(1500, 2000)])
    state_event(0, -1, "inactive", 1400 * MS, c)  # the new process: load, configure, activate
    state_event(1, 1500, "active", 1500 * MS, c)
    verdict = c.judge(CMD)
    assert verdict.lost == 0 and len(verdict.gaps) == 1
    gap = verdict.gaps[0]
    assert (gap.before, gap.after, gap.ticks, gap.cause) == (799, 1500, 701, "gone")
    assert gap.duration_s == pytest.approx(0.701)


def test_host_lost_is_a_gap_for_its_odometry() -> None:
    """The supervisor's host_lost makes a stop of that host's odometry a gap."""
    c = LossCounter()
    state_event(0, 0, "active", 0, c, source="twil_ctrl")
    key = f"{P}/twil/odometry"
    feed(c, key, [*range(400), *range(900, 1000)])
    lost = ActivityEvent(
        seq=0, source="supervisor", kind="host_lost", message="", details={"host": "twil_ctrl"}
    )
    c.add_event(f"{P}/activity/supervisor", lost, 450 * MS)
    verdict = c.judge(key)
    assert verdict.lost == 0 and [g.cause for g in verdict.gaps] == ["gone"]


def test_simulator_reset_is_a_gap() -> None:
    """Ticks going back to 0 (a simulator reset, also from a run that began at 0) are a reset gap."""
    c = LossCounter()
    feed(c, f"{P}/sim/clock", list(range(700)))
    feed(c, f"{P}/sim/clock", list(range(300)), t0_ns=10**9)
    verdict = c.judge(f"{P}/sim/clock")
    assert verdict.lost == 0 and [(g.before, g.after, g.cause) for g in verdict.gaps] == [
        (699, 0, "reset")
    ]


def test_late_message_fills_its_hole() -> None:
    """A message received after a newer one is late, not a loss of its tick."""
    c = ChannelCounter()
    for t in [*range(50), 51, 52, 50, *range(53, 100)]:
        c.add(t, t * MS)
    counter = LossCounter()
    counter.channels[CMD] = c
    verdict = counter.judge(CMD)
    assert verdict.lost == 0 and verdict.late == 1


def test_two_interleaved_sources_on_one_key_lose_nothing() -> None:
    """Two publishers of a 10-tick stream on one key (phases 0 and 3) lose nothing."""
    c = LossCounter()
    feed(c, STATUS, sorted([*range(0, 5000, 10), *range(3, 5000, 10)]))
    assert c.judge(STATUS).lost == 0


def test_random_drops_are_counted_exactly() -> None:
    """Seeded random drops from per-tick and decimated streams are counted exactly."""
    rng = np.random.default_rng(16)
    for period in (1, 10, 100):
        ticks = list(range(0, 200_000, period))
        dropped = set(rng.choice(len(ticks) - 2, size=len(ticks) // 50, replace=False) + 1)
        c = LossCounter()
        feed(c, CMD, [t for i, t in enumerate(ticks) if i not in dropped])
        assert c.judge(CMD).lost == len(dropped), period


def test_missed_rounds_to_the_nearest_multiple() -> None:
    """missed(step, period): 0 up to 1.5 periods, then one per period."""
    assert [missed(s, 10) for s in (5, 10, 14, 15, 20, 24, 25, 30)] == [0, 0, 0, 1, 1, 1, 2, 2]
    assert [missed(s, 1) for s in (1, 2, 5)] == [0, 1, 4]


# ---------------------------------------------------------------- log-time order
def test_reader_and_player_give_log_time_order_of_an_unordered_file(tmp_path: Path) -> None:
    """A file whose channels were written out of log-time order (two drained one after the other) is read and played in log-time order, ties in file order."""
    path = tmp_path / "unordered.mcap"
    prefix = f"order{free_port()}"

    with McapRecordWriter(path, metadata={"prefix": prefix}) as writer:
        for batch in range(3):
            for key in ("a", "b"):
                for k in range(50):
                    t = batch * 100 + k * 2 + (key == "b")
                    writer.write(
                        f"{prefix}/{key}/clock",
                        "mobman.Clock",
                        encode(Clock(tick=t, stamp_ns=t)),
                        10**18 + t * MS,
                        t,
                    )
    with open(path, "rb") as f:
        file_order = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert file_order != sorted(file_order)
    read = [m.log_time_ns for m in read_messages(path)]
    assert read == sorted(file_order)
    with Bus(BusConfig(listen=(f"tcp/127.0.0.1:{free_port()}",), prefix=prefix)) as bus:
        player = Player(bus, path, PlayerOptions(delay_s=0.0))
        try:
            assert player.log_times == sorted(file_order)
        finally:
            player.close()


# ---------------------------------------------------------------- recordings by real processes
def _record(tmp_path: Path, plans: list[dict], key_exprs: list[str]) -> tuple[Path, int, str]:
    """Record the fake host(s) of ``plans`` (run one after the other) with the recorder service."""
    port = free_port()
    prefix = f"loss{port}"
    out = tmp_path / "run.mcap"
    config = BusConfig(listen=(f"tcp/127.0.0.1:{port}",), prefix=prefix)
    with ProcessGroup(tmp_path / "logs") as group:
        rec = group.start_module(
            "recorder", "services.recorder", [*key_exprs, "-o", str(out), *bus_args(config)]
        )
        with Bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",), prefix=prefix)) as bus:
            watcher = bus.liveliness_watcher(bus.key("alive", "**"))
            assert watcher.wait_for(bus.key("alive", "recorder"), True, 20.0), rec.log_tail()
            for n, plan in enumerate(plans):
                plan_path = tmp_path / f"plan{n}.json"
                plan_path.write_text(json.dumps(plan))
                pub = group.start_module(
                    f"publisher{n}",
                    "tests.procs.tick_publisher",
                    [f"tcp/127.0.0.1:{port}", prefix, str(plan_path)],
                )
                assert pub.popen.wait(timeout=60) == 0, pub.log_tail()
            watcher.close()
        time.sleep(0.5)
        code = rec.stop()
        assert code == 0, rec.log_tail()
    return out, port, prefix


@pytest.fixture(scope="module")
def skipping(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    tmp = tmp_path_factory.mktemp("skipping")
    first = {
        "segments": [[0, 400], [703, 1200]],
        "skip": [100, 101, 102, 250, 900],
        "deactivate_last": False,
    }
    restarted = {"segments": [[1500, 1800]], "skip": []}
    out, _, prefix = _record(
        tmp,
        [first, restarted],
        ["twil/effort_command/skipper", "twil/skipper/status", "activity/**"],
    )
    return out, prefix


def test_publisher_skipping_ticks_shows_its_true_loss(skipping: tuple[Path, str]) -> None:
    """A host that skips ticks 100-102, 250 and 900 while active, is switched out from 400 to 703 (its status grid moves) and is restarted: lost 5 commands and 2 statuses, one gap each, and the recorder's own counts agree."""
    path, prefix = skipping
    info = bag_info(path)
    cmd, status = (
        info.channels[f"{prefix}/twil/effort_command/skipper"],
        info.channels[f"{prefix}/twil/skipper/status"],
    )
    assert cmd.count == 1200 - 303 - 5 + 300 and status.count == 40 + 50 + 30 - 2
    assert (cmd.lost, status.lost) == (5, 2)
    assert (
        (cmd.gaps, status.gaps) == (1, 1)
        and cmd.loss is not None
        and cmd.loss.gaps[0].cause == "gone"
    )
    assert cmd.gap_ticks == 1500 - 1199 and cmd.loss.inactive == 1
    assert (
        info.metadata["mobman.lost"][cmd.key_expr] == "5"
        and info.metadata["mobman.lost"][status.key_expr] == "2"
    )
    assert info.metadata["mobman.gaps"][cmd.key_expr] == "1 gaps, 301 ticks"


def test_file_of_several_key_expressions_is_in_log_time_order(skipping: tuple[Path, str]) -> None:
    """Recorded with three key expressions, the file itself is in log-time order across channels, and so are the reader and the player."""
    path, prefix = skipping
    with open(path, "rb") as f:
        reader = make_reader(f)
        file_order = [
            (c.topic, m.log_time) for _, c, m in reader.iter_messages(log_time_order=False)
        ]
    assert len({t for t, _ in file_order}) >= 3
    times = [t for _, t in file_order]
    assert times == sorted(times)
    assert [m.log_time_ns for m in read_messages(path)] == times
    with Bus(BusConfig(listen=(f"tcp/127.0.0.1:{free_port()}",), prefix=prefix)) as bus:
        player = Player(bus, path, PlayerOptions(delay_s=0.0))
        try:
            assert player.log_times == sorted(player.log_times) and len(player.log_times) == len(
                times
            )
        finally:
            player.close()


@pytest.mark.slow
def test_recording_with_a_switch_and_decimated_statuses_loses_nothing(tmp_path: Path) -> None:
    """A lockstep colocated twil stack recorded through a switch twil_effort → twil_linearizing → twil_effort (statuses every 10 ticks, grid moved by the switches) shows lost 0 and no gap on every channel; by the period alone the switched-out streams would count hundreds lost."""
    from mobman.scenarios.harness import twil_host
    from tests.supervisor_stack import SupervisedStack, owning

    out = tmp_path / "switch.mcap"
    with SupervisedStack(
        "twil",
        [twil_host()],
        tmp_path / "logs",
        placement="colocated",
        supervisor_args=("--spawn", "twil_effort"),
    ) as s:
        s.wait_controllers(lambda st: owning(st, "twil_effort"))
        rec = s.group.start_module(
            "recorder", "services.recorder", ["-a", "-o", str(out), *bus_args(s.peer_config())]
        )
        watcher = s.bus.liveliness_watcher(s.keys.alive("**"))
        assert watcher.wait_for(s.keys.alive("recorder"), True, 20.0), rec.log_tail()
        time.sleep(0.3)
        s.step(1003)
        for inc, outgoing, ticks in (
            ("twil_linearizing", "twil_effort", 1507),
            ("twil_effort", "twil_linearizing", 1000),
        ):
            reply = s.switch([inc], [outgoing])
            assert isinstance(reply, SwitchReply) and reply.ok, reply
            s.step(ticks)
        assert s.call_sim("pause", None, SimControlReply).ok
        time.sleep(0.5)
        assert rec.stop() == 0, rec.log_tail()
    info = bag_info(out)
    counted = {k: c for k, c in info.channels.items() if c.loss is not None}
    assert {k: (c.lost, c.gaps) for k, c in counted.items() if c.lost or c.gaps} == {}
    assert info.metadata["mobman.lost"] == {k: "0" for k in info.metadata["mobman.lost"]}
    effort = counted[f"{s.prefix}/twil/effort_command/twil_effort"]
    assert effort.loss is not None and effort.loss.inactive == 1
    bare = LossCounter()
    for m in read_messages(out, topics=[effort.key_expr]):
        bare.add(m.key_expr, json.loads(m.payload)["tick"], m.log_time_ns)
    assert bare.judge(effort.key_expr).lost > 500
